// The per-group kernels' frame, workgroup form: one workgroup of WG threads per group (a
// patch, a column; folded into y past the per-dimension limit); `reduce3` combines one value
// from every thread with a fixed-shape tree in workgroup memory, so results are deterministic.
// Every thread of the workgroup must call it (it has barriers); all get the result.

var<workgroup> red: array<vec3<f32>, WG>;

fn reduce3(v: vec3<f32>, op: u32, lane: Lane) -> vec3<f32> {
    red[lane.index] = v;
    workgroupBarrier();
    for (var h = WG / 2u; h > 0u; h >>= 1u) {
        if lane.index < h {
            red[lane.index] = combine3(red[lane.index], red[lane.index + h], op);
        }
        workgroupBarrier();
    }
    let r = red[0];
    // Nobody writes `red` again before everyone has read it.
    workgroupBarrier();
    return r;
}

@compute @workgroup_size(WG)
fn main(
    @builtin(workgroup_id) group_id: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) l: u32,
) {
    per_group(group_id.x + group_id.y * nwg.x, Lane(l, WG, 0u, 1u));
}
