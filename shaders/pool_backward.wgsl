// Backward of masked max/mean pooling, gathered per row: dh[r] += dg_max where r was the
// arg-max, plus dg_mean / count (dh at h_stride/h_off, accumulated into what is there).

struct Params { rows: u32, width: u32, h_stride: u32, h_off: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> dg: array<f32>;
@group(0) @binding(2) var<storage, read> arg: array<u32>;
@group(0) @binding(3) var<storage, read> row_patch: array<u32>;
@group(0) @binding(4) var<storage, read> row_off: array<u32>;
@group(0) @binding(5) var<storage, read_write> dh: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.rows * p.width {
        return;
    }
    let r = i / p.width;
    let o = i % p.width;
    let q = row_patch[r];
    let n = f32(max(row_off[q + 1u] - row_off[q], 1u));
    var d = dg[q * 2u * p.width + p.width + o] / n;
    if arg[q * p.width + o] == r {
        d += dg[q * 2u * p.width + o];
    }
    dh[r * p.h_stride + p.h_off + o] += d;
}
