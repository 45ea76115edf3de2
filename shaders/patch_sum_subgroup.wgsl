// Per-patch sums of row vectors, subgroup form: an entry point added after patch_sum.wgsl
// (the one-thread-per-output form, whose parameters and bindings it uses; module
// `patch_sum_subgroup`). One workgroup per patch; each subgroup takes every
// num_subgroups-th column, its invocations every lanes-th row, and subgroupAdd combines them.

@compute @workgroup_size(WG)
fn main_subgroup(
    @builtin(workgroup_id) group_id: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(subgroup_id) sid: u32,
    @builtin(num_subgroups) nsg: u32,
) {
    let q = group_id.x + group_id.y * nwg.x;
    if q >= p.patches {
        return;
    }
    let rank = subgroupExclusiveAdd(1u);
    let lanes = subgroupAdd(1u);
    let lo = row_off[q];
    let hi = row_off[q + 1u];
    for (var o = sid; o < p.width; o += nsg) {
        var s = 0.0;
        for (var r = lo + rank; r < hi; r += lanes) {
            s += x[r * p.stride + p.off + o];
        }
        let t = subgroupAdd(s);
        if rank == 0u {
            out[q * p.width + o] = t;
        }
    }
}
