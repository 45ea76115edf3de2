// Masked pooling per patch and channel, subgroup form: entry points added after pool.wgsl
// (the one-thread-per-output form, whose parameters and bindings they use; module
// `pool_subgroup`). One workgroup per patch; each subgroup takes every num_subgroups-th
// channel, its invocations every lanes-th row, and subgroupMax/subgroupAdd combine them. The
// arg-max (entry `train_subgroup`) is the first row attaining the max, as in pool.wgsl. Two
// entries rather than one with a flag: an entry that could write `arg` would need it bound.

struct Pooled { mx: f32, mean: f32, at: u32 }

// Channel o of patch q over rows lo.. hi, `rank` of `lanes` active invocations.
fn pool_channel(q: u32, o: u32, rank: u32, lanes: u32) -> Pooled {
    let lo = row_off[q];
    let hi = row_off[q + 1u];
    var mx = -3.4e38;
    var at = 0xffffffffu;
    var sum = 0.0;
    for (var r = lo + rank; r < hi; r += lanes) {
        let v = f32(h[r * p.h_stride + p.h_off + o]);
        if v > mx {
            mx = v;
            at = r;
        }
        sum += v;
    }
    let best = subgroupMax(mx);
    // Rows grow with the lane's loop, so the smallest row among the lanes holding the max is
    // the first row attaining it.
    let first = subgroupMin(select(0xffffffffu, at, mx == best));
    var out = Pooled(best, subgroupAdd(sum) / f32(max(hi - lo, 1u)), first);
    if hi == lo {
        out = Pooled(0.0, 0.0, lo);
    }
    return out;
}

// Invocations of this subgroup: their rank and number, whatever the subgroup size.
fn lanes() -> vec2<u32> {
    return vec2<u32>(subgroupExclusiveAdd(1u), subgroupAdd(1u));
}

fn store(q: u32, o: u32, r: Pooled) {
    g[q * 2u * p.width + o] = act(r.mx);
    g[q * 2u * p.width + p.width + o] = act(r.mean);
}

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
    let l = lanes();
    for (var o = sid; o < p.width; o += nsg) {
        let r = pool_channel(q, o, l.x, l.y);
        if l.x == 0u {
            store(q, o, r);
        }
    }
}

@compute @workgroup_size(WG)
fn train_subgroup(
    @builtin(workgroup_id) group_id: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(subgroup_id) sid: u32,
    @builtin(num_subgroups) nsg: u32,
) {
    let q = group_id.x + group_id.y * nwg.x;
    if q >= p.patches {
        return;
    }
    let l = lanes();
    for (var o = sid; o < p.width; o += nsg) {
        let r = pool_channel(q, o, l.x, l.y);
        if l.x == 0u {
            store(q, o, r);
            arg[q * p.width + o] = r.at;
        }
    }
}
