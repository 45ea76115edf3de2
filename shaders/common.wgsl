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
