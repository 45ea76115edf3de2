// Losses of spec §6 per patch and their gradients at the network's outputs, one thread per
// patch: L_Mn (mean squared error of W^n against ŵ^n over the valid rows), softmax
// cross-entropy of the logits, and L_normal = 1 − cos(Σ w_j n_j, n̂) with w_j = W^n_j · W^g_j.
// Gradients are scaled by the stage weights and 1/B (batch mean), as on the CPU.
// Inputs and outputs are packed so the kernel stays within 8 storage buffers:
//   row_targets [rows, 4] = (ŵ^n, noisy world normal xyz), patch_targets [B, 4] = (n̂ xyz, label),
//   patch_out [B, n + 7] = (dL/dW^g (n), L_Mn, L_cls, L_normal, dL/dlogits (4)).

struct Params { patches: u32, n: u32, w_mn: f32, w_cls: f32, w_norm: f32, inv_b: f32, p0: u32, p1: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> wn: array<f32>;
@group(0) @binding(2) var<storage, read> wg: array<f32>;
@group(0) @binding(3) var<storage, read> logits: array<f32>;
@group(0) @binding(4) var<storage, read> row_targets: array<f32>;
@group(0) @binding(5) var<storage, read> patch_targets: array<f32>;
@group(0) @binding(6) var<storage, read> row_off: array<u32>;
@group(0) @binding(7) var<storage, read_write> dwn: array<f32>;
@group(0) @binding(8) var<storage, read_write> patch_out: array<f32>;

fn nrm(r: u32) -> vec3<f32> {
    return vec3<f32>(row_targets[4u * r + 1u], row_targets[4u * r + 2u], row_targets[4u * r + 3u]);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let q = flat_index(gid, nwg);
    if q >= p.patches {
        return;
    }
    let lo = row_off[q];
    let hi = row_off[q + 1u];
    let v = f32(max(hi - lo, 1u));
    let o = q * (p.n + LOSS_EXTRA);
    // L_Mn.
    var lmn = 0.0;
    for (var r = lo; r < hi; r++) {
        let e = wn[r] - row_targets[4u * r];
        lmn += e * e;
        dwn[r] = p.w_mn * 2.0 * e / v * p.inv_b;
    }
    // Cross-entropy.
    var m = -3.4e38;
    for (var c = 0u; c < CATEGORIES; c++) {
        m = max(m, logits[CATEGORIES * q + c]);
    }
    var z = 0.0;
    for (var c = 0u; c < CATEGORIES; c++) {
        z += exp(logits[CATEGORIES * q + c] - m);
    }
    let y = u32(patch_targets[4u * q + 3u]);
    for (var c = 0u; c < CATEGORIES; c++) {
        let sm = exp(logits[CATEGORIES * q + c] - m) / z;
        patch_out[o + p.n + LOSS_EXTRA - CATEGORIES + c] = p.w_cls * (sm - select(0.0, 1.0, c == y)) * p.inv_b;
    }
    let lcls = log(z) + m - logits[CATEGORIES * q + y];
    // L_normal through the filtering sum.
    var s = vec3<f32>(0.0);
    for (var r = lo; r < hi; r++) {
        s += nrm(r) * (wn[r] * wg[q * p.n + (r - lo)]);
    }
    let len = max(length(s), 1e-12);
    let nh = vec3<f32>(patch_targets[4u * q], patch_targets[4u * q + 1u], patch_targets[4u * q + 2u]);
    let cosv = dot(s, nh) / len;
    let ds = -(nh / len - s * (dot(s, nh) / (len * len * len)));
    for (var j = 0u; j < p.n; j++) {
        patch_out[o + j] = 0.0;
    }
    for (var r = lo; r < hi; r++) {
        let dw = dot(ds, nrm(r)) * p.w_norm * p.inv_b;
        dwn[r] += dw * wg[q * p.n + (r - lo)];
        patch_out[o + (r - lo)] = dw * wn[r];
    }
    patch_out[o + p.n] = lmn / v;
    patch_out[o + p.n + 1u] = lcls;
    patch_out[o + p.n + 2u] = 1.0 - cosv;
}
