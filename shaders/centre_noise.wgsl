// The noise the network predicts for one chunk's centre faces: Σ over its patches of
// 1 − W^n of the patch's first row (its centre face; W^n's target is 1 − angle/π), written to
// out[slot], one slot per chunk. A per-group body run as one workgroup
// (per_group_workgroup.wgsl): each of the WG threads sums every WG-th patch, then `reduce3`
// combines them in a fixed order (deterministic, no atomics). `--passes auto` reads these
// sums back to decide whether to run another pass.

struct Params { patches: u32, slot: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> wn: array<act>;
@group(0) @binding(2) var<storage, read> row_off: array<u32>;
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

fn per_group(g: u32, lane: Lane) {
    var s = 0.0;
    for (var i = lane.index; i < p.patches; i += lane.count) {
        s += 1.0 - f32(wn[row_off[i]]);
    }
    let t = reduce3(vec3<f32>(s, 0.0, 0.0), RED_SUM, lane).x;
    if lane.index == 0u {
        out[p.slot] = t;
    }
}
