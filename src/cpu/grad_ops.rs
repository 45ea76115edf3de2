//! Training ops on the CPU: each op of spec §3 as a recording forward (keeping what its
//! backward needs) and its hand-derived backward. The GPU ports live in `gpu::grad_ops`.
//!
//! Shapes follow `cpu::ops`: valid rows of all patches stacked, per-patch tensors `[B, ·]`.
//! Scatters (GraphConv's arg-max routing, pooling) run sequentially, so gradients are
//! deterministic.

use super::ops::{gemm_strided, Rows};
use crate::net::arch::tensor_of;
use crate::net::{Act, Model, Param};
use crate::patch::{ADJ, EMPTY};
use std::collections::BTreeMap;

/// Gradients by tensor name (same names and shapes as the model).
pub type Grads = BTreeMap<String, Vec<f32>>;

fn act_fwd(v: &[f32], act: Act, slope: f32) -> Vec<f32> {
    v.iter().map(|&x| act.apply(x, slope)).collect()
}

/// dv from dy through the activation (given pre-activation v and output y).
fn act_bwd(dy: &[f32], v: &[f32], y: &[f32], act: Act, slope: f32) -> Vec<f32> {
    dy.iter()
        .zip(v)
        .zip(y)
        .map(|((&d, &x), &s)| match act {
            Act::Linear => d,
            Act::LRelu => {
                if x < 0.0 {
                    d * slope
                } else {
                    d
                }
            }
            Act::Sigmoid => d * s * (1.0 - s),
        })
        .collect()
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
    let mut y = vec![0.0; rows * out];
    gemm_strided(
        rows,
        out,
        k,
        &mut y,
        out,
        1,
        x,
        k,
        1,
        &w[w_off..],
        1,
        ws,
        false,
    );
    y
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
    let mut dx = vec![0.0; rows * k];
    gemm_strided(
        rows,
        k,
        out,
        &mut dx,
        k,
        1,
        dy,
        out,
        1,
        &w[w_off..],
        ws,
        1,
        false,
    );
    dx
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

fn col_sums(dy: &[f32], rows: usize, out: usize) -> Vec<f32> {
    let mut s = vec![0.0; out];
    for r in 0..rows {
        for o in 0..out {
            s[o] += dy[r * out + o];
        }
    }
    s
}

/// A Linear layer's forward record.
pub struct LinCache {
    x: Vec<f32>,
    rows: usize,
    input: usize,
    v: Vec<f32>,
    y: Vec<f32>,
    act: Act,
}

/// `act(x Wᵀ + b)` for layer `name`, keeping what the backward needs.
pub fn lin_fwd(
    model: &Model,
    name: &str,
    x: &[f32],
    rows: usize,
    input: usize,
    act: Act,
) -> (Vec<f32>, LinCache) {
    let w = model.get(&tensor_of(name, Param::W));
    let b = model.get(&tensor_of(name, Param::B));
    let out = b.len();
    let mut v = mm_xwt(x, rows, input, w, input, 0, out);
    for r in 0..rows {
        for o in 0..out {
            v[r * out + o] += b[o];
        }
    }
    let y = act_fwd(&v, act, model.config.slope);
    (
        y.clone(),
        LinCache {
            x: x.to_vec(),
            rows,
            input,
            v,
            y,
            act,
        },
    )
}

/// Backward of [`lin_fwd`]: accumulates dW, db; returns dx.
pub fn lin_bwd(model: &Model, name: &str, c: &LinCache, dy: &[f32], g: &mut Grads) -> Vec<f32> {
    let w = model.get(&tensor_of(name, Param::W));
    let out = w.len() / c.input;
    let dv = act_bwd(dy, &c.v, &c.y, c.act, model.config.slope);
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

/// GraphConv forward (spec §3) recording the arg-max neighbour of every output.
pub fn gc_fwd(
    model: &Model,
    name: &str,
    x: &[f32],
    rows: usize,
    input: usize,
    adj: &[u32],
) -> (Vec<f32>, GcCache) {
    let ws = model.get(&tensor_of(name, Param::WSelf));
    let wn = model.get(&tensor_of(name, Param::WNb));
    let b = model.get(&tensor_of(name, Param::B));
    let out = b.len();
    let s = mm_xwt(x, rows, input, ws, input, 0, out);
    let nb = mm_xwt(x, rows, input, wn, input, 0, out);
    let mut v = vec![0.0; rows * out];
    let mut arg = vec![0u32; rows * out];
    for r in 0..rows {
        for o in 0..out {
            let (mut best, mut at) = (f32::NEG_INFINITY, r as u32);
            for &k in &adj[r * ADJ..(r + 1) * ADJ] {
                if k != EMPTY && nb[k as usize * out + o] > best {
                    best = nb[k as usize * out + o];
                    at = k;
                }
            }
            v[r * out + o] = s[r * out + o] + best + b[o];
            arg[r * out + o] = at;
        }
    }
    let h = act_fwd(&v, Act::LRelu, model.config.slope);
    (
        h,
        GcCache {
            x: x.to_vec(),
            rows,
            input,
            v,
            arg,
        },
    )
}

/// Backward of [`gc_fwd`]: the neighbour term's gradient goes to the recorded arg-max row.
pub fn gc_bwd(model: &Model, name: &str, c: &GcCache, dh: &[f32], g: &mut Grads) -> Vec<f32> {
    let ws = model.get(&tensor_of(name, Param::WSelf));
    let wn = model.get(&tensor_of(name, Param::WNb));
    let out = ws.len() / c.input;
    let slope = model.config.slope;
    let dv: Vec<f32> = dh
        .iter()
        .zip(&c.v)
        .map(|(&d, &x)| if x < 0.0 { d * slope } else { d })
        .collect();
    let mut dn = vec![0.0f32; c.rows * out];
    for r in 0..c.rows {
        for o in 0..out {
            dn[c.arg[r * out + o] as usize * out + o] += dv[r * out + o];
        }
    }
    mm_dyt_x(
        g.get_mut(&tensor_of(name, Param::WSelf)).unwrap(),
        c.input,
        0,
        &dv,
        c.rows,
        out,
        &c.x,
        c.input,
    );
    mm_dyt_x(
        g.get_mut(&tensor_of(name, Param::WNb)).unwrap(),
        c.input,
        0,
        &dn,
        c.rows,
        out,
        &c.x,
        c.input,
    );
    add_into(g, &tensor_of(name, Param::B), &col_sums(&dv, c.rows, out));
    let mut dx = mm_dy_w(&dv, c.rows, out, ws, c.input, 0, c.input);
    let dx2 = mm_dy_w(&dn, c.rows, out, wn, c.input, 0, c.input);
    for (a, b) in dx.iter_mut().zip(dx2) {
        *a += b;
    }
    dx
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

/// First per-row MLP layer on `[F_j, z_patch]`: forward record.
pub struct SplitCache {
    f: Vec<f32>,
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
    for r in 0..rows.len() {
        let p = rows.patch[r] as usize;
        for o in 0..out {
            v[r * out + o] += u[p * out + o] + b[o];
        }
    }
    let y = act_fwd(&v, Act::LRelu, model.config.slope);
    (
        y,
        SplitCache {
            f: f.to_vec(),
            fw,
            z: z.to_vec(),
            zw,
            v,
        },
    )
}

/// Backward of [`split_fwd`]: returns (dF, dz).
pub fn split_bwd(
    model: &Model,
    name: &str,
    c: &SplitCache,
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
    for r in 0..rows.len() {
        let p = rows.patch[r] as usize;
        for o in 0..out {
            du[p * out + o] += dv[r * out + o];
        }
    }
    let gw = g.get_mut(&tensor_of(name, Param::W)).unwrap();
    mm_dyt_x(gw, ws, 0, &dv, rows.len(), out, &c.f, c.fw);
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
