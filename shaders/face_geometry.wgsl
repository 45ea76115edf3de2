// Face normals (unit, zero for degenerate faces) and centroids.

struct Params { faces: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> pos: array<f32>;
@group(0) @binding(2) var<storage, read> tri: array<u32>;
@group(0) @binding(3) var<storage, read_write> normal: array<f32>;
@group(0) @binding(4) var<storage, read_write> centroid: array<f32>;

fn pos3(i: u32) -> vec3<f32> {
    return vec3<f32>(pos[3u * i], pos[3u * i + 1u], pos[3u * i + 2u]);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let f = flat_index(gid, nwg);
    if f >= p.faces {
        return;
    }
    let a = pos3(tri[3u * f]);
    let b = pos3(tri[3u * f + 1u]);
    let c = pos3(tri[3u * f + 2u]);
    let cr = cross(b - a, c - a);
    let len = length(cr);
    var n = vec3<f32>(0.0);
    if len > 0.0 {
        n = cr / len;
    }
    let m = (a + b + c) / 3.0;
    normal[3u * f] = n.x;
    normal[3u * f + 1u] = n.y;
    normal[3u * f + 2u] = n.z;
    centroid[3u * f] = m.x;
    centroid[3u * f + 1u] = m.y;
    centroid[3u * f + 2u] = m.z;
}
