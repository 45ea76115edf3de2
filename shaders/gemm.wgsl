// The GEMM for CPU drivers (lavapipe): each thread owns an 8 × 4 block of outputs in
// registers (vec4 register blocking, no workgroup memory: on llvmpipe that is several times
// faster than shared-memory tiling, whose barriers are slow there). Bindings and epilogue in
// gemm_io.wgsl.

@compute @workgroup_size(GEMM_WG, GEMM_WG)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) l: vec3<u32>) {
    let o0 = (wg.x * GEMM_WG + l.x) * 4u;
    let r0 = (wg.y * GEMM_WG + l.y) * GEMM_THREAD_ROWS;
    if o0 >= p.out || r0 >= p.rows {
        return;
    }
    let kv = p.k / 4u;
    // Clamped row/column indices: out-of-range lanes compute garbage that is never stored.
    var xb: array<u32, 8>;
    var wb: array<u32, 4>;
    for (var i = 0u; i < 8u; i++) {
        xb[i] = (min(r0 + i, p.rows - 1u) * p.x_stride + p.x_off) / 4u;
    }
    for (var i = 0u; i < 4u; i++) {
        wb[i] = (min(o0 + i, p.out - 1u) * p.w_stride + p.w_off) / 4u;
    }
    var acc0 = vec4<f32>(0.0);
    var acc1 = vec4<f32>(0.0);
    var acc2 = vec4<f32>(0.0);
    var acc3 = vec4<f32>(0.0);
    var acc4 = vec4<f32>(0.0);
    var acc5 = vec4<f32>(0.0);
    var acc6 = vec4<f32>(0.0);
    var acc7 = vec4<f32>(0.0);
    for (var t = 0u; t < kv; t++) {
        let wm = transpose(mat4x4<f32>(ld_w(wb[0] + t), ld_w(wb[1] + t), ld_w(wb[2] + t), ld_w(wb[3] + t)));
        acc0 += wm * ld_x(xb[0] + t);
        acc1 += wm * ld_x(xb[1] + t);
        acc2 += wm * ld_x(xb[2] + t);
        acc3 += wm * ld_x(xb[3] + t);
        acc4 += wm * ld_x(xb[4] + t);
        acc5 += wm * ld_x(xb[5] + t);
        acc6 += wm * ld_x(xb[6] + t);
        acc7 += wm * ld_x(xb[7] + t);
    }
    var acc = array<vec4<f32>, 8>(acc0, acc1, acc2, acc3, acc4, acc5, acc6, acc7);
    for (var i = 0u; i < 8u; i++) {
        let r = r0 + i;
        if r >= p.rows {
            break;
        }
        for (var j = 0u; j < 4u; j++) {
            let o = o0 + j;
            if o >= p.out {
                break;
            }
            gemm_store(0u, r, o, acc[i][j]);
        }
    }
}
