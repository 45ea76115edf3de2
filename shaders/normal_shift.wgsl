// `--passes auto`'s settling signal: Σ over faces of the angle between each face's filtered
// normal and its normal at the pass's input, radians, as atan2(|a × b|, a · b); 0 where either
// is not a unit vector (degenerate faces). out[0] = the sum. One workgroup, a fixed-order tree
// (deterministic, no atomics); the CPU computes the same in net::normal_shift_sum.

struct Params { faces: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> filtered: array<f32>;
@group(0) @binding(2) var<storage, read> input: array<f32>;
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

var<workgroup> part: array<f32, 64>;

@compute @workgroup_size(64)
fn main(@builtin(local_invocation_index) l: u32) {
    var s = 0.0;
    for (var f = l; f < p.faces; f += 64u) {
        let a = vec3<f32>(filtered[3u * f], filtered[3u * f + 1u], filtered[3u * f + 2u]);
        let b = vec3<f32>(input[3u * f], input[3u * f + 1u], input[3u * f + 2u]);
        if dot(a, a) >= 0.25 && dot(b, b) >= 0.25 {
            s += atan2(length(cross(a, b)), dot(a, b));
        }
    }
    part[l] = s;
    workgroupBarrier();
    for (var h = 32u; h > 0u; h >>= 1u) {
        if l < h {
            part[l] += part[l + h];
        }
        workgroupBarrier();
    }
    if l == 0u {
        out[0] = part[0];
    }
}
