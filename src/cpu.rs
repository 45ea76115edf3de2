//! The CPU reference of the FCL network (spec §3), filtering (§4) and the whole denoise
//! pipeline. Every WGSL kernel is tested against the functions here.
//!
//! Valid rows of all patches in a batch are stacked into one matrix, so each per-face layer is
//! a single large GEMM (the `gemm` crate). Padded slots never become rows, so they cannot
//! reach any output. The per-patch half of a concatenated input ([F_j, g] and [F_j, q]) is
//! multiplied once per patch and broadcast, which does less work than the nominal count.

use crate::features::{mean_filter_angle, mean_filter_normals};
use crate::filter::update_vertices;
use crate::net::{
    auto_continue, predicted_noise_deg, Config, DenoiseOptions, DenoiseStats, Model, CATEGORIES,
    GEO_IN, MN_IN,
};
use crate::patch::{self, PatchBatch, PatchSource, ADJ, EMPTY, FEAT};
use crate::{Mesh, Topology};
use glam::Vec3;
use rayon::prelude::*;

/// `y[r·ys + o] (+)= Σ_k x[r·xs + k] · w[o·ws + k]` for `r < rows`, `o < out`, `k < kdim`:
/// rows of `x` times the transpose of a row-major `[out, ws]` weight block.
#[allow(clippy::too_many_arguments)]
pub fn gemm_xwt(
    y: &mut [f32],
    ys: usize,
    x: &[f32],
    xs: usize,
    w: &[f32],
    ws: usize,
    rows: usize,
    kdim: usize,
    out: usize,
    accumulate: bool,
) {
    if rows == 0 || out == 0 {
        return;
    }
    assert!(y.len() >= (rows - 1) * ys + out, "gemm: output too small");
    assert!(
        kdim == 0 || x.len() >= (rows - 1) * xs + kdim,
        "gemm: input too small"
    );
    assert!(
        kdim == 0 || w.len() >= (out - 1) * ws + kdim,
        "gemm: weights too small"
    );
    if kdim == 0 {
        if !accumulate {
            for r in 0..rows {
                y[r * ys..r * ys + out].fill(0.0);
            }
        }
        return;
    }
    // Single-threaded: parallelism comes from running sub-batches side by side (see `forward`).
    let par = gemm::Parallelism::None;
    // SAFETY: the asserts above keep every strided access inside the three slices.
    unsafe {
        gemm::gemm(
            rows,
            out,
            kdim,
            y.as_mut_ptr(),
            1,
            ys as isize,
            accumulate,
            x.as_ptr(),
            1,
            xs as isize,
            w.as_ptr(),
            ws as isize,
            1,
            1.0f32,
            1.0f32,
            false,
            false,
            false,
            par,
        );
    }
}

/// `dst[i, j] (+)= Σ_l lhs[i, l] · rhs[l, j]` with arbitrary row/column strides (in floats),
/// single-threaded; the backward passes use it for the transposed products.
#[allow(clippy::too_many_arguments)]
pub fn gemm_strided(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_rs: usize,
    dst_cs: usize,
    lhs: &[f32],
    lhs_rs: usize,
    lhs_cs: usize,
    rhs: &[f32],
    rhs_rs: usize,
    rhs_cs: usize,
    accumulate: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |rs: usize, cs: usize, r: usize, c: usize| (r - 1) * rs + (c - 1) * cs;
    assert!(
        dst.len() > last(dst_rs, dst_cs, m, n),
        "gemm: output too small"
    );
    if k == 0 {
        if !accumulate {
            for i in 0..m {
                for j in 0..n {
                    dst[i * dst_rs + j * dst_cs] = 0.0;
                }
            }
        }
        return;
    }
    assert!(
        lhs.len() > last(lhs_rs, lhs_cs, m, k),
        "gemm: lhs too small"
    );
    assert!(
        rhs.len() > last(rhs_rs, rhs_cs, k, n),
        "gemm: rhs too small"
    );
    // SAFETY: the asserts keep every strided access inside the slices.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            dst_cs as isize,
            dst_rs as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            1.0f32,
            1.0f32,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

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

/// `x · Wᵀ + b` for a Linear layer named `name` (`[out, in]` weights).
pub fn linear(model: &Model, name: &str, x: &[f32], rows: usize, input: usize) -> Vec<f32> {
    let w = model.get(&format!("{name}.w"));
    let b = model.get(&format!("{name}.b"));
    let out = b.len();
    assert_eq!(w.len(), out * input, "{name}: input width");
    let mut y = broadcast_rows(b, rows);
    gemm_xwt(&mut y, out, x, input, w, input, rows, input, out, true);
    y
}

fn broadcast_rows(b: &[f32], rows: usize) -> Vec<f32> {
    let mut y = Vec::with_capacity(rows * b.len());
    for _ in 0..rows {
        y.extend_from_slice(b);
    }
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
    let ws = model.get(&format!("{name}.w_self"));
    let wn = model.get(&format!("{name}.w_nb"));
    let b = model.get(&format!("{name}.b"));
    let out = b.len();
    let mut s = broadcast_rows(b, rows);
    gemm_xwt(&mut s, out, x, input, ws, input, rows, input, out, true);
    let mut nb = vec![0.0f32; rows * out];
    gemm_xwt(&mut nb, out, x, input, wn, input, rows, input, out, false);
    s.chunks_mut(out).enumerate().for_each(|(r, h)| {
        let a = &adj[r * ADJ..r * ADJ + ADJ];
        for (o, hv) in h.iter_mut().enumerate() {
            let mut m = f32::NEG_INFINITY;
            for &k in a {
                if k != EMPTY {
                    m = m.max(nb[k as usize * out + o]);
                }
            }
            let v = *hv + m;
            *hv = if v < 0.0 { v * slope } else { v };
        }
    });
    s
}

/// Masked pooling of stacked rows per patch: `[max over valid rows, mean over valid rows]`.
pub fn pool(h: &[f32], width: usize, row_off: &[usize]) -> Vec<f32> {
    let patches = row_off.len() - 1;
    let mut g = vec![0.0f32; patches * 2 * width];
    g.chunks_mut(2 * width).enumerate().for_each(|(p, out)| {
        let (lo, hi) = (row_off[p], row_off[p + 1]);
        let (mx, mean) = out.split_at_mut(width);
        mx.fill(f32::NEG_INFINITY);
        for r in lo..hi {
            for (o, v) in h[r * width..(r + 1) * width].iter().enumerate() {
                mx[o] = mx[o].max(*v);
                mean[o] += v;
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

/// Gathers the first `width` features of every valid slot into stacked rows.
pub fn gather_features(batch: &PatchBatch, rows: &Rows, width: usize) -> Vec<f32> {
    let mut x = Vec::with_capacity(rows.len() * width);
    for (p, &v) in batch.valid.iter().enumerate() {
        for s in 0..v as usize {
            let o = (p * batch.n + s) * FEAT;
            x.extend_from_slice(&batch.feat[o..o + width]);
        }
    }
    x
}

/// The three GraphConvs of a module and the face-wise concatenation F = [h1, h2, h3].
fn gc_stack(
    model: &Model,
    module: &str,
    x: &[f32],
    input: usize,
    widths: &[usize; 3],
    rows: &Rows,
) -> (Vec<f32>, Vec<f32>) {
    let slope = model.config.slope;
    let n = rows.len();
    let h1 = graph_conv(
        model,
        &format!("{module}.gc0"),
        x,
        n,
        input,
        &rows.adj,
        slope,
    );
    let h2 = graph_conv(
        model,
        &format!("{module}.gc1"),
        &h1,
        n,
        widths[0],
        &rows.adj,
        slope,
    );
    let h3 = graph_conv(
        model,
        &format!("{module}.gc2"),
        &h2,
        n,
        widths[1],
        &rows.adj,
        slope,
    );
    let fw = Config::face_width(widths);
    let mut f = vec![0.0f32; n * fw];
    f.chunks_mut(fw).enumerate().for_each(|(r, out)| {
        out[..widths[0]].copy_from_slice(&h1[r * widths[0]..(r + 1) * widths[0]]);
        out[widths[0]..widths[0] + widths[1]]
            .copy_from_slice(&h2[r * widths[1]..(r + 1) * widths[1]]);
        out[widths[0] + widths[1]..].copy_from_slice(&h3[r * widths[2]..(r + 1) * widths[2]]);
    });
    (f, h3)
}

/// First layer of a per-row MLP whose input is `[F_j (per row), z (per patch)]`: the `z` half
/// is multiplied once per patch and broadcast to the patch's rows.
fn split_linear(
    model: &Model,
    name: &str,
    f: &[f32],
    fw: usize,
    z: &[f32],
    zw: usize,
    rows: &Rows,
) -> Vec<f32> {
    let w = model.get(&format!("{name}.w"));
    let b = model.get(&format!("{name}.b"));
    let out = b.len();
    let ws = fw + zw;
    assert_eq!(w.len(), out * ws, "{name}: input width");
    let patches = rows.off.len() - 1;
    let mut u = broadcast_rows(b, patches);
    gemm_xwt(&mut u, out, z, zw, &w[fw..], ws, patches, zw, out, true);
    let mut y = vec![0.0f32; rows.len() * out];
    y.chunks_mut(out).enumerate().for_each(|(r, row)| {
        let p = rows.patch[r] as usize;
        row.copy_from_slice(&u[p * out..(p + 1) * out]);
    });
    gemm_xwt(&mut y, out, f, fw, w, ws, rows.len(), fw, out, true);
    y
}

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

/// Patches per sub-batch: small enough that a sub-batch's activations stay in cache.
const SUB_BATCH: usize = 16;

/// The forward pass of spec §3 on a batch of patches, sub-batches in parallel.
pub fn forward(model: &Model, batch: &PatchBatch) -> Outputs {
    if batch.len() <= SUB_BATCH {
        return forward_serial(model, batch);
    }
    let parts: Vec<Outputs> = (0..batch.len().div_ceil(SUB_BATCH))
        .into_par_iter()
        .map(|i| {
            forward_serial(
                model,
                &batch.slice(i * SUB_BATCH, ((i + 1) * SUB_BATCH).min(batch.len())),
            )
        })
        .collect();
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

/// The forward pass on one thread.
pub fn forward_serial(model: &Model, batch: &PatchBatch) -> Outputs {
    let cfg = &model.config;
    assert_eq!(
        batch.n, cfg.n,
        "patches were cut for N = {}, the model has N = {}",
        batch.n, cfg.n
    );
    let slope = cfg.slope;
    let rows = Rows::new(batch);
    let nrows = rows.len();
    let b = batch.len();
    let n = cfg.n;

    // M_n: noise-aware weights per face.
    let x7 = gather_features(batch, &rows, MN_IN);
    let (f_mn, h3) = gc_stack(model, "mn", &x7, MN_IN, &cfg.mn_gc, &rows);
    let g_mn = pool(&h3, cfg.mn_gc[2], &rows.off);
    let fw = Config::face_width(&cfg.mn_gc);
    let mut h = split_linear(model, "mn.mlp0", &f_mn, fw, &g_mn, 2 * cfg.mn_gc[2], &rows);
    lrelu(&mut h, slope);
    let mut width = cfg.mn_mlp[0];
    for (i, &o) in cfg.mn_mlp.iter().enumerate().skip(1) {
        h = linear(model, &format!("mn.mlp{i}"), &h, nrows, width);
        lrelu(&mut h, slope);
        width = o;
    }
    let mut wn_rows = linear(
        model,
        &format!("mn.mlp{}", cfg.mn_mlp.len()),
        &h,
        nrows,
        width,
    );
    sigmoid(&mut wn_rows);

    // Classifier: category feature q and logits per patch.
    let x6 = gather_features(batch, &rows, GEO_IN);
    let (_, h3c) = gc_stack(model, "cls", &x6, GEO_IN, &cfg.cls_gc, &rows);
    let mut q = pool(&h3c, cfg.cls_gc[2], &rows.off);
    let mut width = 2 * cfg.cls_gc[2];
    for (i, &o) in cfg.cls_fc.iter().enumerate() {
        q = linear(model, &format!("cls.fc{i}"), &q, b, width);
        lrelu(&mut q, slope);
        width = o;
    }
    let logits = linear(model, &format!("cls.fc{}", cfg.cls_fc.len()), &q, b, width);

    // M_g: geometry-aware weights from the similarity of each face's G to the centre's.
    let (f_mg, _) = gc_stack(model, "mg", &x6, GEO_IN, &cfg.mg_gc, &rows);
    let fw = Config::face_width(&cfg.mg_gc);
    let mut g = split_linear(model, "mg.mlp0", &f_mg, fw, &q, cfg.q_width(), &rows);
    lrelu(&mut g, slope);
    let mut width = cfg.mg_mlp[0];
    for (i, &o) in cfg.mg_mlp.iter().enumerate().skip(1) {
        g = linear(model, &format!("mg.mlp{i}"), &g, nrows, width);
        lrelu(&mut g, slope);
        width = o;
    }
    let sim = similarity(&g, width, &rows, n);
    let mut s = sim;
    let mut sw = n;
    for (i, &o) in cfg.sim_fc.iter().enumerate() {
        s = linear(model, &format!("mg.fc{i}"), &s, b, sw);
        lrelu(&mut s, slope);
        sw = o;
    }
    let mut wg = linear(model, &format!("mg.fc{}", cfg.sim_fc.len()), &s, b, sw);
    sigmoid(&mut wg);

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

/// σ_j = (G_j · G_0) / d_G for valid slots, 0 for padding, `[patches, n]`.
pub fn similarity(g: &[f32], d_g: usize, rows: &Rows, n: usize) -> Vec<f32> {
    let patches = rows.off.len() - 1;
    let mut s = vec![0.0f32; patches * n];
    s.chunks_mut(n).enumerate().for_each(|(p, out)| {
        let r0 = rows.off[p];
        let g0 = &g[r0 * d_g..(r0 + 1) * d_g];
        for (j, r) in (rows.off[p]..rows.off[p + 1]).enumerate() {
            let gj = &g[r * d_g..(r + 1) * d_g];
            out[j] = gj.iter().zip(g0).map(|(a, b)| a * b).sum::<f32>() / d_g as f32;
        }
    });
    s
}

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

/// Per-pass inputs of the network: noisy normals, centroids and a^M of the current mesh.
pub struct PassFeatures {
    /// Face normals.
    pub normals: Vec<Vec3>,
    /// Face centroids.
    pub centroids: Vec<Vec3>,
    /// a^M per face, radians.
    pub angle: Vec<f32>,
}

impl PassFeatures {
    /// Computes them for `mesh` (spec §2 with I = `mean_iters`).
    pub fn new(mesh: &Mesh, topo: &Topology, mean_iters: usize) -> Self {
        let normals = mesh.face_normals();
        let mean = mean_filter_normals(mesh, topo, mean_iters);
        Self {
            angle: mean_filter_angle(&normals, &mean),
            centroids: mesh.face_centroids(),
            normals,
        }
    }

    /// What patches of `mesh` are cut from with these features.
    pub fn source<'a>(&'a self, mesh: &'a Mesh, topo: &'a Topology) -> PatchSource<'a> {
        PatchSource {
            topo,
            positions: &mesh.positions,
            faces: &mesh.faces,
            normals: &self.normals,
            centroids: &self.centroids,
            angle: &self.angle,
        }
    }
}

/// FCL denoising on the CPU: P passes of features → patches → network → filtered normals →
/// K vertex iterations. `progress(done, total)` is called after each chunk.
pub fn denoise(
    mesh: &Mesh,
    topo: &Topology,
    model: &Model,
    opts: &DenoiseOptions,
    progress: &dyn Fn(usize, usize),
) -> (Mesh, DenoiseStats) {
    let t0 = std::time::Instant::now();
    let cfg = &model.config;
    let mut cur = mesh.clone();
    let nf = mesh.num_faces();
    let mut stats = DenoiseStats {
        faces: nf,
        ..Default::default()
    };
    let total = nf * opts.passes;
    // Patch membership and order come from the input mesh and stay fixed over the passes (the
    // GPU uploads them once); each chunk's layout is rebuilt from these centroids, so memory
    // stays bounded by the chunk size.
    let layout_centroids = mesh.face_centroids();
    let chunk = opts.chunk.max(1);
    // Tangential relaxation (off by default) needs the edge neighbours; the faces never change.
    let neighbors = if opts.relax > 0 {
        crate::filter::vertex_neighbors(mesh)
    } else {
        Vec::new()
    };
    for pass in 0..opts.passes {
        let pf = PassFeatures::new(&cur, topo, cfg.mean_iters);
        let src = pf.source(&cur, topo);
        let mut filtered = Vec::with_capacity(nf);
        let mut one_minus_wn = 0.0f64;
        for start in (0..nf).step_by(chunk) {
            let centers: Vec<u32> = (start as u32..(start + chunk).min(nf) as u32).collect();
            let mut batch = patch::layout(topo, &layout_centroids, &centers, cfg.r, cfg.n);
            patch::fill_features(&mut batch, &src);
            let t = std::time::Instant::now();
            let out = forward(model, &batch);
            stats.network_seconds += t.elapsed().as_secs_f64();
            stats.flops += batch
                .valid
                .iter()
                .map(|&v| cfg.flops_per_patch(v as usize))
                .sum::<f64>();
            filtered.extend(filter_normals(&batch, &out.coeff, &pf.normals));
            // Slot 0 of each patch is its centre face.
            one_minus_wn += (0..batch.len())
                .map(|p| 1.0 - out.wn[p * batch.n] as f64)
                .sum::<f64>();
            stats.patches += batch.len();
            progress(pass * nf + start + centers.len(), total);
        }
        // The vertex update, then `relax` rounds of one relaxation step and the update again.
        for round in 0..=opts.relax {
            if round > 0 {
                let fixed = Some(&topo.boundary_vertex[..]);
                crate::filter::relax_tangential(
                    &mut cur.positions,
                    &cur.faces,
                    &neighbors,
                    1,
                    0.5,
                    fixed,
                );
            }
            update_vertices(
                &mut cur.positions,
                &cur.faces,
                topo,
                &filtered,
                opts.vertex_iters,
                None,
            );
        }
        stats
            .pass_noise_deg
            .push(predicted_noise_deg(one_minus_wn, nf));
        if opts.auto_passes && !auto_continue(pass + 1, opts.passes, stats.pass_noise_deg[pass]) {
            break;
        }
    }
    stats.seconds = t0.elapsed().as_secs_f64();
    (cur, stats)
}
