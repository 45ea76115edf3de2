// Spec §1 normalisation per patch (a per-group body: one thread or one workgroup per patch,
// per_group_*.wgsl): centre c_i, scale s from the box of the valid faces' corners, and R, the
// minimal rotation taking the mean normal onto +z.
// frame[16 p ..]: R as three rows (9 floats), s, c_i (3).

struct Params { patches: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> pos: array<f32>;
@group(0) @binding(2) var<storage, read> tri: array<u32>;
@group(0) @binding(3) var<storage, read> normal: array<f32>;
@group(0) @binding(4) var<storage, read> centroid: array<f32>;
@group(0) @binding(5) var<storage, read> row_off: array<u32>;
@group(0) @binding(6) var<storage, read> row_face: array<u32>;
@group(0) @binding(7) var<storage, read_write> frame: array<f32>;

fn v3(a: f32, b: f32, c: f32) -> vec3<f32> {
    return vec3<f32>(a, b, c);
}

fn per_group(q: u32, lane: Lane) {
    if q >= p.patches {
        return;
    }
    let lo = row_off[q];
    let hi = row_off[q + 1u];
    let ci_face = row_face[lo];
    let ci = v3(centroid[3u * ci_face], centroid[3u * ci_face + 1u], centroid[3u * ci_face + 2u]);
    var bmin = vec3<f32>(3.0e38);
    var bmax = vec3<f32>(-3.0e38);
    var m = vec3<f32>(0.0);
    for (var r = lo + lane.index; r < hi; r += lane.count) {
        let f = row_face[r];
        for (var k = 0u; k < 3u; k++) {
            let v = tri[3u * f + k];
            let x = v3(pos[3u * v], pos[3u * v + 1u], pos[3u * v + 2u]) - ci;
            bmin = min(bmin, x);
            bmax = max(bmax, x);
        }
        m += v3(normal[3u * f], normal[3u * f + 1u], normal[3u * f + 2u]);
    }
    bmin = reduce3(bmin, RED_MIN, lane);
    bmax = reduce3(bmax, RED_MAX, lane);
    m = reduce3(m, RED_SUM, lane);
    if lane.index != 0u {
        return;
    }
    let ext = bmax - bmin;
    let side = max(ext.x, max(ext.y, ext.z));
    var s = 1.0;
    if side > 0.0 {
        s = 1.0 / side;
    }
    // Rows of R; identity unless the mean normal is defined and not already +z.
    var r0 = vec3<f32>(1.0, 0.0, 0.0);
    var r1 = vec3<f32>(0.0, 1.0, 0.0);
    var r2 = vec3<f32>(0.0, 0.0, 1.0);
    let ml = length(m);
    if ml > 1e-12 {
        let u = m / ml;
        let c = u.z;
        if c < -1.0 + 1e-9 {
            // π about +x.
            r1 = vec3<f32>(0.0, -1.0, 0.0);
            r2 = vec3<f32>(0.0, 0.0, -1.0);
        } else if c <= 1.0 - 1e-9 {
            // Rodrigues: R = I + [k]x + [k]x^2 (1 - c) / |k|^2, k = u × z = (u.y, -u.x, 0).
            let kx = u.y;
            let ky = -u.x;
            let t = (1.0 - c) / (kx * kx + ky * ky);
            r0 = vec3<f32>(1.0 - ky * ky * t, kx * ky * t, ky);
            r1 = vec3<f32>(kx * ky * t, 1.0 - kx * kx * t, -kx);
            r2 = vec3<f32>(-ky, kx, 1.0 - (kx * kx + ky * ky) * t);
        }
    }
    let o = 16u * q;
    frame[o] = r0.x; frame[o + 1u] = r0.y; frame[o + 2u] = r0.z;
    frame[o + 3u] = r1.x; frame[o + 4u] = r1.y; frame[o + 5u] = r1.z;
    frame[o + 6u] = r2.x; frame[o + 7u] = r2.y; frame[o + 8u] = r2.z;
    frame[o + 9u] = s;
    frame[o + 10u] = ci.x; frame[o + 11u] = ci.y; frame[o + 12u] = ci.z;
}
