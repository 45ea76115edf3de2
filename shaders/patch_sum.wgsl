// Per-patch sums of row vectors: out[q, o] = Σ over the patch's rows of x[r, off + o] (rows in order:
// deterministic). The split first layer's per-patch gradient uses it.

struct Params { patches: u32, width: u32, stride: u32, off: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read> row_off: array<u32>;
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.patches * p.width {
        return;
    }
    let q = i / p.width;
    let o = i % p.width;
    var s = 0.0;
    for (var r = row_off[q]; r < row_off[q + 1u]; r++) {
        s += x[r * p.stride + p.off + o];
    }
    out[i] = s;
}
