//! The training step on the CPU: the forward of spec §3 recorded layer by layer, the losses of
//! spec §6 and their gradients, and the backward in reverse, walking [`Architecture`] with the
//! ops of [`super::grad_ops`]. The GPU trainer (`gpu::trainer`) is tested against it.

use super::grad_ops::{
    gc_bwd, gc_fwd, lin_bwd, lin_fwd, pool_bwd, pool_fwd, sim_bwd, sim_fwd, split_bwd, split_fwd,
    GcCache, Grads, LinCache, SplitCache,
};
use super::ops::{gather_features, write_columns, Rows};
use crate::net::{Act, Architecture, Chain, GcStack, Losses, Model, Stage, Targets, CATEGORIES};
use crate::patch::PatchBatch;

/// A module's GraphConvs: F = [h1, h2, h3], with their records.
struct StackRec {
    caches: Vec<GcCache>,
    f: Vec<f32>,
    stack: GcStack,
}

fn stack_fwd(model: &Model, s: &GcStack, batch: &PatchBatch, rows: &Rows) -> StackRec {
    let n = rows.len();
    let mut x = gather_features(batch, rows, s.features);
    let (fw, off) = (s.face_width(), s.offsets());
    let mut f = vec![0.0; n * fw];
    let mut caches = Vec::with_capacity(3);
    for (i, l) in s.layers.iter().enumerate() {
        let (h, c) = gc_fwd(model, &l.id.name(), x, n, l.input, &rows.adj);
        write_columns(&mut f, fw, off[i], &h, l.out);
        caches.push(c);
        x = h;
    }
    StackRec {
        caches,
        f,
        stack: s.clone(),
    }
}

impl StackRec {
    /// The columns `lo..lo + width` of every row of a `[rows, F]` matrix.
    fn part(&self, m: &[f32], lo: usize, width: usize) -> Vec<f32> {
        let fw = self.stack.face_width();
        let mut out = Vec::with_capacity(m.len() / fw * width);
        for row in m.chunks_exact(fw) {
            out.extend_from_slice(&row[lo..lo + width]);
        }
        out
    }

    /// h3 of every row.
    fn h3(&self) -> Vec<f32> {
        self.part(&self.f, self.stack.offsets()[2], self.stack.last_width())
    }

    /// Backward from dF (and an extra dh3), through the three GraphConvs.
    fn bwd(
        &self,
        model: &Model,
        rows: &Rows,
        df: &[f32],
        dh3_extra: Option<&[f32]>,
        g: &mut Grads,
    ) {
        let (off, w) = (self.stack.offsets(), self.stack.widths());
        let mut dh = self.part(df, off[2], w[2]);
        if let Some(extra) = dh3_extra {
            dh.iter_mut().zip(extra).for_each(|(a, b)| *a += b);
        }
        for i in (0..3).rev() {
            let name = self.stack.layers[i].id.name();
            let d = gc_bwd(model, &name, &self.caches[i], &rows.adj, &dh, g, i > 0);
            if let Some(d) = d {
                dh = self.part(df, off[i - 1], w[i - 1]);
                dh.iter_mut().zip(d).for_each(|(a, b)| *a += b);
            }
        }
    }
}

/// A per-row chain's records: the split first layer on `[F, z]`, then plain layers.
struct RowChainRec {
    split: SplitCache,
    lins: Vec<LinCache>,
    y: Vec<f32>,
}

fn row_chain_fwd(model: &Model, c: &Chain, f: &[f32], z: &[f32], rows: &Rows) -> RowChainRec {
    let first = &c.layers[0];
    assert_eq!(first.act, Act::LRelu, "split layers are Leaky ReLU");
    let (mut y, split) = split_fwd(model, &first.id.name(), f, c.split, z, c.z_width(), rows);
    let mut lins = Vec::new();
    for l in &c.layers[1..] {
        let (out, rec) = lin_fwd(model, &l.id.name(), y, rows.len(), l.input, l.act);
        y = out;
        lins.push(rec);
    }
    RowChainRec { split, lins, y }
}

/// Backward of a per-row chain from dy (`f` the F it ran on): returns (dF, dz).
fn row_chain_bwd(
    model: &Model,
    c: &Chain,
    rec: &RowChainRec,
    f: &[f32],
    dy: Vec<f32>,
    rows: &Rows,
    g: &mut Grads,
) -> (Vec<f32>, Vec<f32>) {
    let mut d = dy;
    for (l, lc) in c.layers[1..].iter().zip(&rec.lins).rev() {
        d = lin_bwd(model, &l.id.name(), lc, &d, g);
    }
    split_bwd(model, &c.layers[0].id.name(), &rec.split, f, &d, rows, g)
}

/// A per-patch chain's forward: records and every layer's output.
fn patch_chain_fwd(
    model: &Model,
    c: &Chain,
    x: &[f32],
    b: usize,
) -> (Vec<LinCache>, Vec<Vec<f32>>) {
    let (mut lins, mut outs) = (Vec::new(), Vec::<Vec<f32>>::new());
    for l in &c.layers {
        // Per-patch matrices are small: the record keeps a copy of each input.
        let input = outs.last().map_or(x, |v| v).to_vec();
        let (y, rec) = lin_fwd(model, &l.id.name(), input, b, l.input, l.act);
        lins.push(rec);
        outs.push(y);
    }
    (lins, outs)
}

/// Backward of a per-patch chain from dy; `extra` is added to the gradient of the last
/// layer's input (the classifier's q also feeds M_g).
fn patch_chain_bwd(
    model: &Model,
    c: &Chain,
    lins: &[LinCache],
    dy: Vec<f32>,
    extra: Option<&[f32]>,
    g: &mut Grads,
) -> Vec<f32> {
    let mut d = dy;
    let top = c.layers.len() - 1;
    for (i, (l, lc)) in c.layers.iter().zip(lins).enumerate().rev() {
        d = lin_bwd(model, &l.id.name(), lc, &d, g);
        if let (Some(e), true) = (extra, i == top) {
            d.iter_mut().zip(e).for_each(|(a, b)| *a += b);
        }
    }
    d
}

/// Zero gradients for every tensor of `model`.
pub fn zero_grads(model: &Model) -> Grads {
    model
        .tensors()
        .iter()
        .map(|(k, v)| (k.clone(), vec![0.0; v.len()]))
        .collect()
}

/// M_n's records: GraphConvs, pooling arg-max rows, the MLP.
type MnRec = (StackRec, Vec<u32>, RowChainRec);
/// The classifier's records: GraphConvs, pooling arg-max rows, FC records and outputs.
type ClsRec = (StackRec, Vec<u32>, Vec<LinCache>, Vec<Vec<f32>>);
/// M_g's records: GraphConvs, the MLP, the similarity FCs' records and outputs.
type MgRec = (StackRec, RowChainRec, Vec<LinCache>, Vec<Vec<f32>>);

/// The recorded forward of the modules a stage runs.
struct Forward {
    mn: Option<MnRec>,
    cls: Option<ClsRec>,
    mg: Option<MgRec>,
}

impl Forward {
    fn new(model: &Model, a: &Architecture, batch: &PatchBatch, rows: &Rows, stage: Stage) -> Self {
        let b = batch.len();
        let mn = stage.runs_mn().then(|| {
            let st = stack_fwd(model, &a.mn_gc, batch, rows);
            let (pooled, parg) = pool_fwd(&st.h3(), a.mn_gc.last_width(), &rows.off);
            let chain = row_chain_fwd(model, &a.mn_mlp, &st.f, &pooled, rows);
            (st, parg, chain)
        });
        let cls = stage.runs_cls().then(|| {
            let st = stack_fwd(model, &a.cls_gc, batch, rows);
            let (pooled, parg) = pool_fwd(&st.h3(), a.cls_gc.last_width(), &rows.off);
            let (lins, outs) = patch_chain_fwd(model, &a.cls_fc, &pooled, b);
            (st, parg, lins, outs)
        });
        let mg = stage.runs_mg().then(|| {
            let outs = &cls.as_ref().expect("the joint stage runs the classifier").3;
            let q = &outs[outs.len() - 2];
            let st = stack_fwd(model, &a.mg_gc, batch, rows);
            let chain = row_chain_fwd(model, &a.mg_mlp, &st.f, q, rows);
            let sim = sim_fwd(&chain.y, a.d_g(), rows, a.n);
            let (lins, outs) = patch_chain_fwd(model, &a.sim_fc, &sim, b);
            (st, chain, lins, outs)
        });
        Self { mn, cls, mg }
    }

    fn wn(&self) -> Option<&[f32]> {
        self.mn.as_ref().map(|m| &m.2.y[..])
    }
    fn logits(&self) -> Option<&[f32]> {
        self.cls.as_ref().map(|c| &c.3.last().expect("logits")[..])
    }
    fn wg(&self) -> Option<&[f32]> {
        self.mg.as_ref().map(|m| &m.3.last().expect("W^g")[..])
    }
}

/// Gradients of the losses at the network's outputs.
struct OutputGrads {
    dwn: Vec<f32>,
    dlogits: Vec<f32>,
    dwg: Vec<f32>,
}

/// The losses of spec §6 and their gradients at W^n (per row), the logits and W^g.
fn losses(
    fwd: &Forward,
    batch: &PatchBatch,
    rows: &Rows,
    t: &Targets,
    stage: Stage,
) -> (Losses, OutputGrads) {
    let (b, n) = (batch.len(), batch.n);
    let bf = b.max(1) as f32;
    let mut l = Losses::default();
    let mut d = OutputGrads {
        dwn: vec![0.0; rows.len()],
        dlogits: vec![0.0; b * CATEGORIES],
        dwg: vec![0.0; b * n],
    };
    let (w_mn, w_cls, w_norm) = stage.loss_weights();
    if let Some(wn) = fwd.wn() {
        for p in 0..b {
            let v = batch.valid[p] as usize;
            let mut s = 0.0f64;
            for (j, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
                let e = wn[r] - t.wn[p * n + j];
                s += (e * e) as f64;
                d.dwn[r] += w_mn * 2.0 * e / v as f32 / bf;
            }
            l.mn += s / v as f64 / b as f64;
        }
    }
    if let Some(lg) = fwd.logits() {
        for p in 0..b {
            let z = &lg[p * CATEGORIES..(p + 1) * CATEGORIES];
            let m = z.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            let e: Vec<f32> = z.iter().map(|x| (x - m).exp()).collect();
            let s: f32 = e.iter().sum();
            let y = t.labels[p] as usize;
            l.cls += ((s.ln() + m - z[y]) as f64) / b as f64;
            for (k, ek) in e.iter().enumerate() {
                let sm = ek / s;
                d.dlogits[p * CATEGORIES + k] = w_cls * (sm - if k == y { 1.0 } else { 0.0 }) / bf;
            }
        }
    }
    if let (Some(wn), Some(wg)) = (fwd.wn(), fwd.wg()) {
        for p in 0..b {
            let mut s = glam::DVec3::ZERO;
            for (j, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
                s += t.normals[p * n + j].as_dvec3() * (wn[r] * wg[p * n + j]) as f64;
            }
            let len = s.length().max(1e-12);
            let nh = t.clean[p].as_dvec3();
            let cos = s.dot(nh) / len;
            l.normal += (1.0 - cos) / b as f64;
            // d(1 − s·n̂/|s|)/ds = −(n̂/|s| − (s·n̂) s/|s|³)
            let ds = -(nh / len - s * (s.dot(nh) / (len * len * len)));
            for (j, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
                let dw = (ds.dot(t.normals[p * n + j].as_dvec3()) as f32) * w_norm / bf;
                d.dwn[r] += dw * wg[p * n + j];
                d.dwg[p * n + j] += dw * wn[r];
            }
        }
    }
    l.total = w_mn as f64 * l.mn + w_cls as f64 * l.cls + w_norm as f64 * l.normal;
    (l, d)
}

/// Losses of `stage` on a batch and, if `want_grads`, their gradients (batch means). Stages 1
/// and 2 train only their own module; gradients elsewhere stay zero.
pub fn losses_and_grads(
    model: &Model,
    batch: &PatchBatch,
    t: &Targets,
    stage: Stage,
    want_grads: bool,
) -> (Losses, Option<Grads>) {
    let a = Architecture::new(&model.config);
    let rows = Rows::new(batch);
    let fwd = Forward::new(model, &a, batch, &rows, stage);
    let (losses, d) = self::losses(&fwd, batch, &rows, t, stage);
    if !want_grads {
        return (losses, None);
    }
    let mut g = zero_grads(model);
    let mut dq = None;
    if let Some((st, chain, lins, _)) = &fwd.mg {
        let dsim = patch_chain_bwd(model, &a.sim_fc, lins, d.dwg, None, &mut g);
        let dg = sim_bwd(&dsim, &chain.y, a.d_g(), &rows, a.n);
        let (df, dz) = row_chain_bwd(model, &a.mg_mlp, chain, &st.f, dg, &rows, &mut g);
        dq = Some(dz);
        st.bwd(model, &rows, &df, None, &mut g);
    }
    if let Some((st, parg, lins, _)) = &fwd.cls {
        let dpool = patch_chain_bwd(model, &a.cls_fc, lins, d.dlogits, dq.as_deref(), &mut g);
        let mut dh3 = vec![0.0f32; rows.len() * a.cls_gc.last_width()];
        pool_bwd(&dpool, parg, a.cls_gc.last_width(), &rows.off, &mut dh3);
        let df = vec![0.0; rows.len() * a.cls_gc.face_width()];
        st.bwd(model, &rows, &df, Some(&dh3), &mut g);
    }
    if let Some((st, parg, chain)) = &fwd.mn {
        let (df, dpool) = row_chain_bwd(model, &a.mn_mlp, chain, &st.f, d.dwn, &rows, &mut g);
        let mut dh3 = vec![0.0f32; rows.len() * a.mn_gc.last_width()];
        pool_bwd(&dpool, parg, a.mn_gc.last_width(), &rows.off, &mut dh3);
        st.bwd(model, &rows, &df, Some(&dh3), &mut g);
    }
    (losses, Some(g))
}
