// y = act(x · Wᵀ + bias + u[patch(row)]): the dense product of every Linear and GraphConv.
// x is [rows, k] at x_stride/x_off, W is [out, k] at w_stride/w_off (row-major, as stored),
// all in floats and multiples of 4, so both are read as vec4. Each thread owns an 8 × 4 block
// of outputs in registers (vec4 register blocking, no workgroup memory: on CPU drivers such as
// lavapipe that is several times faster than shared-memory tiling).

struct Params {
    rows: u32, k: u32, out: u32, act: u32,
    x_stride: u32, x_off: u32, w_stride: u32, w_off: u32,
    y_stride: u32, y_off: u32, use_u: u32, u_stride: u32,
    slope: f32, has_bias: u32, p0: u32, p1: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> x: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> w: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> bias: array<f32>;
@group(0) @binding(4) var<storage, read> u: array<f32>;
@group(0) @binding(5) var<storage, read> row_patch: array<u32>;
@group(0) @binding(6) var<storage, read_write> y: array<f32>;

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
        let wm = transpose(mat4x4<f32>(w[wb[0] + t], w[wb[1] + t], w[wb[2] + t], w[wb[3] + t]));
        acc0 += wm * x[xb[0] + t];
        acc1 += wm * x[xb[1] + t];
        acc2 += wm * x[xb[2] + t];
        acc3 += wm * x[xb[3] + t];
        acc4 += wm * x[xb[4] + t];
        acc5 += wm * x[xb[5] + t];
        acc6 += wm * x[xb[6] + t];
        acc7 += wm * x[xb[7] + t];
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
            var v = acc[i][j];
            if p.has_bias != 0u {
                v += bias[o];
            }
            if p.use_u != 0u {
                v += u[row_patch[r] * p.u_stride + o];
            }
            if p.act == ACT_LRELU {
                v = lrelu(v, p.slope);
            } else if p.act == ACT_SIGMOID {
                v = sigmoid(v);
            }
            y[r * p.y_stride + p.y_off + o] = v;
        }
    }
}
