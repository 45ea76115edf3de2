// GraphConv's neighbour step: h = LReLU(self + max_{k ∈ N(j)} nb_k), from the GEMM output
// [rows, 2·out] (W_self x + b in the first half, W_nb x in the second). Adjacency per row is
// four slot numbers packed in bytes (NO_SLOT = none); rows of a patch are contiguous.

struct Params { rows: u32, out: u32, h_stride: u32, h_off: u32, slope: f32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> sn: array<act>;
@group(0) @binding(2) var<storage, read> row_patch: array<u32>;
@group(0) @binding(3) var<storage, read> row_adj: array<u32>;
@group(0) @binding(4) var<storage, read> row_off: array<u32>;
@group(0) @binding(5) var<storage, read_write> h: array<act>;
// Training only (entry point `train`): the pre-activation and the arg-max row of each output.
@group(0) @binding(6) var<storage, read_write> pre: array<f32>;
@group(0) @binding(7) var<storage, read_write> arg: array<u32>;

struct NbMax {
    pre: f32,
    at: u32,
}

// Pre-activation and arg-max row of output `i`.
fn neighbour_max(i: u32) -> NbMax {
    let r = i / p.out;
    let o = i % p.out;
    let base = row_off[row_patch[r]];
    let packed = row_adj[r];
    let w2 = 2u * p.out;
    var m = -3.4e38;
    var at = r;
    for (var e = 0u; e < 4u; e++) {
        let slot = (packed >> (8u * e)) & 0xffu;
        if slot != NO_SLOT {
            let v = f32(sn[(base + slot) * w2 + p.out + o]);
            if v > m {
                m = v;
                at = base + slot;
            }
        }
    }
    return NbMax(f32(sn[r * w2 + o]) + m, at);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.rows * p.out {
        return;
    }
    let r = i / p.out;
    let o = i % p.out;
    h[r * p.h_stride + p.h_off + o] = act(lrelu(neighbour_max(i).pre, p.slope));
}

@compute @workgroup_size(64)
fn train(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.rows * p.out {
        return;
    }
    let r = i / p.out;
    let o = i % p.out;
    let va = neighbour_max(i);
    h[r * p.h_stride + p.h_off + o] = act(lrelu(va.pre, p.slope));
    pre[i] = va.pre;
    arg[i] = va.at;
}
