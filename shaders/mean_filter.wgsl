// Spec §2 step 1: each face normal becomes the normalised mean of itself and its edge neighbours.

struct Params { faces: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> normal: array<f32>;
@group(0) @binding(2) var<storage, read> nb_off: array<u32>;
@group(0) @binding(3) var<storage, read> nb: array<u32>;
@group(0) @binding(4) var<storage, read_write> out: array<f32>;

fn normal3(i: u32) -> vec3<f32> {
    return vec3<f32>(normal[3u * i], normal[3u * i + 1u], normal[3u * i + 2u]);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let f = flat_index(gid, nwg);
    if f >= p.faces {
        return;
    }
    var s = normal3(f);
    for (var i = nb_off[f]; i < nb_off[f + 1u]; i++) {
        s += normal3(nb[i]);
    }
    let len = length(s);
    var n = vec3<f32>(0.0);
    if len > 0.0 {
        n = s / len;
    }
    out[3u * f] = n.x;
    out[3u * f + 1u] = n.y;
    out[3u * f + 2u] = n.z;
}
