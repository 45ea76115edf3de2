// Per-patch sums of row vectors, subgroup form (patch_sum.wgsl is the one-thread-per-output
// form): one workgroup per patch; each subgroup takes every num_subgroups-th column, its
// invocations every lanes-th row, and subgroupAdd combines them.

struct Params { patches: u32, width: u32, stride: u32, off: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read> row_off: array<u32>;
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(WG)
fn main(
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
