//! The CPU forward pass of spec §3, walking [`Architecture`]: M_n, the classifier, M_g.
//!
//! The per-patch half of a concatenated input ([F_j, g] and [F_j, q]) is multiplied once per
//! patch and broadcast, which does less work than the nominal count.

use super::ops::{
    bias_act, gather_features, gc_finish, gc_products, gemm_xwt_new, linear, pool, similarity,
    GcScratch, Rows, StridedIn,
};
use crate::net::{Act, Architecture, Chain, Dense, GcStack, Model, Param, CATEGORIES};
use crate::patch::{PatchBatch, FEAT};
use rayon::prelude::*;

/// Everything the network produces for a batch, N-strided per patch.
#[derive(Clone, Debug, PartialEq)]
pub struct Outputs {
    /// W^n per slot (0 for padding).
    pub wn: Vec<f32>,
    /// W^g per slot.
    pub wg: Vec<f32>,
    /// Coefficients w = W^n · W^g (0 for padding).
    pub coeff: Vec<f32>,
    /// Classifier logits, [`CATEGORIES`] per patch.
    pub logits: Vec<f32>,
}

/// The most patches a sub-batch holds.
pub const SUB_BATCH: usize = 32;

/// Floats the widest per-row matrix of a sub-batch of full patches may hold (2 MiB): with
/// F, a layer's input and its output alive at once on every core, the sub-batches of both
/// threads then stay in a 2-core machine's shared L3. (`paper` at 32 patches held ~20 MiB per
/// thread; at 8 patches its forward was faster in 9 of 11 interleaved rounds on a Zen 3,
/// median +15%: docs/benchmarks.md.)
const SUB_BATCH_FLOATS: usize = 1 << 19;

/// Patches per sub-batch for `a`: as many full patches as keep its widest per-row matrix
/// within 2^19 floats (2 MiB), between 4 and [`SUB_BATCH`] (`small`: 32, `paper`: 8).
pub fn sub_batch(a: &Architecture) -> usize {
    (SUB_BATCH_FLOATS / (a.n * a.widest_row()).max(1)).clamp(4, SUB_BATCH)
}

/// The forward pass of spec §3 on a batch of patches, sub-batches in parallel.
pub fn forward(model: &Model, batch: &PatchBatch) -> Outputs {
    let sb = sub_batch(&Architecture::new(&model.config));
    if batch.len() <= sb {
        return forward_serial(model, batch);
    }
    let parts = per_sub_batch(batch, sb, |sub, scratch| forward_with(model, sub, scratch));
    let mut out = Outputs {
        wn: Vec::new(),
        wg: Vec::new(),
        coeff: Vec::new(),
        logits: Vec::new(),
    };
    for p in parts {
        out.wn.extend(p.wn);
        out.wg.extend(p.wg);
        out.coeff.extend(p.coeff);
        out.logits.extend(p.logits);
    }
    out
}

/// `f` on each sub-batch of `sb` patches, in parallel, each thread reusing its scratch; the
/// results in batch order.
fn per_sub_batch<T: Send>(
    batch: &PatchBatch,
    sb: usize,
    f: impl Fn(&PatchBatch, &mut Scratch) -> T + Sync + Send,
) -> Vec<T> {
    (0..batch.len().div_ceil(sb))
        .into_par_iter()
        .map_init(Scratch::default, |scratch, i| {
            f(
                &batch.slice(i * sb, ((i + 1) * sb).min(batch.len())),
                scratch,
            )
        })
        .collect()
}

/// A Linear layer with its activation.
fn dense(model: &Model, l: &Dense, x: &[f32], rows: usize) -> Vec<f32> {
    linear(model, &l.id.name(), x, rows, l.input, l.act)
}

/// Buffers a sub-batch's forward pass reuses from one sub-batch to the next on a thread.
#[derive(Default)]
struct Scratch {
    /// F = [h1, h2, h3] of the module being run (the modules run one after another).
    f: Vec<f32>,
    /// GraphConv products.
    gc: GcScratch,
}

/// The three GraphConvs of a module on the first `s.features` of the gathered patch features
/// `feat` ([`FEAT`] per row), each writing straight into its column block of F = [h1, h2, h3]
/// in `scratch.f` (the next layer reads that block in place); returns F.
fn gc_stack<'s>(
    model: &Model,
    s: &GcStack,
    feat: &[f32],
    rows: &Rows,
    scratch: &'s mut Scratch,
) -> &'s [f32] {
    let n = rows.len();
    let slope = model.config.slope;
    let (fw, off) = (s.face_width(), s.offsets());
    // Every column block is written before it is read, so only growth is zero-filled.
    scratch.f.resize(n * fw, 0.0);
    let f = &mut scratch.f[..n * fw];
    for (i, l) in s.layers.iter().enumerate() {
        let name = l.id.name();
        let x = match i {
            0 => StridedIn {
                x: feat,
                xs: FEAT,
                input: s.features,
            },
            _ => StridedIn {
                x: &f[off[i - 1]..],
                xs: fw,
                input: l.input,
            },
        };
        gc_products(model, &name, x, n, &mut scratch.gc);
        gc_finish(
            model,
            &name,
            n,
            &rows.adj,
            slope,
            &mut f[off[i]..],
            fw,
            &scratch.gc,
        );
    }
    &scratch.f[..n * fw]
}

/// A per-row chain on `[F_j, z_p]`: the first layer's z half is multiplied once per patch and
/// broadcast to the patch's rows; the rest are plain Linear layers.
fn row_chain(model: &Model, c: &Chain, f: &[f32], z: &[f32], rows: &Rows) -> Vec<f32> {
    let first = &c.layers[0];
    let w = model.get(&first.id.tensor(Param::W));
    let b = model.get(&first.id.tensor(Param::B));
    let (out, fw, zw, ws) = (first.out, c.split, c.z_width(), first.input);
    let patches = rows.off.len() - 1;
    // u = z W_zᵀ + b once per patch, added to each of its rows with the activation.
    let mut u = gemm_xwt_new(z, zw, &w[fw..], ws, patches, zw, out);
    bias_act(&mut u, b, Act::Linear, 0.0);
    let mut y = gemm_xwt_new(f, fw, w, ws, rows.len(), fw, out);
    let slope = model.config.slope;
    for p in 0..patches {
        let up = &u[p * out..(p + 1) * out];
        let block = &mut y[rows.off[p] * out..rows.off[p + 1] * out];
        bias_act(block, up, first.act, slope);
    }
    for l in &c.layers[1..] {
        y = dense(model, l, &y, rows.len());
    }
    y
}

/// A per-patch chain; returns every layer's output.
fn patch_chain(model: &Model, c: &Chain, x: Vec<f32>, patches: usize) -> Vec<Vec<f32>> {
    let mut outs: Vec<Vec<f32>> = Vec::with_capacity(c.layers.len());
    for l in &c.layers {
        let y = dense(model, l, outs.last().unwrap_or(&x), patches);
        outs.push(y);
    }
    outs
}

/// The forward pass on one thread.
pub fn forward_serial(model: &Model, batch: &PatchBatch) -> Outputs {
    forward_with(model, batch, &mut Scratch::default())
}

/// [`forward_serial`] with buffers kept from an earlier sub-batch.
fn forward_with(model: &Model, batch: &PatchBatch, scratch: &mut Scratch) -> Outputs {
    let a = Architecture::new(&model.config);
    assert_eq!(
        batch.n, a.n,
        "patches were cut for N = {}, the model has N = {}",
        batch.n, a.n
    );
    let rows = Rows::new(batch);
    let (b, n) = (batch.len(), a.n);
    let feat = gather_features(batch, &rows, FEAT);
    // Pooling reads a module's h3, the last column block of its F.
    let pool_h3 = |f: &[f32], s: &GcStack| {
        let (fw, off) = (s.face_width(), s.offsets());
        pool(&f[off[2]..], s.last_width(), fw, &rows.off)
    };

    // M_n: noise-aware weights per face.
    let f_mn = gc_stack(model, &a.mn_gc, &feat, &rows, scratch);
    let g_mn = pool_h3(f_mn, &a.mn_gc);
    let wn_rows = row_chain(model, &a.mn_mlp, f_mn, &g_mn, &rows);

    // Classifier: category feature q (its last hidden layer) and logits per patch.
    let f_cls = gc_stack(model, &a.cls_gc, &feat, &rows, scratch);
    let pooled = pool_h3(f_cls, &a.cls_gc);
    let mut cls = patch_chain(model, &a.cls_fc, pooled, b);
    let logits = cls.pop().expect("logits layer");
    let q = cls.pop().expect("q layer");

    // M_g: geometry-aware weights from the similarity of each face's G to the centre's.
    let f_mg = gc_stack(model, &a.mg_gc, &feat, &rows, scratch);
    let g = row_chain(model, &a.mg_mlp, f_mg, &q, &rows);
    let sim = similarity(&g, a.d_g(), &rows, n);
    let wg = patch_chain(model, &a.sim_fc, sim, b)
        .pop()
        .expect("W^g layer");

    let mut wn = vec![0.0f32; b * n];
    let mut coeff = vec![0.0f32; b * n];
    for p in 0..b {
        for (s, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
            wn[p * n + s] = wn_rows[r];
            coeff[p * n + s] = wn_rows[r] * wg[p * n + s];
        }
    }
    debug_assert_eq!(logits.len(), b * CATEGORIES);
    Outputs {
        wn,
        wg,
        coeff,
        logits,
    }
}

/// Width of [`mn_centre_features`]' rows for `a`: M_n's last hidden layer, then F_0, then g.
pub fn mn_centre_width(a: &Architecture) -> usize {
    mn_hidden_width(a) + a.mn_gc.face_width() + a.mn_gc.last_width() * 2
}

/// Width of M_n's last hidden layer: the input of its final Linear → 1.
fn mn_hidden_width(a: &Architecture) -> usize {
    a.mn_mlp.layers.last().expect("M_n's MLP has layers").input
}

/// What M_n knows about each patch's centre face, one row per patch: its last hidden layer
/// (the input of the Linear → 1 that gives W^n), the centre's face-wise F_0 and the pooled g.
pub fn mn_centre_features(model: &Model, batch: &PatchBatch) -> Vec<f32> {
    let a = Architecture::new(&model.config);
    let sb = sub_batch(&a);
    // The same for every sub-batch: M_n's MLP without its final layer, and the widths.
    let mut hidden_chain = a.mn_mlp.clone();
    hidden_chain.layers.pop();
    let (fw, off) = (a.mn_gc.face_width(), a.mn_gc.offsets());
    let (lw, hw) = (a.mn_gc.last_width(), mn_hidden_width(&a));
    per_sub_batch(batch, sb, |sub, scratch| {
        let rows = Rows::new(sub);
        let feat = gather_features(sub, &rows, FEAT);
        let f = gc_stack(model, &a.mn_gc, &feat, &rows, scratch).to_vec();
        let g = pool(&f[off[2]..], lw, fw, &rows.off);
        let h = row_chain(model, &hidden_chain, &f, &g, &rows);
        let mut out = Vec::new();
        for p in 0..sub.len() {
            let r = rows.off[p];
            out.extend_from_slice(&h[r * hw..(r + 1) * hw]);
            out.extend_from_slice(&f[r * fw..(r + 1) * fw]);
            out.extend_from_slice(&g[p * 2 * lw..(p + 1) * 2 * lw]);
        }
        out
    })
    .concat()
}
