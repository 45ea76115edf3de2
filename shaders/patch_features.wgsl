// Per stacked row: [R n_j, R (s (c_j − c_i)), a^M_j / π, 0] (8 floats, the last is padding so
// the first GEMM reads whole vec4s).

struct Params { rows: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> normal: array<f32>;
@group(0) @binding(2) var<storage, read> centroid: array<f32>;
@group(0) @binding(3) var<storage, read> angle: array<f32>;
@group(0) @binding(4) var<storage, read> row_patch: array<u32>;
@group(0) @binding(5) var<storage, read> row_face: array<u32>;
@group(0) @binding(6) var<storage, read> frame: array<f32>;
@group(0) @binding(7) var<storage, read_write> x: array<act>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let r = flat_index(gid, nwg);
    if r >= p.rows {
        return;
    }
    let q = row_patch[r];
    let f = row_face[r];
    let o = 16u * q;
    let r0 = vec3<f32>(frame[o], frame[o + 1u], frame[o + 2u]);
    let r1 = vec3<f32>(frame[o + 3u], frame[o + 4u], frame[o + 5u]);
    let r2 = vec3<f32>(frame[o + 6u], frame[o + 7u], frame[o + 8u]);
    let s = frame[o + 9u];
    let ci = vec3<f32>(frame[o + 10u], frame[o + 11u], frame[o + 12u]);
    let n = vec3<f32>(normal[3u * f], normal[3u * f + 1u], normal[3u * f + 2u]);
    let c = (vec3<f32>(centroid[3u * f], centroid[3u * f + 1u], centroid[3u * f + 2u]) - ci) * s;
    let b = 8u * r;
    x[b] = act(dot(r0, n));
    x[b + 1u] = act(dot(r1, n));
    x[b + 2u] = act(dot(r2, n));
    x[b + 3u] = act(dot(r0, c));
    x[b + 4u] = act(dot(r1, c));
    x[b + 5u] = act(dot(r2, c));
    x[b + 6u] = act(angle[f] / 3.14159265358979);
    x[b + 7u] = act(0.0);
}
