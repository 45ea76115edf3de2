// dst[c, r] = src[r, c] for a [rows, cols] block (src at src_stride/src_off) into a
// [cols, dst_stride] destination whose padding columns r ≥ rows are written as zeros, so
// scratch reused across layers of different sizes never leaks stale values into a GEMM.
// Feeds the GEMM kernel the transposed operands of dW = dYᵀ·X and dX = dY·W.

struct Params { rows: u32, cols: u32, src_stride: u32, src_off: u32, dst_stride: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read_write> dst: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.cols * p.dst_stride {
        return;
    }
    let c = i / p.dst_stride;
    let r = i % p.dst_stride;
    var v = 0.0;
    if r < p.rows {
        v = src[r * p.src_stride + p.src_off + c];
    }
    dst[i] = v;
}
