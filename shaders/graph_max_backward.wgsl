// GraphConv backward through the neighbour max: from dh [rows, out] (at h_stride/h_off), the
// forward's pre-activation and arg-max rows, writes [dv | dn] as [rows, 2·out]: dv = dh·LReLU'(pre)
// (the W_self path and the bias), dn[k] = Σ over rows j that list k of dv[j] where k was j's
// arg-max (the W_nb path). The reverse lists are CSR (rev_off, rev), so this is a gather:
// deterministic, no atomics. [dv | dn] against the stacked [W_self; W_nb] gives dW and dX in
// one GEMM each.

struct Params { rows: u32, out: u32, h_stride: u32, h_off: u32, slope: f32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> dh: array<f32>;
@group(0) @binding(2) var<storage, read> pre: array<f32>;
@group(0) @binding(3) var<storage, read> arg: array<u32>;
@group(0) @binding(4) var<storage, read> rev_off: array<u32>;
@group(0) @binding(5) var<storage, read> rev: array<u32>;
@group(0) @binding(6) var<storage, read_write> dvn: array<f32>;

fn dv(r: u32, o: u32) -> f32 {
    let d = dh[r * p.h_stride + p.h_off + o];
    return select(d, d * p.slope, pre[r * p.out + o] < 0.0);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.rows * p.out {
        return;
    }
    let k = i / p.out;
    let o = i % p.out;
    var dn = 0.0;
    for (var e = rev_off[k]; e < rev_off[k + 1u]; e++) {
        let j = rev[e];
        if arg[j * p.out + o] == k {
            dn += dv(j, o);
        }
    }
    dvn[k * 2u * p.out + o] = dv(k, o);
    dvn[k * 2u * p.out + p.out + o] = dn;
}
