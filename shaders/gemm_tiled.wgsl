// The GEMM for real GPUs: a workgroup of GEMM_TILE_WG × GEMM_TILE_WG threads computes a
// GEMM_TILE × GEMM_TILE block of y, staging GEMM_TILE_K-wide slices of x and W in workgroup
// memory (transposed, so the inner loop reads vec4s of 4 rows or 4 outputs); each thread
// accumulates a 4 × 4 block in registers. With split-K (p.k_chunk ≠ 0) workgroup z reduces
// only its chunk of the columns and stores a partial block (the dW products of training,
// whose output is small and whose reduction runs over every row of the batch). Bindings and
// epilogue in gemm_io.wgsl.

// [k][row / 4] and [k][out / 4]: slice k of the tile, four consecutive rows (outputs) a vec4.
var<workgroup> xs: array<vec4<f32>, GEMM_TILE_K * GEMM_TILE / 4u>;
var<workgroup> ws: array<vec4<f32>, GEMM_TILE_K * GEMM_TILE / 4u>;

// Stages vec4 number `t` of both slices (tile row / output `line`, slice columns 4·c4 ..
// 4·c4 + 3) into xs and ws transposed, zero outside the matrices and past column `ke`.
fn stage(base_row: u32, base_out: u32, k0: u32, ke: u32, t: u32) {
    let line = t / (GEMM_TILE_K / 4u);
    let c4 = t % (GEMM_TILE_K / 4u);
    let r = base_row + line;
    let o = base_out + line;
    var a = vec4<f32>(0.0);
    var b = vec4<f32>(0.0);
    if k0 + c4 * 4u < ke {
        if r < p.rows {
            a = ld_x((r * p.x_stride + p.x_off) / 4u + k0 / 4u + c4);
        }
        if o < p.out {
            b = ld_w((o * p.w_stride + p.w_off) / 4u + k0 / 4u + c4);
        }
    }
    let at = c4 * 4u * (GEMM_TILE / 4u) + line / 4u;
    for (var j = 0u; j < 4u; j++) {
        xs[at + j * (GEMM_TILE / 4u)][line % 4u] = a[j];
        ws[at + j * (GEMM_TILE / 4u)][line % 4u] = b[j];
    }
}

// The columns split z reduces: [z·k_chunk, min(k, (z+1)·k_chunk)), or all without a split.
fn k_range(z: u32) -> vec2<u32> {
    if p.k_chunk == 0u {
        return vec2<u32>(0u, p.k);
    }
    return vec2<u32>(z * p.k_chunk, min(p.k, (z + 1u) * p.k_chunk));
}

@compute @workgroup_size(GEMM_TILE_WG, GEMM_TILE_WG)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) l: vec3<u32>) {
    let base_out = wg.x * GEMM_TILE;
    let base_row = wg.y * GEMM_TILE;
    let t = l.y * GEMM_TILE_WG + l.x;
    // Every thread stages GEMM_TILE * GEMM_TILE_K / 4 / (threads) vec4s of each operand.
    let per = GEMM_TILE * GEMM_TILE_K / 4u / (GEMM_TILE_WG * GEMM_TILE_WG);
    var acc: array<vec4<f32>, 4>;
    let kr = k_range(wg.z);
    for (var k0 = kr.x; k0 < kr.y; k0 += GEMM_TILE_K) {
        for (var s = 0u; s < per; s++) {
            stage(base_row, base_out, k0, kr.y, t * per + s);
        }
        workgroupBarrier();
        for (var kk = 0u; kk < GEMM_TILE_K; kk++) {
            let a = xs[kk * (GEMM_TILE / 4u) + l.y];
            let b = ws[kk * (GEMM_TILE / 4u) + l.x];
            acc[0] += a[0] * b;
            acc[1] += a[1] * b;
            acc[2] += a[2] * b;
            acc[3] += a[3] * b;
        }
        workgroupBarrier();
    }
    for (var i = 0u; i < 4u; i++) {
        let r = base_row + l.y * 4u + i;
        for (var j = 0u; j < 4u; j++) {
            let o = base_out + l.x * 4u + j;
            if r < p.rows && o < p.out {
                gemm_store(wg.z * p.split_stride, r, o, acc[i][j]);
            }
        }
    }
}
