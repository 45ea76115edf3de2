// Spec §5, Eq. 7: one Jacobi step v += (1/|F(v)|) Σ n_f (n_f · (c_f − v)), normals fixed.

struct Params { vertices: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> pos: array<f32>;
@group(0) @binding(2) var<storage, read> normal: array<f32>;
@group(0) @binding(3) var<storage, read> centroid: array<f32>;
@group(0) @binding(4) var<storage, read> vf_off: array<u32>;
@group(0) @binding(5) var<storage, read> vf: array<u32>;
@group(0) @binding(6) var<storage, read_write> out: array<f32>;

fn pos3(i: u32) -> vec3<f32> {
    return vec3<f32>(pos[3u * i], pos[3u * i + 1u], pos[3u * i + 2u]);
}

fn normal3(i: u32) -> vec3<f32> {
    return vec3<f32>(normal[3u * i], normal[3u * i + 1u], normal[3u * i + 2u]);
}

fn centroid3(i: u32) -> vec3<f32> {
    return vec3<f32>(centroid[3u * i], centroid[3u * i + 1u], centroid[3u * i + 2u]);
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
    var d = vec3<f32>(0.0);
    for (var i = lo; i < hi; i++) {
        let f = vf[i];
        let n = normal3(f);
        d += n * dot(n, centroid3(f) - x);
    }
    var y = x;
    if hi > lo {
        y = x + d / f32(hi - lo);
    }
    out[3u * v] = y.x;
    out[3u * v + 1u] = y.y;
    out[3u * v + 2u] = y.z;
}
