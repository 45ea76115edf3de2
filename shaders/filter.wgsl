// Spec §3 coefficients and §4 filtering per patch (a per-group body: one thread or one
// workgroup per patch, per_group_*.wgsl): w_j = W^n_j · W^g_j, and the centre's new normal
// normalize(Σ w_j n_j), or its old normal when the sum vanishes.

struct Params { patches: u32, n: u32, p0: u32, p1: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> wn: array<act>;
@group(0) @binding(2) var<storage, read> wg: array<act>;
@group(0) @binding(3) var<storage, read> normal: array<f32>;
@group(0) @binding(4) var<storage, read> row_off: array<u32>;
@group(0) @binding(5) var<storage, read> row_face: array<u32>;
@group(0) @binding(6) var<storage, read_write> coeff: array<f32>;
@group(0) @binding(7) var<storage, read_write> filtered: array<f32>;

fn per_group(q: u32, lane: Lane) {
    if q >= p.patches {
        return;
    }
    let lo = row_off[q];
    let hi = row_off[q + 1u];
    var s = vec3<f32>(0.0);
    for (var j = lane.index; j < p.n; j += lane.count) {
        var w = 0.0;
        if lo + j < hi {
            let f = row_face[lo + j];
            w = f32(wn[lo + j]) * f32(wg[q * p.n + j]);
            s += w * vec3<f32>(normal[3u * f], normal[3u * f + 1u], normal[3u * f + 2u]);
        }
        coeff[q * p.n + j] = w;
    }
    s = reduce3(s, RED_SUM, lane);
    if lane.index != 0u {
        return;
    }
    let c = row_face[lo];
    var n = vec3<f32>(normal[3u * c], normal[3u * c + 1u], normal[3u * c + 2u]);
    let len = length(s);
    if len >= 1e-12 {
        n = s / len;
    }
    filtered[3u * c] = n.x;
    filtered[3u * c + 1u] = n.y;
    filtered[3u * c + 2u] = n.z;
}
