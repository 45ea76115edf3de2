// The noise the network predicts for one chunk's centre faces: Σ over its patches of
// 1 − W^n of the patch's first row (its centre face; W^n's target is 1 − angle/π), written to
// out[slot], one slot per chunk. One workgroup, a fixed-order tree: deterministic, no atomics.
// `--passes auto` reads these sums back to decide whether to run another pass.

struct Params { patches: u32, slot: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> wn: array<act>;
@group(0) @binding(2) var<storage, read> row_off: array<u32>;
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

var<workgroup> part: array<f32, 64>;

@compute @workgroup_size(64)
fn main(@builtin(local_invocation_index) l: u32) {
    var s = 0.0;
    for (var i = l; i < p.patches; i += 64u) {
        s += 1.0 - f32(wn[row_off[i]]);
    }
    part[l] = s;
    workgroupBarrier();
    for (var h = 32u; h > 0u; h >>= 1u) {
        if l < h {
            part[l] += part[l + h];
        }
        workgroupBarrier();
    }
    if l == 0u {
        out[p.slot] = part[0];
    }
}
