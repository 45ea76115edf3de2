// Shared by every kernel: prepended (after the generated constants) to each shader source.

// EMPTY, WG, NO_SLOT, ACT_*, CATEGORIES and LOSS_EXTRA come from the generated prelude
// (gpu::kernels::prelude), so Rust and WGSL cannot disagree.

fn lrelu(x: f32, slope: f32) -> f32 {
    return select(x * slope, x, x >= 0.0);
}

fn sigmoid(x: f32) -> f32 {
    return 1.0 / (1.0 + exp(-x));
}

// Flat index of a 1-D problem dispatched as (x, y) workgroups of WG threads, so problems
// larger than 65535 workgroups fit.
fn flat_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WG;
}

// The per-group kernels (patch_frame, filter, col_sum) run one body in three forms, which
// the per_group_*.wgsl frames give: one thread per group, or a workgroup of WG threads per
// group. A body strides its loops by `count` from `index` and combines with `reduce3`.
struct Lane {
    // This thread's index among the group's threads, and their number.
    index: u32,
    count: u32,
    // Its subgroup's index in the workgroup, and their number (0 and 1 without subgroups).
    sub: u32,
    subs: u32,
}

const RED_SUM: u32 = 0u;
const RED_MIN: u32 = 1u;
const RED_MAX: u32 = 2u;

fn combine3(a: vec3<f32>, b: vec3<f32>, op: u32) -> vec3<f32> {
    switch op {
        case RED_MIN: {
            return min(a, b);
        }
        case RED_MAX: {
            return max(a, b);
        }
        default: {
            return a + b;
        }
    }
}
