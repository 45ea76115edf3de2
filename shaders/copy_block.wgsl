// dst[r, dst_off + c] (+)= src[m(r), src_off + c] for a [rows, cols] block, where m(r) is r or,
// with `broadcast`, the patch of row r (row_patch): moves column blocks between strided
// buffers (slices of F, packed loss outputs), adds a layer's dX into a running gradient, and
// broadcasts per-patch features onto their rows.

struct Params {
    rows: u32, cols: u32, src_stride: u32, src_off: u32,
    dst_stride: u32, dst_off: u32, accumulate: u32, broadcast: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read> row_patch: array<u32>;
@group(0) @binding(3) var<storage, read_write> dst: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.rows * p.cols {
        return;
    }
    let r = i / p.cols;
    let c = i % p.cols;
    var sr = r;
    if p.broadcast != 0u {
        sr = row_patch[r];
    }
    let o = r * p.dst_stride + p.dst_off + c;
    var v = src[sr * p.src_stride + p.src_off + c];
    if p.accumulate != 0u {
        v += dst[o];
    }
    dst[o] = v;
}
