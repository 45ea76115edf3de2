//! Training ops on the CPU: each op of spec §3 as a recording forward (keeping what its
//! backward needs) and its hand-derived backward. The GPU ports live in `gpu::grad_ops`.
//!
//! Shapes follow `cpu::ops`: valid rows of all patches stacked, per-patch tensors `[B, ·]`.
//! Scatters (GraphConv's arg-max routing, pooling) run sequentially, so gradients are
//! deterministic.

use super::ops::{gemm_strided, gemm_strided_new, gemm_xwt_new, Rows};
use super::simd::simd_dispatch;
use crate::net::arch::tensor_of;
use crate::net::{Act, Model, Param};
use crate::patch::{ADJ, EMPTY};
use std::collections::BTreeMap;

/// Gradients by tensor name (same names and shapes as the model).
pub type Grads = BTreeMap<String, Vec<f32>>;

simd_dispatch! {
    /// `act(v)` elementwise (the activation chosen once, outside the loop, so that it
    /// vectorises).
    fn act_fwd(v: &[f32], act: Act, slope: f32) -> Vec<f32> {
        match act {
            Act::Linear => v.to_vec(),
            Act::LRelu => v.iter().map(|&x| if x < 0.0 { x * slope } else { x }).collect(),
            Act::Sigmoid => v.iter().map(|&x| act.apply(x, slope)).collect(),
        }
    }
}

simd_dispatch! {
    /// dv from dy through the activation, given the pre-activation v (the sigmoid's output is
    /// recomputed from it: the same function of the same value, so the same bits).
    fn act_bwd(dy: &[f32], v: &[f32], act: Act, slope: f32) -> Vec<f32> {
        let pairs = dy.iter().zip(v);
        match act {
            Act::Linear => dy.to_vec(),
            Act::LRelu => pairs
                .map(|(&d, &x)| if x < 0.0 { d * slope } else { d })
                .collect(),
            Act::Sigmoid => pairs
                .map(|(&d, &x)| {
                    let s = act.apply(x, slope);
                    d * s * (1.0 - s)
                })
                .collect(),
        }
    }
}

simd_dispatch! {
    /// `v[r, o] += b[o]` over the `b.len()`-wide rows of `v`.
    fn add_bias(v: &mut [f32], b: &[f32]) {
        for row in v.chunks_exact_mut(b.len()) {
            for (a, &bo) in row.iter_mut().zip(b) {
                *a += bo;
            }
        }
    }
}

fn add_into(g: &mut Grads, name: &str, v: &[f32]) {
    let t = g
        .get_mut(name)
        .unwrap_or_else(|| panic!("no gradient slot {name}"));
    for (a, b) in t.iter_mut().zip(v) {
        *a += b;
    }
}

/// y = x Wᵀ (`w` is `[out, ws]` and the product uses columns `w_off..w_off + k`).
fn mm_xwt(
    x: &[f32],
    rows: usize,
    k: usize,
    w: &[f32],
    ws: usize,
    w_off: usize,
    out: usize,
) -> Vec<f32> {
    gemm_xwt_new(x, k, &w[w_off..], ws, rows, k, out)
}

/// dx = dy W (columns `w_off..w_off + k` of `[out, ws]` weights).
fn mm_dy_w(
    dy: &[f32],
    rows: usize,
    out: usize,
    w: &[f32],
    ws: usize,
    w_off: usize,
    k: usize,
) -> Vec<f32> {
    gemm_strided_new(rows, k, out, dy, out, 1, &w[w_off..], ws, 1)
}

/// dW[:, w_off..w_off + k] += dyᵀ x into a `[out, ws]` gradient.
#[allow(clippy::too_many_arguments)]
fn mm_dyt_x(
    dw: &mut [f32],
    ws: usize,
    w_off: usize,
    dy: &[f32],
    rows: usize,
    out: usize,
    x: &[f32],
    k: usize,
) {
    gemm_strided(
        out,
        k,
        rows,
        &mut dw[w_off..],
        ws,
        1,
        dy,
        1,
        out,
        x,
        k,
        1,
        true,
    );
}

simd_dispatch! {
    /// Column sums of a `[rows, out]` matrix (rows added in order).
    fn col_sums(dy: &[f32], rows: usize, out: usize) -> Vec<f32> {
        let mut s = vec![0.0; out];
        for row in dy[..rows * out].chunks_exact(out.max(1)) {
            for (a, &x) in s.iter_mut().zip(row) {
                *a += x;
            }
        }
        s
    }
}

/// A Linear layer's forward record (the output is recomputed from `v` where the backward
/// needs it: the sigmoid's derivative).
pub struct LinCache {
    x: Vec<f32>,
    rows: usize,
    input: usize,
    v: Vec<f32>,
    act: Act,
}

/// `act(x Wᵀ + b)` for layer `name`, keeping what the backward needs (`x` is kept, not
/// copied).
pub fn lin_fwd(
    model: &Model,
    name: &str,
    x: Vec<f32>,
    rows: usize,
    input: usize,
    act: Act,
) -> (Vec<f32>, LinCache) {
    let w = model.get(&tensor_of(name, Param::W));
    let b = model.get(&tensor_of(name, Param::B));
    let out = b.len();
    let mut v = mm_xwt(&x, rows, input, w, input, 0, out);
    add_bias(&mut v, b);
    let y = act_fwd(&v, act, model.config.slope);
    (
        y,
        LinCache {
            x,
            rows,
            input,
            v,
            act,
        },
    )
}

/// Backward of [`lin_fwd`]: accumulates dW, db; returns dx.
pub fn lin_bwd(model: &Model, name: &str, c: &LinCache, dy: &[f32], g: &mut Grads) -> Vec<f32> {
    let w = model.get(&tensor_of(name, Param::W));
    let out = w.len() / c.input;
    let slope = model.config.slope;
    let dv = act_bwd(dy, &c.v, c.act, slope);
    mm_dyt_x(
        g.get_mut(&tensor_of(name, Param::W)).unwrap(),
        c.input,
        0,
        &dv,
        c.rows,
        out,
        &c.x,
        c.input,
    );
    add_into(g, &tensor_of(name, Param::B), &col_sums(&dv, c.rows, out));
    mm_dy_w(&dv, c.rows, out, w, c.input, 0, c.input)
}

/// A GraphConv's forward record: input, pre-activation and the arg-max row of every output.
pub struct GcCache {
    x: Vec<f32>,
    rows: usize,
    input: usize,
    v: Vec<f32>,
    arg: Vec<u32>,
}

/// `[W_self; W_nb]`, `[2·out, input]`: both products of a GraphConv (forward and backward)
/// as one GEMM of twice the width, which packs its operand once instead of twice.
fn stacked_weights(model: &Model, name: &str) -> Vec<f32> {
    let ws = model.get(&tensor_of(name, Param::WSelf));
    let wn = model.get(&tensor_of(name, Param::WNb));
    let mut w = Vec::with_capacity(ws.len() + wn.len());
    w.extend_from_slice(ws);
    w.extend_from_slice(wn);
    w
}

/// GraphConv forward (spec §3) recording the arg-max neighbour of every output (`x` is
/// kept, not copied).
pub fn gc_fwd(
    model: &Model,
    name: &str,
    x: Vec<f32>,
    rows: usize,
    input: usize,
    adj: &[u32],
) -> (Vec<f32>, GcCache) {
    let b = model.get(&tensor_of(name, Param::B));
    let out = b.len();
    // [x W_selfᵀ | x W_nbᵀ] per row.
    let sn = mm_xwt(
        &x,
        rows,
        input,
        &stacked_weights(model, name),
        input,
        0,
        2 * out,
    );
    let mut v = vec![0.0; rows * out];
    let mut arg = vec![0u32; rows * out];
    neighbour_argmax(&mut v, &mut arg, &sn, &adj[..rows * ADJ], b);
    let h = act_fwd(&v, Act::LRelu, model.config.slope);
    (
        h,
        GcCache {
            x,
            rows,
            input,
            v,
            arg,
        },
    )
}

simd_dispatch! {
    /// GraphConv's pre-activation `v_j = s_j + max over N(j) of nb_k + b` and the row `k`
    /// each maximum came from (the first of equals, in adjacency order), from `sn` = `[s | nb]`
    /// per row; one pass per row over whole neighbour rows so that the compare-and-select
    /// vectorises (a loop per output over the neighbours took a quarter of a training step).
    fn neighbour_argmax(v: &mut [f32], arg: &mut [u32], sn: &[f32], adj: &[u32], b: &[f32]) {
        const _: () = assert!(ADJ == 4, "the max below reads four neighbour rows");
        let out = b.len();
        for (r, (vr, ar)) in v
            .chunks_exact_mut(out)
            .zip(arg.chunks_exact_mut(out))
            .enumerate()
        {
            let a: [u32; ADJ] = adj[r * ADJ..(r + 1) * ADJ].try_into().expect("ADJ entries");
            debug_assert_eq!(a[0] as usize, r, "adjacency entry 0 is the row itself");
            // An absent neighbour reads the row itself, which never wins a strict compare.
            let k = a.map(|k| if k == EMPTY { r as u32 } else { k });
            let nb = |k: u32| &sn[k as usize * 2 * out + out..(k as usize + 1) * 2 * out];
            let sr = &sn[r * 2 * out..r * 2 * out + out];
            let lanes = vr
                .iter_mut()
                .zip(ar.iter_mut())
                .zip(sr)
                .zip(nb(k[0]))
                .zip(nb(k[1]))
                .zip(nb(k[2]))
                .zip(nb(k[3]))
                .zip(b);
            for (((((((v, at), &s), &n0), &n1), &n2), &n3), &bo) in lanes {
                let (mut best, mut arg) = (n0, k[0]);
                for (x, kk) in [(n1, k[1]), (n2, k[2]), (n3, k[3])] {
                    let gt = x > best;
                    best = if gt { x } else { best };
                    arg = if gt { kk } else { arg };
                }
                *v = s + best + bo;
                *at = arg;
            }
        }
    }
}

simd_dispatch! {
    /// GraphConv's backward routing: `dv = dh` through the Leaky ReLU, and `dn_k = Σ dv_j` over
    /// the outputs whose maximum came from row `k`, as masked adds over each row's [`ADJ`]
    /// neighbour rows (vectorised; each output adds to exactly one of them, in row order as a
    /// scatter would).
    fn gc_route(
        dv: &mut [f32],
        dn: &mut [f32],
        dh: &[f32],
        c: &GcCache,
        adj: &[u32],
        out: usize,
        slope: f32,
    ) {
        let (v, arg) = (&c.v, &c.arg);
        for (d, (&g, &x)) in dv.iter_mut().zip(dh.iter().zip(v)) {
            *d = if x < 0.0 { g * slope } else { g };
        }
        for r in 0..adj.len() / ADJ {
            let (dvr, ar) = (&dv[r * out..(r + 1) * out], &arg[r * out..(r + 1) * out]);
            for &k in &adj[r * ADJ..(r + 1) * ADJ] {
                if k == EMPTY {
                    continue;
                }
                let dst = &mut dn[k as usize * out..(k as usize + 1) * out];
                for ((o, &d), &a) in dst.iter_mut().zip(dvr).zip(ar) {
                    *o += if a == k { d } else { 0.0 };
                }
            }
        }
    }
}

/// Backward of [`gc_fwd`]: the neighbour term's gradient goes to the recorded arg-max row.
/// With `d = [dv | dn]` per row, both weight gradients are one product `dᵀ x` and dx is one
/// product `d [W_self; W_nb]` — made only when `want_dx` (a stack's first layer reads the
/// patch features, which need none). `adj` is the adjacency the forward ran on.
pub fn gc_bwd(
    model: &Model,
    name: &str,
    c: &GcCache,
    adj: &[u32],
    dh: &[f32],
    g: &mut Grads,
    want_dx: bool,
) -> Option<Vec<f32>> {
    let out = model.get(&tensor_of(name, Param::B)).len();
    let w2 = 2 * out;
    let mut dv = vec![0.0f32; c.rows * out];
    let mut dn = vec![0.0f32; c.rows * out];
    gc_route(
        &mut dv,
        &mut dn,
        dh,
        c,
        &adj[..c.rows * ADJ],
        out,
        model.config.slope,
    );
    let mut d = Vec::with_capacity(c.rows * w2);
    for (a, b) in dv.chunks_exact(out).zip(dn.chunks_exact(out)) {
        d.extend_from_slice(a);
        d.extend_from_slice(b);
    }
    let mut dw = vec![0.0f32; w2 * c.input];
    mm_dyt_x(&mut dw, c.input, 0, &d, c.rows, w2, &c.x, c.input);
    add_into(g, &tensor_of(name, Param::WSelf), &dw[..out * c.input]);
    add_into(g, &tensor_of(name, Param::WNb), &dw[out * c.input..]);
    add_into(g, &tensor_of(name, Param::B), &col_sums(&dv, c.rows, out));
    want_dx.then(|| {
        mm_dy_w(
            &d,
            c.rows,
            w2,
            &stacked_weights(model, name),
            c.input,
            0,
            c.input,
        )
    })
}

/// Masked max/mean pooling forward: `[B, 2w]` and the arg-max row of each max.
pub fn pool_fwd(h: &[f32], w: usize, off: &[usize]) -> (Vec<f32>, Vec<u32>) {
    let b = off.len() - 1;
    let mut g = vec![0.0; b * 2 * w];
    let mut arg = vec![0u32; b * w];
    for p in 0..b {
        let n = (off[p + 1] - off[p]).max(1) as f32;
        for o in 0..w {
            let (mut best, mut at, mut sum) = (f32::NEG_INFINITY, off[p], 0.0);
            for r in off[p]..off[p + 1] {
                let v = h[r * w + o];
                if v > best {
                    best = v;
                    at = r;
                }
                sum += v;
            }
            g[p * 2 * w + o] = if off[p + 1] > off[p] { best } else { 0.0 };
            g[p * 2 * w + w + o] = sum / n;
            arg[p * w + o] = at as u32;
        }
    }
    (g, arg)
}

/// Backward of [`pool_fwd`]: max to its arg-max row, mean spread evenly.
pub fn pool_bwd(dg: &[f32], arg: &[u32], w: usize, off: &[usize], dh: &mut [f32]) {
    for p in 0..off.len() - 1 {
        let n = (off[p + 1] - off[p]).max(1) as f32;
        for o in 0..w {
            if off[p + 1] > off[p] {
                dh[arg[p * w + o] as usize * w + o] += dg[p * 2 * w + o];
            }
            for r in off[p]..off[p + 1] {
                dh[r * w + o] += dg[p * 2 * w + w + o] / n;
            }
        }
    }
}

/// First per-row MLP layer on `[F_j, z_patch]`: forward record (F itself stays with its
/// GraphConv stack and is given to [`split_bwd`] again).
pub struct SplitCache {
    fw: usize,
    z: Vec<f32>,
    zw: usize,
    v: Vec<f32>,
}

/// `LReLU(W_F F_j + W_z z_p + b)` with the z half once per patch.
pub fn split_fwd(
    model: &Model,
    name: &str,
    f: &[f32],
    fw: usize,
    z: &[f32],
    zw: usize,
    rows: &Rows,
) -> (Vec<f32>, SplitCache) {
    let w = model.get(&tensor_of(name, Param::W));
    let b = model.get(&tensor_of(name, Param::B));
    let out = b.len();
    let ws = fw + zw;
    let bp = rows.off.len() - 1;
    let u = mm_xwt(z, bp, zw, w, ws, fw, out);
    let mut v = mm_xwt(f, rows.len(), fw, w, ws, 0, out);
    for (r, vr) in v.chunks_exact_mut(out).enumerate() {
        let up = &u[rows.patch[r] as usize * out..][..out];
        for ((a, &uo), &bo) in vr.iter_mut().zip(up).zip(b) {
            *a += uo + bo;
        }
    }
    let y = act_fwd(&v, Act::LRelu, model.config.slope);
    (
        y,
        SplitCache {
            fw,
            z: z.to_vec(),
            zw,
            v,
        },
    )
}

/// Backward of [`split_fwd`] (`f` the F it ran on): returns (dF, dz).
pub fn split_bwd(
    model: &Model,
    name: &str,
    c: &SplitCache,
    f: &[f32],
    dy: &[f32],
    rows: &Rows,
    g: &mut Grads,
) -> (Vec<f32>, Vec<f32>) {
    let w = model.get(&tensor_of(name, Param::W));
    let ws = c.fw + c.zw;
    let out = w.len() / ws;
    let slope = model.config.slope;
    let dv: Vec<f32> = dy
        .iter()
        .zip(&c.v)
        .map(|(&d, &x)| if x < 0.0 { d * slope } else { d })
        .collect();
    let bp = rows.off.len() - 1;
    let mut du = vec![0.0f32; bp * out];
    for (r, dvr) in dv.chunks_exact(out).enumerate() {
        let dup = &mut du[rows.patch[r] as usize * out..][..out];
        for (a, &x) in dup.iter_mut().zip(dvr) {
            *a += x;
        }
    }
    let gw = g.get_mut(&tensor_of(name, Param::W)).unwrap();
    mm_dyt_x(gw, ws, 0, &dv, rows.len(), out, f, c.fw);
    mm_dyt_x(gw, ws, c.fw, &du, bp, out, &c.z, c.zw);
    add_into(g, &tensor_of(name, Param::B), &col_sums(&du, bp, out));
    let df = mm_dy_w(&dv, rows.len(), out, w, ws, 0, c.fw);
    let dz = mm_dy_w(&du, bp, out, w, ws, c.fw, c.zw);
    (df, dz)
}

/// σ_j = G_j · G_0 / d for the rows of each patch, `[B, n]` (padding 0).
pub fn sim_fwd(gm: &[f32], d: usize, rows: &Rows, n: usize) -> Vec<f32> {
    crate::cpu::similarity(gm, d, rows, n)
}

/// Backward of the similarity: dG_j += dσ_j G_0 / d and dG_0 += Σ_j dσ_j G_j / d.
pub fn sim_bwd(ds: &[f32], gm: &[f32], d: usize, rows: &Rows, n: usize) -> Vec<f32> {
    let mut dg = vec![0.0f32; gm.len()];
    for p in 0..rows.off.len() - 1 {
        let r0 = rows.off[p];
        for (j, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
            let s = ds[p * n + j] / d as f32;
            for k in 0..d {
                dg[r * d + k] += s * gm[r0 * d + k];
                dg[r0 * d + k] += s * gm[r * d + k];
            }
        }
    }
    dg
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn strided_products_match_naive_loops() {
        let mut rng = Rng::new(1);
        for (rows, k, out) in [(36usize, 7usize, 4usize), (5, 3, 2), (70, 16, 8)] {
            let x: Vec<f32> = (0..rows * k).map(|_| rng.normal() as f32).collect();
            let dy: Vec<f32> = (0..rows * out).map(|_| rng.normal() as f32).collect();
            let mut dw = vec![0.0f32; out * k];
            mm_dyt_x(&mut dw, k, 0, &dy, rows, out, &x, k);
            for o in 0..out {
                for j in 0..k {
                    let want: f32 = (0..rows).map(|r| dy[r * out + o] * x[r * k + j]).sum();
                    assert!(
                        (dw[o * k + j] - want).abs() < 1e-4,
                        "({rows},{k},{out}) dW[{o},{j}] {} vs {want}",
                        dw[o * k + j]
                    );
                }
            }
        }
    }
}
