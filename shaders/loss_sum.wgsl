// Adds a training step's three losses, summed over its patches, and its patch count into a
// running total (acc = [L_n, L_cls, L_normal, patches]), so the trainer reads losses back
// every few steps instead of after each one. One workgroup: each thread sums every WG-th
// patch, then a fixed tree in workgroup memory (deterministic, no atomics).

struct Params { patches: u32, width: u32, offset: u32, pad: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> patch_out: array<f32>;
@group(0) @binding(2) var<storage, read_write> acc: array<f32>;

var<workgroup> part: array<vec3<f32>, WG>;

@compute @workgroup_size(WG)
fn main(@builtin(local_invocation_index) l: u32) {
    var s = vec3<f32>(0.0);
    for (var b = l; b < p.patches; b += WG) {
        let i = b * p.width + p.offset;
        s += vec3<f32>(patch_out[i], patch_out[i + 1u], patch_out[i + 2u]);
    }
    part[l] = s;
    workgroupBarrier();
    for (var h = WG / 2u; h > 0u; h >>= 1u) {
        if l < h {
            part[l] += part[l + h];
        }
        workgroupBarrier();
    }
    if l == 0u {
        acc[0] += part[0].x;
        acc[1] += part[0].y;
        acc[2] += part[0].z;
        acc[3] += f32(p.patches);
    }
}
