// Backward of σ_j = G_j · G_0 / d: dG_j = dσ_j G_0 / d, and the centre row also collects
// Σ_j dσ_j G_j / d. One thread per (row, channel), a gather.

struct Params { rows: u32, n: u32, d: u32, p0: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> ds: array<f32>;
@group(0) @binding(2) var<storage, read> g: array<f32>;
@group(0) @binding(3) var<storage, read> row_patch: array<u32>;
@group(0) @binding(4) var<storage, read> row_off: array<u32>;
@group(0) @binding(5) var<storage, read_write> dg: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.rows * p.d {
        return;
    }
    let r = i / p.d;
    let k = i % p.d;
    let q = row_patch[r];
    let r0 = row_off[q];
    let inv = 1.0 / f32(p.d);
    var v = ds[q * p.n + (r - r0)] * g[r0 * p.d + k] * inv;
    if r == r0 {
        for (var j = r0; j < row_off[q + 1u]; j++) {
            v += ds[q * p.n + (j - r0)] * g[j * p.d + k] * inv;
        }
    }
    dg[i] = v;
}
