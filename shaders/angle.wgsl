// Spec §2: a^M = acos(clamp(n · n^M, −1, 1)), zero where either normal is degenerate.

struct Params { faces: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> noisy: array<f32>;
@group(0) @binding(2) var<storage, read> mean: array<f32>;
@group(0) @binding(3) var<storage, read_write> angle: array<f32>;

fn noisy3(i: u32) -> vec3<f32> {
    return vec3<f32>(noisy[3u * i], noisy[3u * i + 1u], noisy[3u * i + 2u]);
}

fn mean3(i: u32) -> vec3<f32> {
    return vec3<f32>(mean[3u * i], mean[3u * i + 1u], mean[3u * i + 2u]);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let f = flat_index(gid, nwg);
    if f >= p.faces {
        return;
    }
    let a = noisy3(f);
    let b = mean3(f);
    var r = 0.0;
    if dot(a, a) > 0.0 && dot(b, b) > 0.0 {
        r = acos(clamp(dot(a, b), -1.0, 1.0));
    }
    angle[f] = r;
}
