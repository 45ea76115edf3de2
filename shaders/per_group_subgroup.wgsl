// The per-group kernels' frame, subgroup form (devices with wgpu::Features::SUBGROUP): one
// workgroup of WG threads per group like per_group_workgroup.wgsl, but `reduce3` combines
// within each subgroup with one subgroup operation, then the subgroups' results (one slot
// each, in subgroup order: deterministic for a device) in workgroup memory. Works for any
// subgroup size. Every thread of the workgroup must call it; all get the result.

var<workgroup> red: array<vec3<f32>, WG>;

fn subgroup_reduce3(v: vec3<f32>, op: u32) -> vec3<f32> {
    switch op {
        case RED_MIN: {
            return subgroupMin(v);
        }
        case RED_MAX: {
            return subgroupMax(v);
        }
        default: {
            return subgroupAdd(v);
        }
    }
}

fn reduce3(v: vec3<f32>, op: u32, lane: Lane) -> vec3<f32> {
    let s = subgroup_reduce3(v, op);
    // One writer per subgroup: its first active invocation.
    if lane.index == subgroupBroadcastFirst(lane.index) {
        red[lane.sub] = s;
    }
    workgroupBarrier();
    var r = red[0];
    for (var i = 1u; i < lane.subs; i++) {
        r = combine3(r, red[i], op);
    }
    workgroupBarrier();
    return r;
}

@compute @workgroup_size(WG)
fn main(
    @builtin(workgroup_id) group_id: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) l: u32,
    @builtin(subgroup_id) sid: u32,
    @builtin(num_subgroups) nsg: u32,
) {
    per_group(group_id.x + group_id.y * nwg.x, Lane(l, WG, sid, nsg));
}
