// The per-group kernels' frame, one-thread form (software rasterisers, whose barriers are
// slow): each thread takes a whole group (a patch) alone, so `reduce3` has nothing to combine.
// Prepended to a body that defines `per_group(q, lane)`; the workgroup and subgroup forms
// (per_group_workgroup.wgsl, per_group_subgroup.wgsl) run the same body with WG threads.

fn reduce3(v: vec3<f32>, op: u32, lane: Lane) -> vec3<f32> {
    return v;
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    per_group(flat_index(gid, nwg), Lane(0u, 1u, 0u, 1u));
}
