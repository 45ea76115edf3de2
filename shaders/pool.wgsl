// Masked pooling per patch and channel: [max over the patch's rows, mean over them].

struct Params { patches: u32, width: u32, h_stride: u32, h_off: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> h: array<act>;
@group(0) @binding(2) var<storage, read> row_off: array<u32>;
@group(0) @binding(3) var<storage, read_write> g: array<act>;
// Training only (entry points `train` and pool_subgroup.wgsl's `train_subgroup`): the
// arg-max row of each max.
@group(0) @binding(4) var<storage, read_write> arg: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.patches * p.width {
        return;
    }
    let q = i / p.width;
    let o = i % p.width;
    let lo = row_off[q];
    let hi = row_off[q + 1u];
    var mx = -3.4e38;
    var sum = 0.0;
    for (var r = lo; r < hi; r++) {
        let v = f32(h[r * p.h_stride + p.h_off + o]);
        mx = max(mx, v);
        sum += v;
    }
    if hi == lo {
        mx = 0.0;
    }
    g[q * 2u * p.width + o] = act(mx);
    g[q * 2u * p.width + p.width + o] = act(sum * (1.0 / f32(max(hi - lo, 1u))));
}

@compute @workgroup_size(64)
fn train(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.patches * p.width {
        return;
    }
    let q = i / p.width;
    let o = i % p.width;
    let lo = row_off[q];
    let hi = row_off[q + 1u];
    var mx = -3.4e38;
    var at = lo;
    var sum = 0.0;
    for (var r = lo; r < hi; r++) {
        let v = f32(h[r * p.h_stride + p.h_off + o]);
        if v > mx {
            mx = v;
            at = r;
        }
        sum += v;
    }
    if hi == lo {
        mx = 0.0;
    }
    g[q * 2u * p.width + o] = act(mx);
    g[q * 2u * p.width + p.width + o] = act(sum * (1.0 / f32(max(hi - lo, 1u))));
    arg[i] = at;
}
