// One tangential relaxation step (filter::relax_tangential on the CPU): each vertex moves
// RELAX_ALPHA of the way to its ring mean (the incident faces' other corners), with the
// component along its area-weighted normal removed. Boundary (fixed[v] ≠ 0) and isolated
// vertices stay.

struct Params { vertices: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> pos: array<f32>;
@group(0) @binding(2) var<storage, read> tri: array<u32>;
@group(0) @binding(3) var<storage, read> vf_off: array<u32>;
@group(0) @binding(4) var<storage, read> vf: array<u32>;
@group(0) @binding(5) var<storage, read> fixed: array<u32>;
@group(0) @binding(6) var<storage, read_write> out: array<f32>;

fn pos3(i: u32) -> vec3<f32> {
    return vec3<f32>(pos[3u * i], pos[3u * i + 1u], pos[3u * i + 2u]);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let v = flat_index(gid, nwg);
    if v >= p.vertices {
        return;
    }
    let x = pos3(v);
    let lo = vf_off[v];
    let hi = vf_off[v + 1u];
    var y = x;
    if hi > lo && fixed[v] == 0u {
        var n = vec3<f32>(0.0);
        var sum = vec3<f32>(0.0);
        for (var i = lo; i < hi; i++) {
            let f = vf[i];
            let a = pos3(tri[3u * f]);
            let b = pos3(tri[3u * f + 1u]);
            let c = pos3(tri[3u * f + 2u]);
            n += cross(b - a, c - a);
            sum += a + b + c - x;
        }
        let len = length(n);
        if len > 0.0 {
            n = n / len;
        }
        let d = sum / f32(2u * (hi - lo)) - x;
        y = x + RELAX_ALPHA * (d - n * dot(n, d));
    }
    out[3u * v] = y.x;
    out[3u * v + 1u] = y.y;
    out[3u * v + 2u] = y.z;
}
