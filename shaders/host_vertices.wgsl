// The host's vertex buffer, whose vertices may be split copies of the denoiser's welded ones
// (a glTF loader splits them at UV seams): `gather` reads one copy per welded vertex into the
// packed positions, `scatter` writes every copy back, and, when asked, the copy's normal (the
// area-weighted normal of its welded vertex in the new geometry, so lighting follows).

struct Params {
    count: u32, offset: u32, stride: u32, normal_offset: u32,
    has_normals: u32, p0: u32, p1: u32, p2: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read_write> host: array<f32>;
@group(0) @binding(2) var<storage, read_write> packed: array<f32>;
// gather: the host copy of each welded vertex; scatter: the welded vertex of each host copy.
@group(0) @binding(3) var<storage, read> index: array<u32>;
@group(0) @binding(4) var<storage, read> tri: array<u32>;
@group(0) @binding(5) var<storage, read> vf_off: array<u32>;
@group(0) @binding(6) var<storage, read> vf: array<u32>;

fn pos3(i: u32) -> vec3<f32> {
    return vec3<f32>(packed[3u * i], packed[3u * i + 1u], packed[3u * i + 2u]);
}

@compute @workgroup_size(64)
fn gather(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let v = flat_index(gid, nwg);
    if v >= p.count {
        return;
    }
    let h = p.offset + index[v] * p.stride;
    packed[3u * v] = host[h];
    packed[3u * v + 1u] = host[h + 1u];
    packed[3u * v + 2u] = host[h + 2u];
}

@compute @workgroup_size(64)
fn scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.count {
        return;
    }
    let v = index[i];
    let h = p.offset + i * p.stride;
    host[h] = packed[3u * v];
    host[h + 1u] = packed[3u * v + 1u];
    host[h + 2u] = packed[3u * v + 2u];
    if p.has_normals == 0u {
        return;
    }
    // The cross product's length is twice the face area: summing it weights by area.
    var n = vec3<f32>(0.0);
    for (var e = vf_off[v]; e < vf_off[v + 1u]; e++) {
        let f = vf[e];
        let a = pos3(tri[3u * f]);
        n += cross(pos3(tri[3u * f + 1u]) - a, pos3(tri[3u * f + 2u]) - a);
    }
    let len = length(n);
    if len > 0.0 {
        n = n / len;
    }
    let hn = p.normal_offset + i * p.stride;
    host[hn] = n.x;
    host[hn + 1u] = n.y;
    host[hn + 2u] = n.z;
}
