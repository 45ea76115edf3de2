// dst[c, r] = src[r, c] for a [rows, cols] block (src at src_stride/src_off, dst rows padded to
// dst_stride, whose extra columns the caller zero-fills): feeds the GEMM kernel the transposed
// operands of dW = dYᵀ·X and dX = dY·W.

struct Params { rows: u32, cols: u32, src_stride: u32, src_off: u32, dst_stride: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read_write> dst: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.rows * p.cols {
        return;
    }
    let r = i / p.cols;
    let c = i % p.cols;
    dst[c * p.dst_stride + r] = src[r * p.src_stride + p.src_off + c];
}
