//! The FCL network on the GPU (spec §3) and the filtering step (§4), one chunk of patches at a
//! time: patch frames and features, GEMMs with fused bias/activation, GraphConv's neighbour max,
//! pooling, similarity, coefficients. CPU counterparts live in `crate::cpu` and `crate::patch`.

use super::kernels::{params4, Kernels};
use super::{scratch, storage};
use crate::net::{Config, Model, CATEGORIES, GEO_IN, MN_IN};
use crate::patch::{PatchBatch, ADJ, EMPTY};
use crate::{Error, Result};
use std::collections::HashMap;

/// Activation fused into a GEMM's epilogue.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Act {
    /// None.
    Linear = 0,
    /// Leaky ReLU with the model's slope.
    LRelu = 1,
    /// Logistic sigmoid.
    Sigmoid = 2,
}

/// Parameter block of `gemm.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GemmParams {
    rows: u32,
    k: u32,
    out: u32,
    act: u32,
    x_stride: u32,
    x_off: u32,
    w_stride: u32,
    w_off: u32,
    y_stride: u32,
    y_off: u32,
    use_u: u32,
    u_stride: u32,
    slope: f32,
    has_bias: u32,
    p0: u32,
    p1: u32,
}

/// Parameter block of `graph_max.wgsl` (both entries) and `graph_max_backward.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GraphMaxParams {
    rows: u32,
    out: u32,
    h_stride: u32,
    h_off: u32,
    slope: f32,
    p0: u32,
    p1: u32,
    p2: u32,
}

impl GraphMaxParams {
    /// `rows × out` outputs, h rows at `h_stride`/`h_off`.
    pub(crate) fn new(rows: usize, out: usize, h_stride: usize, h_off: usize, slope: f32) -> Self {
        Self {
            rows: rows as u32,
            out: out as u32,
            h_stride: h_stride as u32,
            h_off: h_off as u32,
            slope,
            p0: 0,
            p1: 0,
            p2: 0,
        }
    }
}

/// One dense product: `y[:, y_off..y_off+out] = act(x[:, x_off..x_off+k] · W[:, w_off..w_off+k]ᵀ + b + u[patch])`.
pub struct Gemm<'a> {
    /// Input rows.
    pub x: &'a wgpu::Buffer,
    /// Input row stride and column offset (floats, multiples of 4).
    pub x_stride: usize,
    /// Column offset into x.
    pub x_off: usize,
    /// Inner dimension (multiple of 4).
    pub k: usize,
    /// Weights `[out, w_stride]`.
    pub w: &'a wgpu::Buffer,
    /// Weight row stride.
    pub w_stride: usize,
    /// Column offset into the weights.
    pub w_off: usize,
    /// Bias per output.
    pub bias: Option<&'a wgpu::Buffer>,
    /// Per-patch addend `[patches, u_stride]` and the row → patch map.
    pub u: Option<(&'a wgpu::Buffer, usize, &'a wgpu::Buffer)>,
    /// Output rows.
    pub y: &'a wgpu::Buffer,
    /// Output row stride.
    pub y_stride: usize,
    /// Output column offset.
    pub y_off: usize,
    /// Outputs.
    pub out: usize,
    /// Rows.
    pub rows: usize,
    /// Activation.
    pub act: Act,
    /// Leaky-ReLU slope.
    pub slope: f32,
}

/// Records one GEMM.
pub fn gemm(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut wgpu::ComputePass,
    g: &Gemm,
    dummy: &wgpu::Buffer,
) {
    if g.rows == 0 {
        return;
    }
    debug_assert!(
        g.k.is_multiple_of(4)
            && g.x_stride.is_multiple_of(4)
            && g.x_off.is_multiple_of(4)
            && g.w_stride.is_multiple_of(4)
            && g.w_off.is_multiple_of(4)
    );
    let p = GemmParams {
        rows: g.rows as u32,
        k: g.k as u32,
        out: g.out as u32,
        act: g.act as u32,
        x_stride: g.x_stride as u32,
        x_off: g.x_off as u32,
        w_stride: g.w_stride as u32,
        w_off: g.w_off as u32,
        y_stride: g.y_stride as u32,
        y_off: g.y_off as u32,
        use_u: g.u.is_some() as u32,
        u_stride: g.u.map_or(0, |u| u.1 as u32),
        slope: g.slope,
        has_bias: g.bias.is_some() as u32,
        p0: 0,
        p1: 0,
    };
    let (u, rp) = g.u.map_or((dummy, dummy), |u| (u.0, u.2));
    // gemm.wgsl: 8 × 8 threads, each 8 rows × 4 outputs.
    let groups = ((g.out as u32).div_ceil(32), (g.rows as u32).div_ceil(64), 1);
    k.dispatch(
        d,
        pass,
        "gemm",
        bytemuck::bytes_of(&p),
        &[g.x, g.w, g.bias.unwrap_or(dummy), u, rp, g.y],
        groups,
    );
}

/// FLOPs one GEMM call performs (2 · rows · k · out), for benchmarks.
pub fn gemm_flops(rows: usize, k: usize, out: usize) -> f64 {
    2.0 * rows as f64 * k as f64 * out as f64
}

/// Rounds up to a multiple of 4.
pub fn pad4(x: usize) -> usize {
    x.div_ceil(4) * 4
}

/// The model's weights on the GPU: GraphConv layers as `[W_self; W_nb]` (`[2·out, k]`, bias
/// zero on the W_nb half), inputs padded to a multiple of 4 with zero columns.
pub struct GpuWeights {
    layers: HashMap<String, (wgpu::Buffer, wgpu::Buffer, usize)>,
}

impl GpuWeights {
    /// Checks that the GPU kernels can run `config` (vec4 layout needs widths that are
    /// multiples of 4; packed adjacency needs N ≤ 255).
    pub fn check(config: &Config) -> Result<()> {
        let widths = config
            .mn_gc
            .iter()
            .chain(&config.cls_gc)
            .chain(&config.mg_gc)
            .chain(&config.mn_mlp)
            .chain(&config.cls_fc)
            .chain(&config.mg_mlp)
            .chain(&config.sim_fc);
        if widths.clone().any(|w| !w.is_multiple_of(4)) || !config.n.is_multiple_of(4) {
            return Err(Error::Unsupported(
                "the GPU backend needs every width and N to be multiples of 4 (use --backend cpu)"
                    .into(),
            ));
        }
        if config.n > 255 {
            return Err(Error::Unsupported(
                "the GPU backend packs in-patch adjacency in bytes: N must be ≤ 255".into(),
            ));
        }
        Ok(())
    }

    /// Uploads `model`.
    pub fn new(device: &wgpu::Device, model: &Model) -> Result<Self> {
        Self::check(&model.config)?;
        let mut layers = HashMap::new();
        for l in PackedLayer::all(&model.config) {
            let (w, b) = l.pack(model.tensors());
            layers.insert(
                l.name.clone(),
                (
                    storage(device, &l.name, &w),
                    storage(device, &l.name, &b),
                    l.kp,
                ),
            );
        }
        Ok(Self { layers })
    }

    fn get(&self, layer: &str) -> (&wgpu::Buffer, &wgpu::Buffer, usize) {
        let (w, b, k) = &self.layers[layer];
        (w, b, *k)
    }
}

/// One layer in the GPU layout: weights `[out, kp]` with the input padded to a multiple of 4
/// by zero columns; a GraphConv stacks `[W_self; W_nb]` into `[2·out, kp]` with bias `[b; 0]`.
#[derive(Clone, Debug)]
pub struct PackedLayer {
    /// Layer name (`mn.gc0`, `cls.fc1`, ...).
    pub name: String,
    /// Input width of the model tensor.
    pub k: usize,
    /// Padded input width.
    pub kp: usize,
    /// Outputs (per half, for a GraphConv).
    pub out: usize,
    /// Whether it is a GraphConv (stacked halves).
    pub graph: bool,
}

impl PackedLayer {
    /// Every layer of `config`, in tensor order.
    pub fn all(config: &Config) -> Vec<Self> {
        config
            .tensor_specs()
            .into_iter()
            .filter_map(|(name, shape)| {
                let (layer, graph) = match (name.strip_suffix(".w"), name.strip_suffix(".w_self")) {
                    (Some(l), _) => (l.to_string(), false),
                    (_, Some(l)) => (l.to_string(), true),
                    _ => return None,
                };
                Some(Self {
                    name: layer,
                    k: shape[1],
                    kp: pad4(shape[1]),
                    out: shape[0],
                    graph,
                })
            })
            .collect()
    }

    /// Rows of the packed weight matrix (and length of the packed bias).
    pub fn rows(&self) -> usize {
        if self.graph {
            2 * self.out
        } else {
            self.out
        }
    }

    /// The weight tensors of this layer in the model's naming.
    pub fn weight_names(&self) -> Vec<String> {
        if self.graph {
            vec![
                format!("{}.w_self", self.name),
                format!("{}.w_nb", self.name),
            ]
        } else {
            vec![format!("{}.w", self.name)]
        }
    }

    /// Packs this layer's tensors (weights, or any tensor-shaped state such as Adam moments).
    pub fn pack(&self, t: &std::collections::BTreeMap<String, Vec<f32>>) -> (Vec<f32>, Vec<f32>) {
        let (out, k, kp) = (self.out, self.k, self.kp);
        let mut w = vec![0.0f32; self.rows() * kp];
        for (h, name) in self.weight_names().iter().enumerate() {
            let src = &t[name];
            for o in 0..out {
                let r = h * out + o;
                w[r * kp..r * kp + k].copy_from_slice(&src[o * k..(o + 1) * k]);
            }
        }
        let mut b = t[&format!("{}.b", self.name)].clone();
        b.resize(self.rows(), 0.0);
        (w, b)
    }

    /// The inverse of [`Self::pack`]: writes this layer's tensors into `t`.
    pub fn unpack(
        &self,
        w: &[f32],
        b: &[f32],
        t: &mut std::collections::BTreeMap<String, Vec<f32>>,
    ) {
        let (out, k, kp) = (self.out, self.k, self.kp);
        for (h, name) in self.weight_names().iter().enumerate() {
            let mut v = vec![0.0f32; out * k];
            for o in 0..out {
                let r = h * out + o;
                v[o * k..(o + 1) * k].copy_from_slice(&w[r * kp..r * kp + k]);
            }
            t.insert(name.clone(), v);
        }
        t.insert(format!("{}.b", self.name), b[..out].to_vec());
    }
}

/// The stacked-row layout of one chunk of patches, uploaded once per mesh.
pub struct ChunkLayout {
    /// Patches in the chunk.
    pub patches: usize,
    /// Valid rows in the chunk.
    pub rows: usize,
    /// Patch of each row.
    pub row_patch: wgpu::Buffer,
    /// Face of each row.
    pub row_face: wgpu::Buffer,
    /// In-patch adjacency of each row: four slots packed in bytes (255 = none).
    pub row_adj: wgpu::Buffer,
    /// First row of each patch, plus the end.
    pub row_off: wgpu::Buffer,
}

impl ChunkLayout {
    /// Packs the layout of `batch` (features unused).
    pub fn new(device: &wgpu::Device, batch: &PatchBatch) -> Self {
        let (row_patch, row_face, row_adj, row_off) = pack_rows(batch);
        Self {
            patches: batch.len(),
            rows: row_face.len(),
            row_patch: storage(device, "row_patch", &row_patch),
            row_face: storage(device, "row_face", &row_face),
            row_adj: storage(device, "row_adj", &row_adj),
            row_off: storage(device, "row_off", &row_off),
        }
    }
}

/// Stacked rows of a batch: (row → patch, row → face, packed adjacency, patch → first row).
pub fn pack_rows(batch: &PatchBatch) -> (Vec<u32>, Vec<u32>, Vec<u32>, Vec<u32>) {
    let mut row_patch = Vec::new();
    let mut row_face = Vec::new();
    let mut row_adj = Vec::new();
    let mut row_off = vec![0u32];
    for p in 0..batch.len() {
        for s in 0..batch.valid[p] as usize {
            let i = p * batch.n + s;
            row_patch.push(p as u32);
            row_face.push(batch.faces[i]);
            let mut packed = 0u32;
            for e in 0..ADJ {
                let k = batch.adj[i * ADJ + e];
                let byte = if k == EMPTY { 255 } else { k };
                packed |= byte << (8 * e);
            }
            row_adj.push(packed);
        }
        row_off.push(row_face.len() as u32);
    }
    (row_patch, row_face, row_adj, row_off)
}

/// Reverse in-patch adjacency as CSR over stacked rows: for each row k, the rows j (ascending)
/// whose adjacency lists k — the gather lists of GraphConv's backward.
pub fn reverse_adjacency(
    row_patch: &[u32],
    row_adj: &[u32],
    row_off: &[u32],
) -> (Vec<u32>, Vec<u32>) {
    let rows = row_patch.len();
    let target = |j: usize, e: usize| {
        let slot = (row_adj[j] >> (8 * e)) & 255;
        (slot != 255).then(|| row_off[row_patch[j] as usize] + slot)
    };
    let mut off = vec![0u32; rows + 1];
    for j in 0..rows {
        for e in 0..ADJ {
            if let Some(k) = target(j, e) {
                off[k as usize + 1] += 1;
            }
        }
    }
    for k in 0..rows {
        off[k + 1] += off[k];
    }
    let mut fill = off.clone();
    let mut items = vec![0u32; off[rows] as usize];
    for j in 0..rows {
        for e in 0..ADJ {
            if let Some(k) = target(j, e) {
                items[fill[k as usize] as usize] = j as u32;
                fill[k as usize] += 1;
            }
        }
    }
    (off, items)
}

/// Pooled intermediate buffers, sized for the largest chunk and reused by every chunk.
pub struct NetScratch {
    /// Row capacity.
    pub max_rows: usize,
    /// Patch capacity.
    pub max_patches: usize,
    /// Input features `[rows, 8]`.
    pub x8: wgpu::Buffer,
    sn: wgpu::Buffer,
    f_mn: wgpu::Buffer,
    f_cls: wgpu::Buffer,
    f_mg: wgpu::Buffer,
    act: [wgpu::Buffer; 2],
    /// W^n per row.
    pub wn: wgpu::Buffer,
    u: wgpu::Buffer,
    gpool: wgpu::Buffer,
    pp: [wgpu::Buffer; 2],
    q: wgpu::Buffer,
    /// Classifier logits `[patches, 4]`.
    pub logits: wgpu::Buffer,
    sim: wgpu::Buffer,
    /// W^g `[patches, N]`.
    pub wg: wgpu::Buffer,
    /// Coefficients `[patches, N]`.
    pub coeff: wgpu::Buffer,
    frame: wgpu::Buffer,
    dummy: wgpu::Buffer,
}

/// The widest row any per-row buffer of `c` holds, in floats.
pub fn widest_row(c: &Config) -> usize {
    let gcmax = c.widest_gc();
    [
        8,
        2 * gcmax,
        Config::face_width(&c.mn_gc),
        Config::face_width(&c.cls_gc),
        Config::face_width(&c.mg_gc),
    ]
    .into_iter()
    .chain(c.mn_mlp.iter().copied())
    .chain(c.mg_mlp.iter().copied())
    .max()
    .unwrap()
}

impl NetScratch {
    /// Buffers for chunks of up to `rows` rows and `patches` patches.
    pub fn new(device: &wgpu::Device, c: &Config, rows: usize, patches: usize) -> Self {
        let gcmax = c.widest_gc();
        let mlp = c.mn_mlp.iter().chain(&c.mg_mlp).copied().max().unwrap();
        let per_patch = c
            .cls_fc
            .iter()
            .chain(&c.sim_fc)
            .copied()
            .chain([c.n, CATEGORIES])
            .max()
            .unwrap();
        let w3 = c.mn_gc[2].max(c.cls_gc[2]).max(c.mg_gc[2]);
        let s = |l: &str, n: usize| scratch(device, l, n);
        Self {
            max_rows: rows,
            max_patches: patches,
            x8: s("x8", rows * 8),
            sn: s("sn", rows * 2 * gcmax),
            f_mn: s("f_mn", rows * Config::face_width(&c.mn_gc)),
            f_cls: s("f_cls", rows * Config::face_width(&c.cls_gc)),
            f_mg: s("f_mg", rows * Config::face_width(&c.mg_gc)),
            act: [s("act0", rows * mlp), s("act1", rows * mlp)],
            wn: s("wn", rows),
            u: s("u", patches * c.mn_mlp[0].max(c.mg_mlp[0])),
            gpool: s("gpool", patches * 2 * w3),
            pp: [s("pp0", patches * per_patch), s("pp1", patches * per_patch)],
            q: s("q", patches * c.q_width()),
            logits: s("logits", patches * CATEGORIES),
            sim: s("sim", patches * c.n),
            wg: s("wg", patches * c.n),
            coeff: s("coeff", patches * c.n),
            frame: s("frame", patches * 16),
            dummy: s("dummy", 4),
        }
    }
}

/// Per-face inputs the network reads: the current mesh's geometry and a^M.
pub struct FaceInputs<'a> {
    /// Packed positions.
    pub pos: &'a wgpu::Buffer,
    /// Triangles.
    pub tri: &'a wgpu::Buffer,
    /// Face normals.
    pub normal: &'a wgpu::Buffer,
    /// Face centroids.
    pub centroid: &'a wgpu::Buffer,
    /// a^M.
    pub angle: &'a wgpu::Buffer,
}

/// Records patch frames and features of a chunk into `s.x8`.
pub fn encode_features(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut wgpu::ComputePass,
    c: &ChunkLayout,
    f: &FaceInputs,
    s: &NetScratch,
) {
    k.dispatch_1d(
        d,
        pass,
        "patch_frame",
        &params4(c.patches as u32, 0, 0, 0),
        &[
            f.pos,
            f.tri,
            f.normal,
            f.centroid,
            &c.row_off,
            &c.row_face,
            &s.frame,
        ],
        c.patches,
    );
    k.dispatch_1d(
        d,
        pass,
        "patch_features",
        &params4(c.rows as u32, 0, 0, 0),
        &[
            f.normal,
            f.centroid,
            f.angle,
            &c.row_patch,
            &c.row_face,
            &s.frame,
            &s.x8,
        ],
        c.rows,
    );
}

/// Records the network on `s.x8` and the filtering of the chunk's centre normals into `filtered`.
#[allow(clippy::too_many_arguments)]
pub fn encode_network(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut wgpu::ComputePass,
    cfg: &Config,
    w: &GpuWeights,
    c: &ChunkLayout,
    s: &NetScratch,
    normal: &wgpu::Buffer,
    filtered: &wgpu::Buffer,
) {
    let slope = cfg.slope;
    let rows = c.rows;
    let b = c.patches;
    let lin = |pass: &mut wgpu::ComputePass,
               layer: &str,
               x: &wgpu::Buffer,
               x_stride: usize,
               x_off: usize,
               kk: usize,
               y: &wgpu::Buffer,
               n: usize,
               out: usize,
               act: Act| {
        let (wb, bb, kp) = w.get(layer);
        let kk = if kk == 0 { kp } else { kk };
        gemm(
            k,
            d,
            pass,
            &Gemm {
                x,
                x_stride,
                x_off,
                k: kk,
                w: wb,
                w_stride: kp,
                w_off: 0,
                bias: Some(bb),
                u: None,
                y,
                y_stride: out,
                y_off: 0,
                out,
                rows: n,
                act,
                slope,
            },
            &s.dummy,
        );
    };
    // The three GraphConvs of a module, writing F = [h1, h2, h3] into `f`.
    let gc_stack =
        |pass: &mut wgpu::ComputePass, module: &str, widths: &[usize; 3], f: &wgpu::Buffer| {
            let fw = Config::face_width(widths);
            let mut in_off = 0;
            let mut out_off = 0;
            for (i, &o) in widths.iter().enumerate() {
                let layer = format!("{module}.gc{i}");
                let (wb, bb, kp) = w.get(&layer);
                let (x, xs, xo) = if i == 0 {
                    (&s.x8, 8, 0)
                } else {
                    (f, fw, in_off)
                };
                gemm(
                    k,
                    d,
                    pass,
                    &Gemm {
                        x,
                        x_stride: xs,
                        x_off: xo,
                        k: kp,
                        w: wb,
                        w_stride: kp,
                        w_off: 0,
                        bias: Some(bb),
                        u: None,
                        y: &s.sn,
                        y_stride: 2 * o,
                        y_off: 0,
                        out: 2 * o,
                        rows,
                        act: Act::Linear,
                        slope,
                    },
                    &s.dummy,
                );
                let gp = GraphMaxParams::new(rows, o, fw, out_off, slope);
                k.dispatch_1d(
                    d,
                    pass,
                    "graph_max",
                    bytemuck::bytes_of(&gp),
                    &[&s.sn, &c.row_patch, &c.row_adj, &c.row_off, f],
                    rows * o,
                );
                in_off = out_off;
                out_off += o;
            }
            fw
        };
    // First layer of a per-row MLP on [F_j, z_patch]: the z half once per patch, broadcast.
    #[allow(clippy::too_many_arguments)]
    let split = |pass: &mut wgpu::ComputePass,
                 layer: &str,
                 f: &wgpu::Buffer,
                 fw: usize,
                 z: &wgpu::Buffer,
                 zw: usize,
                 y: &wgpu::Buffer,
                 out: usize| {
        let (wb, bb, kp) = w.get(layer);
        gemm(
            k,
            d,
            pass,
            &Gemm {
                x: z,
                x_stride: zw,
                x_off: 0,
                k: zw,
                w: wb,
                w_stride: kp,
                w_off: fw,
                bias: Some(bb),
                u: None,
                y: &s.u,
                y_stride: out,
                y_off: 0,
                out,
                rows: b,
                act: Act::Linear,
                slope,
            },
            &s.dummy,
        );
        gemm(
            k,
            d,
            pass,
            &Gemm {
                x: f,
                x_stride: fw,
                x_off: 0,
                k: fw,
                w: wb,
                w_stride: kp,
                w_off: 0,
                bias: None,
                u: Some((&s.u, out, &c.row_patch)),
                y,
                y_stride: out,
                y_off: 0,
                out,
                rows,
                act: Act::LRelu,
                slope,
            },
            &s.dummy,
        );
    };
    let pool = |pass: &mut wgpu::ComputePass, f: &wgpu::Buffer, fw: usize, widths: &[usize; 3]| {
        let w3 = widths[2];
        k.dispatch_1d(
            d,
            pass,
            "pool",
            &params4(b as u32, w3 as u32, fw as u32, (fw - w3) as u32),
            &[f, &c.row_off, &s.gpool],
            b * w3,
        );
    };

    // Per-row MLP layers 1.. (LReLU), ping-ponging between the two activation buffers;
    // returns which one holds the result.
    let mlp_rest = |pass: &mut wgpu::ComputePass, module: &str, widths: &[usize]| {
        let mut cur = 0;
        for i in 1..widths.len() {
            let layer = format!("{module}.mlp{i}");
            lin(
                pass,
                &layer,
                &s.act[cur],
                widths[i - 1],
                0,
                widths[i - 1],
                &s.act[1 - cur],
                rows,
                widths[i],
                Act::LRelu,
            );
            cur = 1 - cur;
        }
        cur
    };
    // A per-patch FC chain `{prefix}0, {prefix}1, ...` from `x0`: hidden layers (LReLU)
    // ping-pong through `pp`, the last hidden one into `keep` when given (the classifier's q);
    // the output layer (`act`) into `y`.
    #[allow(clippy::too_many_arguments)]
    let fc_chain = |pass: &mut wgpu::ComputePass,
                    prefix: &str,
                    x0: &wgpu::Buffer,
                    width0: usize,
                    hidden: &[usize],
                    keep: Option<&wgpu::Buffer>,
                    y: &wgpu::Buffer,
                    out: usize,
                    act: Act| {
        let (mut x, mut width) = (x0, width0);
        for (i, &o) in hidden.iter().enumerate() {
            let h = match keep {
                Some(q) if i + 1 == hidden.len() => q,
                _ => &s.pp[i % 2],
            };
            lin(
                pass,
                &format!("{prefix}{i}"),
                x,
                width,
                0,
                width,
                h,
                b,
                o,
                Act::LRelu,
            );
            x = h;
            width = o;
        }
        let last = format!("{prefix}{}", hidden.len());
        lin(pass, &last, x, width, 0, width, y, b, out, act);
    };
    // M_n.
    let fw = gc_stack(pass, "mn", &cfg.mn_gc, &s.f_mn);
    pool(pass, &s.f_mn, fw, &cfg.mn_gc);
    split(
        pass,
        "mn.mlp0",
        &s.f_mn,
        fw,
        &s.gpool,
        2 * cfg.mn_gc[2],
        &s.act[0],
        cfg.mn_mlp[0],
    );
    let cur = mlp_rest(pass, "mn", &cfg.mn_mlp);
    let last = *cfg.mn_mlp.last().unwrap();
    lin(
        pass,
        &format!("mn.mlp{}", cfg.mn_mlp.len()),
        &s.act[cur],
        last,
        0,
        last,
        &s.wn,
        rows,
        1,
        Act::Sigmoid,
    );

    // Classifier.
    let fw = gc_stack(pass, "cls", &cfg.cls_gc, &s.f_cls);
    pool(pass, &s.f_cls, fw, &cfg.cls_gc);
    fc_chain(
        pass,
        "cls.fc",
        &s.gpool,
        2 * cfg.cls_gc[2],
        &cfg.cls_fc,
        Some(&s.q),
        &s.logits,
        CATEGORIES,
        Act::Linear,
    );

    // M_g.
    let fw = gc_stack(pass, "mg", &cfg.mg_gc, &s.f_mg);
    split(
        pass,
        "mg.mlp0",
        &s.f_mg,
        fw,
        &s.q,
        cfg.q_width(),
        &s.act[0],
        cfg.mg_mlp[0],
    );
    let cur = mlp_rest(pass, "mg", &cfg.mg_mlp);
    let dg = cfg.d_g();
    k.dispatch_1d(
        d,
        pass,
        "similarity",
        &params4(b as u32, cfg.n as u32, dg as u32, 0),
        &[&s.act[cur], &c.row_off, &s.sim],
        b * cfg.n,
    );
    fc_chain(
        pass,
        "mg.fc",
        &s.sim,
        cfg.n,
        &cfg.sim_fc,
        None,
        &s.wg,
        cfg.n,
        Act::Sigmoid,
    );

    // Coefficients and filtering of the centre normals.
    k.dispatch_1d(
        d,
        pass,
        "filter",
        &params4(b as u32, cfg.n as u32, 0, 0),
        &[
            &s.wn,
            &s.wg,
            normal,
            &c.row_off,
            &c.row_face,
            &s.coeff,
            filtered,
        ],
        b,
    );
}

/// Uploads a batch's CPU-made features into `s.x8` (each row's 7 features plus a zero), for
/// testing the network against `cpu::forward` on identical inputs.
pub fn upload_features(queue: &wgpu::Queue, batch: &PatchBatch, s: &NetScratch) {
    let mut x = Vec::with_capacity(batch.total_valid() * 8);
    for p in 0..batch.len() {
        for j in 0..batch.valid[p] as usize {
            let o = (p * batch.n + j) * crate::patch::FEAT;
            x.extend_from_slice(&batch.feat[o..o + MN_IN]);
            x.push(0.0);
        }
    }
    debug_assert_eq!(GEO_IN + 1, MN_IN);
    queue.write_buffer(&s.x8, 0, bytemuck::cast_slice(&x));
}
