//! The network's training forward (keeping what the backward needs) and its hand-derived
//! backward, on the CPU, for every op of spec §3 and the losses of spec §6.
//!
//! Shapes follow `cpu.rs`: valid rows of all patches stacked, per-patch tensors `[B, ·]`.
//! Scatters (GraphConv's arg-max routing, pooling) run sequentially, so gradients are
//! deterministic.

use crate::cpu::{gather_features, gemm_strided, Rows};
use crate::net::{Config, Model, CATEGORIES, GEO_IN, MN_IN};
use crate::patch::{PatchBatch, ADJ, EMPTY};
use crate::net::{Losses, Stage, Targets};
use std::collections::BTreeMap;

/// Gradients by tensor name (same names and shapes as the model).
pub type Grads = BTreeMap<String, Vec<f32>>;

/// Activation of a Linear layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Act {
    /// None.
    Linear,
    /// Leaky ReLU.
    LRelu,
    /// Sigmoid.
    Sigmoid,
}

fn act_fwd(v: &[f32], act: Act, slope: f32) -> Vec<f32> {
    v.iter()
        .map(|&x| match act {
            Act::Linear => x,
            Act::LRelu => {
                if x < 0.0 {
                    x * slope
                } else {
                    x
                }
            }
            Act::Sigmoid => 1.0 / (1.0 + (-x).exp()),
        })
        .collect()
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
    let w = model.get(&format!("{name}.w"));
    let b = model.get(&format!("{name}.b"));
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
    let w = model.get(&format!("{name}.w"));
    let out = w.len() / c.input;
    let dv = act_bwd(dy, &c.v, &c.y, c.act, model.config.slope);
    mm_dyt_x(
        g.get_mut(&format!("{name}.w")).unwrap(),
        c.input,
        0,
        &dv,
        c.rows,
        out,
        &c.x,
        c.input,
    );
    add_into(g, &format!("{name}.b"), &col_sums(&dv, c.rows, out));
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
    let ws = model.get(&format!("{name}.w_self"));
    let wn = model.get(&format!("{name}.w_nb"));
    let b = model.get(&format!("{name}.b"));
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
    let ws = model.get(&format!("{name}.w_self"));
    let wn = model.get(&format!("{name}.w_nb"));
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
        g.get_mut(&format!("{name}.w_self")).unwrap(),
        c.input,
        0,
        &dv,
        c.rows,
        out,
        &c.x,
        c.input,
    );
    mm_dyt_x(
        g.get_mut(&format!("{name}.w_nb")).unwrap(),
        c.input,
        0,
        &dn,
        c.rows,
        out,
        &c.x,
        c.input,
    );
    add_into(g, &format!("{name}.b"), &col_sums(&dv, c.rows, out));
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
    let w = model.get(&format!("{name}.w"));
    let b = model.get(&format!("{name}.b"));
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
    let w = model.get(&format!("{name}.w"));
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
    let gw = g.get_mut(&format!("{name}.w")).unwrap();
    mm_dyt_x(gw, ws, 0, &dv, rows.len(), out, &c.f, c.fw);
    mm_dyt_x(gw, ws, c.fw, &du, bp, out, &c.z, c.zw);
    add_into(g, &format!("{name}.b"), &col_sums(&du, bp, out));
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

/// The three GraphConvs of a module: F = [h1, h2, h3], with their records.
struct GcStack {
    caches: Vec<GcCache>,
    f: Vec<f32>,
    widths: [usize; 3],
}

fn gc_stack_fwd(
    model: &Model,
    module: &str,
    x: &[f32],
    input: usize,
    widths: &[usize; 3],
    rows: &Rows,
) -> GcStack {
    let n = rows.len();
    let (h1, c1) = gc_fwd(model, &format!("{module}.gc0"), x, n, input, &rows.adj);
    let (h2, c2) = gc_fwd(
        model,
        &format!("{module}.gc1"),
        &h1,
        n,
        widths[0],
        &rows.adj,
    );
    let (h3, c3) = gc_fwd(
        model,
        &format!("{module}.gc2"),
        &h2,
        n,
        widths[1],
        &rows.adj,
    );
    let fw = Config::face_width(widths);
    let mut f = vec![0.0; n * fw];
    for r in 0..n {
        f[r * fw..r * fw + widths[0]].copy_from_slice(&h1[r * widths[0]..(r + 1) * widths[0]]);
        f[r * fw + widths[0]..r * fw + widths[0] + widths[1]]
            .copy_from_slice(&h2[r * widths[1]..(r + 1) * widths[1]]);
        f[r * fw + widths[0] + widths[1]..(r + 1) * fw]
            .copy_from_slice(&h3[r * widths[2]..(r + 1) * widths[2]]);
    }
    GcStack {
        caches: vec![c1, c2, c3],
        f,
        widths: *widths,
    }
}

impl GcStack {
    /// h3 of every row.
    fn h3(&self) -> Vec<f32> {
        let fw = Config::face_width(&self.widths);
        let o = self.widths[0] + self.widths[1];
        let rows = self.f.len() / fw;
        (0..rows)
            .flat_map(|r| self.f[r * fw + o..(r + 1) * fw].to_vec())
            .collect()
    }

    /// Backward from dF (and an extra dh3), through the three GraphConvs.
    fn bwd(&self, model: &Model, module: &str, df: &[f32], dh3_extra: &[f32], g: &mut Grads) {
        let w = self.widths;
        let fw = Config::face_width(&w);
        let rows = df.len() / fw;
        let part = |lo: usize, width: usize| -> Vec<f32> {
            (0..rows)
                .flat_map(|r| df[r * fw + lo..r * fw + lo + width].to_vec())
                .collect()
        };
        let mut dh3 = part(w[0] + w[1], w[2]);
        for (a, b) in dh3.iter_mut().zip(dh3_extra) {
            *a += b;
        }
        let mut dh2 = part(w[0], w[1]);
        let d = gc_bwd(model, &format!("{module}.gc2"), &self.caches[2], &dh3, g);
        dh2.iter_mut().zip(d).for_each(|(a, b)| *a += b);
        let mut dh1 = part(0, w[0]);
        let d = gc_bwd(model, &format!("{module}.gc1"), &self.caches[1], &dh2, g);
        dh1.iter_mut().zip(d).for_each(|(a, b)| *a += b);
        let _ = gc_bwd(model, &format!("{module}.gc0"), &self.caches[0], &dh1, g);
    }
}

/// Zero gradients for every tensor of `model`.
pub fn zero_grads(model: &Model) -> Grads {
    model
        .tensors()
        .iter()
        .map(|(k, v)| (k.clone(), vec![0.0; v.len()]))
        .collect()
}

/// Losses of `stage` on a batch and, if `want_grads`, their gradients (batch means).
pub fn losses_and_grads(
    model: &Model,
    batch: &PatchBatch,
    t: &Targets,
    stage: Stage,
    want_grads: bool,
) -> (Losses, Option<Grads>) {
    let cfg = &model.config;
    let rows = Rows::new(batch);
    let nr = rows.len();
    let b = batch.len();
    let n = cfg.n;
    let bf = b.max(1) as f32;
    let need_mn = stage.runs_mn();
    let need_cls = stage.runs_cls();
    let need_mg = stage.runs_mg();
    let mut g = want_grads.then(|| zero_grads(model));
    let mut losses = Losses::default();

    // ---- forward ----
    let x7 = gather_features(batch, &rows, MN_IN);
    let x6 = gather_features(batch, &rows, GEO_IN);
    let mn = need_mn.then(|| {
        let st = gc_stack_fwd(model, "mn", &x7, MN_IN, &cfg.mn_gc, &rows);
        let (pool, parg) = pool_fwd(&st.h3(), cfg.mn_gc[2], &rows.off);
        let fw = Config::face_width(&cfg.mn_gc);
        let (mut h, sc) = split_fwd(model, "mn.mlp0", &st.f, fw, &pool, 2 * cfg.mn_gc[2], &rows);
        let mut lins = Vec::new();
        let mut width = cfg.mn_mlp[0];
        for i in 1..=cfg.mn_mlp.len() {
            let act = if i == cfg.mn_mlp.len() {
                Act::Sigmoid
            } else {
                Act::LRelu
            };
            let (y, c) = lin_fwd(model, &format!("mn.mlp{i}"), &h, nr, width, act);
            h = y;
            width = if i == cfg.mn_mlp.len() {
                1
            } else {
                cfg.mn_mlp[i]
            };
            lins.push(c);
        }
        (st, pool, parg, sc, lins, h) // h = W^n per row
    });
    let cls = need_cls.then(|| {
        let st = gc_stack_fwd(model, "cls", &x6, GEO_IN, &cfg.cls_gc, &rows);
        let (pool, parg) = pool_fwd(&st.h3(), cfg.cls_gc[2], &rows.off);
        let mut h = pool.clone();
        let mut width = 2 * cfg.cls_gc[2];
        let mut lins = Vec::new();
        for (i, &o) in cfg.cls_fc.iter().enumerate() {
            let (y, c) = lin_fwd(model, &format!("cls.fc{i}"), &h, b, width, Act::LRelu);
            h = y;
            width = o;
            lins.push(c);
        }
        let q = h.clone();
        let (logits, c) = lin_fwd(
            model,
            &format!("cls.fc{}", cfg.cls_fc.len()),
            &q,
            b,
            width,
            Act::Linear,
        );
        lins.push(c);
        (st, parg, lins, q, logits)
    });
    let mg = need_mg.then(|| {
        let q = &cls.as_ref().unwrap().3;
        let st = gc_stack_fwd(model, "mg", &x6, GEO_IN, &cfg.mg_gc, &rows);
        let fw = Config::face_width(&cfg.mg_gc);
        let (mut h, sc) = split_fwd(model, "mg.mlp0", &st.f, fw, q, cfg.q_width(), &rows);
        let mut lins = Vec::new();
        let mut width = cfg.mg_mlp[0];
        for i in 1..cfg.mg_mlp.len() {
            let (y, c) = lin_fwd(model, &format!("mg.mlp{i}"), &h, nr, width, Act::LRelu);
            h = y;
            width = cfg.mg_mlp[i];
            lins.push(c);
        }
        let gm = h;
        let sim = sim_fwd(&gm, width, &rows, n);
        let mut s = sim;
        let mut sw = n;
        let mut fcs = Vec::new();
        for i in 0..=cfg.sim_fc.len() {
            let last = i == cfg.sim_fc.len();
            let (y, c) = lin_fwd(
                model,
                &format!("mg.fc{i}"),
                &s,
                b,
                sw,
                if last { Act::Sigmoid } else { Act::LRelu },
            );
            s = y;
            sw = if last { n } else { cfg.sim_fc[i] };
            fcs.push(c);
        }
        (st, sc, lins, gm, fcs, s) // s = W^g [B, n]
    });

    // ---- losses and their gradients at the outputs ----
    let mut dwn = vec![0.0f32; nr]; // dL/dW^n per row
    let mut dlogits = vec![0.0f32; b * CATEGORIES];
    let mut dwg = vec![0.0f32; b * n];
    let (w_mn, w_cls, w_norm) = stage.loss_weights();
    if let Some(mn) = &mn {
        let wn = &mn.5;
        for p in 0..b {
            let v = batch.valid[p] as usize;
            let mut l = 0.0f64;
            for (j, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
                let e = wn[r] - t.wn[p * n + j];
                l += (e * e) as f64;
                dwn[r] += w_mn * 2.0 * e / v as f32 / bf;
            }
            losses.mn += l / v as f64 / b as f64;
        }
    }
    if let Some(c) = &cls {
        let lg = &c.4;
        for p in 0..b {
            let z = &lg[p * CATEGORIES..(p + 1) * CATEGORIES];
            let m = z.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            let e: Vec<f32> = z.iter().map(|x| (x - m).exp()).collect();
            let s: f32 = e.iter().sum();
            let y = t.labels[p] as usize;
            losses.cls += ((s.ln() + m - z[y]) as f64) / b as f64;
            for k in 0..CATEGORIES {
                let sm = e[k] / s;
                dlogits[p * CATEGORIES + k] = w_cls * (sm - if k == y { 1.0 } else { 0.0 }) / bf;
            }
        }
    }
    if let (Some(mn), Some(mgv)) = (&mn, &mg) {
        let (wn, wg) = (&mn.5, &mgv.5);
        for p in 0..b {
            let mut s = glam::DVec3::ZERO;
            for (j, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
                s += t.normals[p * n + j].as_dvec3() * (wn[r] * wg[p * n + j]) as f64;
            }
            let len = s.length().max(1e-12);
            let nh = t.clean[p].as_dvec3();
            let cos = s.dot(nh) / len;
            losses.normal += (1.0 - cos) / b as f64;
            // d(1 − s·n̂/|s|)/ds = −(n̂/|s| − (s·n̂) s/|s|³)
            let ds = -(nh / len - s * (s.dot(nh) / (len * len * len)));
            for (j, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
                let dw = (ds.dot(t.normals[p * n + j].as_dvec3()) as f32) * w_norm / bf;
                dwn[r] += dw * wg[p * n + j];
                dwg[p * n + j] += dw * wn[r];
            }
        }
    }
    losses.total =
        w_mn as f64 * losses.mn + w_cls as f64 * losses.cls + w_norm as f64 * losses.normal;
    let Some(grads) = g.as_mut() else {
        return (losses, None);
    };

    // ---- backward ----
    let mut dq = vec![0.0f32; b * cfg.q_width()];
    if let Some((st, sc, lins, gm, fcs, _)) = &mg {
        let mut d = dwg.clone();
        for i in (0..=cfg.sim_fc.len()).rev() {
            d = lin_bwd(model, &format!("mg.fc{i}"), &fcs[i], &d, grads);
        }
        let dg_rows = sim_bwd(&d, gm, cfg.d_g(), &rows, n);
        let mut d = dg_rows;
        for i in (1..cfg.mg_mlp.len()).rev() {
            d = lin_bwd(model, &format!("mg.mlp{i}"), &lins[i - 1], &d, grads);
        }
        let (df, dz) = split_bwd(model, "mg.mlp0", sc, &d, &rows, grads);
        dq.iter_mut().zip(dz).for_each(|(a, b)| *a += b);
        st.bwd(model, "mg", &df, &vec![0.0; nr * cfg.mg_gc[2]], grads);
    }
    if let Some((st, parg, lins, _, _)) = &cls {
        if stage != Stage::Mn {
            let k = cfg.cls_fc.len();
            let mut d = lin_bwd(model, &format!("cls.fc{k}"), &lins[k], &dlogits, grads);
            d.iter_mut().zip(&dq).for_each(|(a, b)| *a += b);
            for i in (0..k).rev() {
                d = lin_bwd(model, &format!("cls.fc{i}"), &lins[i], &d, grads);
            }
            let mut dh3 = vec![0.0f32; nr * cfg.cls_gc[2]];
            pool_bwd(&d, parg, cfg.cls_gc[2], &rows.off, &mut dh3);
            let fw = Config::face_width(&cfg.cls_gc);
            st.bwd(model, "cls", &vec![0.0; nr * fw], &dh3, grads);
        }
    }
    if let Some((st, _pool, parg, sc, lins, _)) = &mn {
        let mut d = dwn;
        for i in (1..=cfg.mn_mlp.len()).rev() {
            d = lin_bwd(model, &format!("mn.mlp{i}"), &lins[i - 1], &d, grads);
        }
        let (df, dpool) = split_bwd(model, "mn.mlp0", sc, &d, &rows, grads);
        let mut dh3 = vec![0.0f32; nr * cfg.mn_gc[2]];
        pool_bwd(&dpool, parg, cfg.mn_gc[2], &rows.off, &mut dh3);
        st.bwd(model, "mn", &df, &dh3, grads);
    }
    // Stages train only their own module (the spec's stages 1 and 2); gradients elsewhere are zero.
    (losses, g)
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
