//! The CPU network's building blocks (spec §3, §4), each the reference of a GPU kernel in
//! `gpu::ops`: activations, Linear, GraphConv, masked pooling, similarity, filtering
//! and the stacked-row layout of a batch.
//!
//! Valid rows of all patches in a batch are stacked into one matrix, so each per-face layer is
//! a single large GEMM ([`super::gemm`]). Padded slots never become rows, so they cannot
//! reach any output.

pub use super::gemm::{bias_act, gemm_strided, gemm_strided_new, gemm_xwt, gemm_xwt_new};
use super::simd::simd_dispatch;
use crate::net::arch::tensor_of;
use crate::net::{Act, Model, Param};
use crate::patch::{PatchBatch, ADJ, EMPTY, FEAT};
use glam::Vec3;
use rayon::prelude::*;

/// Leaky ReLU in place.
pub fn lrelu(x: &mut [f32], slope: f32) {
    for v in x {
        if *v < 0.0 {
            *v *= slope;
        }
    }
}

/// Logistic sigmoid in place.
pub fn sigmoid(x: &mut [f32]) {
    for v in x {
        *v = 1.0 / (1.0 + (-*v).exp());
    }
}

/// `act(x · Wᵀ + b)` for a Linear layer named `name` (`[out, in]` weights).
pub fn linear(
    model: &Model,
    name: &str,
    x: &[f32],
    rows: usize,
    input: usize,
    act: Act,
) -> Vec<f32> {
    let w = model.get(&tensor_of(name, Param::W));
    let b = model.get(&tensor_of(name, Param::B));
    let out = b.len();
    assert_eq!(w.len(), out * input, "{name}: input width");
    let mut y = gemm_xwt_new(x, input, w, input, rows, input, out);
    bias_act(&mut y, b, act, model.config.slope);
    y
}

/// GraphConv (spec §3): `h_j = LReLU(W_self x_j + max_{k ∈ N(j)} W_nb x_k + b)` over stacked
/// rows; `adj` holds [`ADJ`] row indices per row ([`EMPTY`]-padded, entry 0 = the row itself).
pub fn graph_conv(
    model: &Model,
    name: &str,
    x: &[f32],
    rows: usize,
    input: usize,
    adj: &[u32],
    slope: f32,
) -> Vec<f32> {
    let out = model.get(&tensor_of(name, Param::B)).len();
    let mut h = vec![0.0f32; rows * out];
    let mut scratch = GcScratch::default();
    let layer = StridedIn {
        x,
        xs: input,
        input,
    };
    gc_products(model, name, layer, rows, &mut scratch);
    gc_finish(model, name, rows, adj, slope, &mut h, out, &scratch);
    h
}

/// A GraphConv's input: `rows` rows of `input` floats, `xs` apart (a column block of F, or the
/// patch features).
#[derive(Clone, Copy)]
pub struct StridedIn<'a> {
    /// The first row's first value.
    pub x: &'a [f32],
    /// Row stride in floats.
    pub xs: usize,
    /// Values per row.
    pub input: usize,
}

/// The two products of a GraphConv, kept between calls so that a forward pass allocates them
/// once per thread instead of once per layer.
#[derive(Default)]
pub struct GcScratch {
    s: Vec<f32>,
    nb: Vec<f32>,
}

/// GraphConv's two products `W_self x` and `W_nb x` into `scratch`: the first half of
/// [`graph_conv`], apart from [`gc_finish`] so that `x` may be F's previous column block
/// while [`gc_finish`] writes the next one (no copy into F afterwards).
pub fn gc_products(model: &Model, name: &str, x: StridedIn, rows: usize, scratch: &mut GcScratch) {
    let ws = model.get(&tensor_of(name, Param::WSelf));
    let wn = model.get(&tensor_of(name, Param::WNb));
    let out = model.get(&tensor_of(name, Param::B)).len();
    assert_eq!(ws.len(), out * x.input, "{name}: input width");
    // Every element is overwritten by the products, so only growth is zero-filled.
    scratch.s.resize(rows * out, 0.0);
    scratch.nb.resize(rows * out, 0.0);
    let (s, nb) = (&mut scratch.s[..rows * out], &mut scratch.nb[..rows * out]);
    gemm_xwt(s, out, x.x, x.xs, ws, x.input, rows, x.input, out, false);
    gemm_xwt(nb, out, x.x, x.xs, wn, x.input, rows, x.input, out, false);
}

/// GraphConv's neighbour max, bias and activation from the products in `scratch` into the
/// rows of `dst`, `ds` floats apart (the second half of [`graph_conv`]).
#[allow(clippy::too_many_arguments)]
pub fn gc_finish(
    model: &Model,
    name: &str,
    rows: usize,
    adj: &[u32],
    slope: f32,
    dst: &mut [f32],
    ds: usize,
    scratch: &GcScratch,
) {
    let b = model.get(&tensor_of(name, Param::B));
    let out = b.len();
    assert!(
        rows == 0 || dst.len() >= (rows - 1) * ds + out,
        "graph_conv: output too small"
    );
    let (s, nb) = (&scratch.s[..rows * out], &scratch.nb[..rows * out]);
    neighbour_max(dst, ds, s, nb, &adj[..rows * ADJ], b, slope);
}

simd_dispatch! {
    /// GraphConv's second half: `dst_j = LReLU(s_j + max over N(j) of nb_k + b)` (rows of
    /// `dst` `ds` apart), one pass per row over whole neighbour rows (not per output over the
    /// neighbours), so the max, bias and activation vectorise. An absent neighbour reads the
    /// row itself (entry 0, always present), which leaves the max unchanged.
    fn neighbour_max(
        dst: &mut [f32],
        ds: usize,
        s: &[f32],
        nb: &[f32],
        adj: &[u32],
        b: &[f32],
        slope: f32,
    ) {
        const _: () = assert!(ADJ == 4, "the max below reads four neighbour rows");
        let out = b.len();
        for (r, h) in s.chunks_exact(out).enumerate() {
            let a = &adj[r * ADJ..r * ADJ + ADJ];
            debug_assert_eq!(a[0] as usize, r, "adjacency entry 0 is the row itself");
            let nb_row = |k: u32| {
                let k = if k == EMPTY { r } else { k as usize };
                &nb[k * out..(k + 1) * out]
            };
            let (n0, n1, n2, n3) = (nb_row(a[0]), nb_row(a[1]), nb_row(a[2]), nb_row(a[3]));
            let max = |x: f32, y: f32| if x > y { x } else { y };
            let d = &mut dst[r * ds..r * ds + out];
            // Zipped slices of one length: indexing left LLVM a scalar epilogue of up to a
            // whole vector (half the work at width 32).
            let lanes = d.iter_mut().zip(h).zip(n0).zip(n1).zip(n2).zip(n3).zip(b);
            for ((((((d, &h), &a0), &a1), &a2), &a3), &bo) in lanes {
                let v = h + max(max(a0, a1), max(a2, a3)) + bo;
                *d = if v < 0.0 { v * slope } else { v };
            }
        }
    }
}

simd_dispatch! {
    /// Masked pooling of stacked rows per patch: `[max over valid rows, mean over valid rows]`
    /// of the `width`-wide rows of `h`, `hs` floats apart.
    pub fn pool(h: &[f32], width: usize, hs: usize, row_off: &[usize]) -> Vec<f32> {
        let patches = row_off.len() - 1;
        let mut g = vec![0.0f32; patches * 2 * width];
        g.chunks_mut(2 * width).enumerate().for_each(|(p, out)| {
            let (lo, hi) = (row_off[p], row_off[p + 1]);
            let (mx, mean) = out.split_at_mut(width);
            mx.fill(f32::NEG_INFINITY);
            for r in lo..hi {
                let row = &h[r * hs..r * hs + width];
                for ((m, s), &v) in mx.iter_mut().zip(mean.iter_mut()).zip(row) {
                    *m = m.max(v);
                    *s += v;
                }
            }
            let inv = 1.0 / (hi - lo).max(1) as f32;
            mean.iter_mut().for_each(|m| *m *= inv);
            if hi == lo {
                mx.fill(0.0);
            }
        });
        g
    }
}

/// Stacked-row layout of a batch: where each patch's rows start, and which patch each row is.
pub struct Rows {
    /// `patches + 1` offsets.
    pub off: Vec<usize>,
    /// Patch of every row.
    pub patch: Vec<u32>,
    /// Adjacency in row indices.
    pub adj: Vec<u32>,
}

impl Rows {
    /// The stacked layout of `batch`.
    pub fn new(batch: &PatchBatch) -> Self {
        let mut off = Vec::with_capacity(batch.len() + 1);
        off.push(0);
        for &v in &batch.valid {
            off.push(off.last().unwrap() + v as usize);
        }
        let rows = *off.last().unwrap();
        let mut patch = Vec::with_capacity(rows);
        let mut adj = Vec::with_capacity(rows * ADJ);
        for (p, &v) in batch.valid.iter().enumerate() {
            for s in 0..v as usize {
                patch.push(p as u32);
                for &k in &batch.adj[(p * batch.n + s) * ADJ..(p * batch.n + s + 1) * ADJ] {
                    adj.push(if k == EMPTY {
                        EMPTY
                    } else {
                        (off[p] + k as usize) as u32
                    });
                }
            }
        }
        Self { off, patch, adj }
    }

    /// Number of stacked rows.
    pub fn len(&self) -> usize {
        self.patch.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.patch.is_empty()
    }
}

/// Writes the `width`-wide rows of `h` into columns `off..off + width` of the `fw`-wide rows of
/// `f` (a face-wise concatenation F = [h1, h2, h3]).
pub fn write_columns(f: &mut [f32], fw: usize, off: usize, h: &[f32], width: usize) {
    f.chunks_mut(fw)
        .zip(h.chunks(width))
        .for_each(|(out, row)| out[off..off + width].copy_from_slice(row));
}

/// Gathers the first `width` features of every valid slot into stacked rows.
pub fn gather_features(batch: &PatchBatch, rows: &Rows, width: usize) -> Vec<f32> {
    let mut x = Vec::with_capacity(rows.len() * width);
    if width == FEAT {
        // A patch's valid slots are a prefix: one copy per patch.
        for (p, &v) in batch.valid.iter().enumerate() {
            let o = p * batch.n * FEAT;
            x.extend_from_slice(&batch.feat[o..o + v as usize * FEAT]);
        }
        return x;
    }
    for (p, &v) in batch.valid.iter().enumerate() {
        for s in 0..v as usize {
            let o = (p * batch.n + s) * FEAT;
            x.extend_from_slice(&batch.feat[o..o + width]);
        }
    }
    x
}

simd_dispatch! {
    /// σ_j = (G_j · G_0) / d_G for valid slots, 0 for padding, `[patches, n]`.
    pub fn similarity(g: &[f32], d_g: usize, rows: &Rows, n: usize) -> Vec<f32> {
        let patches = rows.off.len() - 1;
        let mut s = vec![0.0f32; patches * n];
        s.chunks_mut(n).enumerate().for_each(|(p, out)| {
            let r0 = rows.off[p];
            let g0 = &g[r0 * d_g..(r0 + 1) * d_g];
            for (j, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
                let gj = &g[r * d_g..(r + 1) * d_g];
                out[j] = dot(gj, g0) / d_g as f32;
            }
        });
        s
    }
}

/// `Σ a_i b_i` in [`DOT_LANES`] interleaved partial sums (then summed in order), so the
/// products vectorise; a single running sum is a serial chain of dependent adds.
#[inline(always)]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; DOT_LANES];
    let (ca, cb) = (a.chunks_exact(DOT_LANES), b.chunks_exact(DOT_LANES));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for ((s, &x), &y) in acc.iter_mut().zip(x).zip(y) {
            *s += x * y;
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// Partial sums of [`dot`]: one AVX-512 register.
pub const DOT_LANES: usize = 16;

/// Spec §4: `n'_i = normalize(Σ_valid w_j n_j)` with world-frame normals; `n_i` if the sum vanishes.
pub fn filter_normals(batch: &PatchBatch, coeff: &[f32], normals: &[Vec3]) -> Vec<Vec3> {
    (0..batch.len())
        .into_par_iter()
        .map(|p| {
            let mut s = glam::DVec3::ZERO;
            for j in 0..batch.valid[p] as usize {
                let f = batch.faces[p * batch.n + j] as usize;
                s += normals[f].as_dvec3() * coeff[p * batch.n + j] as f64;
            }
            let len = s.length();
            if len < 1e-12 {
                normals[batch.centers[p] as usize]
            } else {
                (s / len).as_vec3()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::Config;
    use crate::rng::Rng;

    #[test]
    fn dot_equals_the_plain_sum_within_rounding() {
        let mut rng = Rng::new(7);
        for len in [0usize, 1, 15, 16, 17, 128, 131] {
            let a: Vec<f32> = (0..len).map(|_| rng.normal() as f32).collect();
            let b: Vec<f32> = (0..len).map(|_| rng.normal() as f32).collect();
            let want: f64 = a.iter().zip(&b).map(|(x, y)| *x as f64 * *y as f64).sum();
            let got = dot(&a, &b) as f64;
            assert!(
                (got - want).abs() < 1e-5 * (1.0 + len as f64),
                "{len}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn strided_pooling_reads_only_its_column_block() {
        // Rows 9 wide, the pooled block is columns 3..7; other columns hold values that would
        // win the max and move the mean if they were read.
        let (width, hs, off) = (4usize, 9usize, 3usize);
        let row_off = [0usize, 3, 3, 5];
        let mut h = vec![1e6f32; 5 * hs];
        for r in 0..5 {
            for o in 0..width {
                h[r * hs + off + o] = (r * 10 + o) as f32;
            }
        }
        let g = pool(&h[off..], width, hs, &row_off);
        assert_eq!(g.len(), 3 * 2 * width);
        for o in 0..width {
            assert_eq!(g[o], (20 + o) as f32, "patch 0 max");
            assert_eq!(g[width + o], (10 + o) as f32, "patch 0 mean");
            assert_eq!(g[2 * width + o], 0.0, "empty patch max");
            assert_eq!(g[3 * width + o], 0.0, "empty patch mean");
            assert_eq!(g[4 * width + o], (40 + o) as f32, "patch 2 max");
            assert_eq!(g[5 * width + o], (35 + o) as f32, "patch 2 mean");
        }
    }

    #[test]
    fn graph_conv_into_a_column_block_equals_the_dense_one() {
        let cfg = Config::tiny();
        let model = Model::init(cfg.clone(), 3).expect("tiny model");
        let (rows, input) = (23usize, 7usize);
        let mut rng = Rng::new(5);
        let x: Vec<f32> = (0..rows * input).map(|_| rng.normal() as f32).collect();
        let adj: Vec<u32> = (0..rows)
            .flat_map(|r| {
                let mut v = vec![r as u32];
                v.extend((0..rng.below(4)).map(|_| rng.below(rows) as u32));
                v.resize(ADJ, EMPTY);
                v
            })
            .collect();
        let dense = graph_conv(&model, "mn.gc0", &x, rows, input, &adj, cfg.slope);
        let out = dense.len() / rows;
        // The same layer written into columns 5.. of 40-wide rows, reading x at stride 9.
        let xs = 9;
        let mut xw = vec![f32::NAN; rows * xs];
        for r in 0..rows {
            xw[r * xs..r * xs + input].copy_from_slice(&x[r * input..(r + 1) * input]);
        }
        let (fw, off) = (40usize, 5usize);
        let mut f = vec![-7.0f32; rows * fw];
        let layer = StridedIn { x: &xw, xs, input };
        let mut scratch = GcScratch::default();
        gc_products(&model, "mn.gc0", layer, rows, &mut scratch);
        gc_finish(
            &model,
            "mn.gc0",
            rows,
            &adj,
            cfg.slope,
            &mut f[off..],
            fw,
            &scratch,
        );
        for r in 0..rows {
            assert_eq!(
                &f[r * fw + off..r * fw + off + out],
                &dense[r * out..(r + 1) * out]
            );
            assert!(
                f[r * fw..r * fw + off].iter().all(|&v| v == -7.0),
                "left of the block"
            );
            assert!(
                f[r * fw + off + out..(r + 1) * fw]
                    .iter()
                    .all(|&v| v == -7.0),
                "right"
            );
        }
    }
}
