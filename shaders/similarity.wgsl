// σ_j = (G_j · G_0) / d_G for the valid slots of each patch, 0 for padding: [patches, n].

struct Params { patches: u32, n: u32, d: u32, p0: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> g: array<act>;
@group(0) @binding(2) var<storage, read> row_off: array<u32>;
@group(0) @binding(3) var<storage, read_write> s: array<act>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.patches * p.n {
        return;
    }
    let q = i / p.n;
    let j = i % p.n;
    let lo = row_off[q];
    var v = 0.0;
    if lo + j < row_off[q + 1u] {
        let a = (lo + j) * p.d;
        let b = lo * p.d;
        for (var k = 0u; k < p.d; k++) {
            v += f32(g[a + k]) * f32(g[b + k]);
        }
        v = v / f32(p.d);
    }
    s[i] = act(v);
}
