// `--passes auto`'s settling signal: Σ over faces of the angle between each face's filtered
// normal and its normal at the pass's input, radians, as atan2(|a × b|, a · b); 0 where either
// is not a unit vector (degenerate faces). out[0] = the sum. A per-group body run as one
// workgroup (per_group_workgroup.wgsl): each of the WG threads sums every WG-th face, then
// `reduce3` combines them in a fixed order (deterministic, no atomics); the CPU computes the
// same in net::normal_shift_sum.

struct Params { faces: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> filtered: array<f32>;
@group(0) @binding(2) var<storage, read> input: array<f32>;
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

fn per_group(g: u32, lane: Lane) {
    var s = 0.0;
    for (var f = lane.index; f < p.faces; f += lane.count) {
        let a = vec3<f32>(filtered[3u * f], filtered[3u * f + 1u], filtered[3u * f + 2u]);
        let b = vec3<f32>(input[3u * f], input[3u * f + 1u], input[3u * f + 2u]);
        if dot(a, a) >= 0.25 && dot(b, b) >= 0.25 {
            s += atan2(length(cross(a, b)), dot(a, b));
        }
    }
    let t = reduce3(vec3<f32>(s, 0.0, 0.0), RED_SUM, lane).x;
    if lane.index == 0u {
        out[0] = t;
    }
}
