// Adds the split-K partial products of gemm_tiled.wgsl: y[i] = Σ_z partial[z·stride + i]
// for i < n, in a fixed order (deterministic).

struct Params { n: u32, splits: u32, stride: u32, pad: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> partial: array<f32>;
@group(0) @binding(2) var<storage, read_write> y: array<f32>;

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.n {
        return;
    }
    var s = 0.0;
    for (var z = 0u; z < p.splits; z++) {
        s += partial[z * p.stride + i];
    }
    y[i] = s;
}
