//! The FCL network on the GPU (spec §3) and the filtering step (§4), one chunk of patches at a
//! time: patch frames and features, GEMMs with fused bias/activation, GraphConv's neighbour max,
//! pooling, similarity, coefficients. CPU counterparts live in `crate::cpu` and `crate::patch`.

use super::kernels::{params4, Kernel, Kernels, Program};
use super::layout::ChunkLayout;
use super::ops::{gemm, Gemm, GraphMaxParams};
use super::scratch;
use super::weights::GpuWeights;
use crate::net::{Act, Architecture, Chain, Config, Dense, GcStack, CATEGORIES, GEO_IN, MN_IN};
use crate::patch::PatchBatch;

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
    pass: &mut Program,
    c: &ChunkLayout,
    f: &FaceInputs,
    s: &NetScratch,
) {
    k.dispatch_form(
        d,
        pass,
        Kernel::PatchFrame,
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
        c.patches,
    );
    k.dispatch_1d(
        d,
        pass,
        Kernel::PatchFeatures,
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

/// What recording the network for one chunk needs.
struct Recorder<'a> {
    k: &'a Kernels,
    d: &'a wgpu::Device,
    w: &'a GpuWeights,
    c: &'a ChunkLayout,
    s: &'a NetScratch,
    slope: f32,
}

impl Recorder<'_> {
    /// `y = act(x Wᵀ + b)` over `rows` rows of `x` (row stride `x_stride`).
    fn dense(
        &self,
        prog: &mut Program,
        l: &Dense,
        x: &wgpu::Buffer,
        y: &wgpu::Buffer,
        rows: usize,
    ) {
        let (wb, bb, kp) = self.w.get(&l.id.name());
        let g = Gemm {
            x,
            x_stride: l.input,
            x_off: 0,
            k: l.input,
            w: wb,
            w_stride: kp,
            w_off: 0,
            bias: Some(bb),
            u: None,
            y,
            y_stride: l.out,
            y_off: 0,
            out: l.out,
            rows,
            act: l.act,
            slope: self.slope,
        };
        gemm(self.k, self.d, prog, &g, &self.s.dummy);
    }

    /// The three GraphConvs of a stack, writing F = [h1, h2, h3] into `f`: one GEMM for both
    /// halves `[W_self; W_nb]`, then the neighbour max.
    fn gc_stack(&self, prog: &mut Program, st: &GcStack, f: &wgpu::Buffer) {
        let (fw, off) = (st.face_width(), st.offsets());
        let rows = self.c.rows;
        for (i, l) in st.layers.iter().enumerate() {
            let (wb, bb, kp) = self.w.get(&l.id.name());
            let (x, xs, xo) = if i == 0 {
                (&self.s.x8, 8, 0)
            } else {
                (f, fw, off[i - 1])
            };
            let g = Gemm {
                x,
                x_stride: xs,
                x_off: xo,
                k: kp,
                w: wb,
                w_stride: kp,
                w_off: 0,
                bias: Some(bb),
                u: None,
                y: &self.s.sn,
                y_stride: 2 * l.out,
                y_off: 0,
                out: 2 * l.out,
                rows,
                act: Act::Linear,
                slope: self.slope,
            };
            gemm(self.k, self.d, prog, &g, &self.s.dummy);
            let gp = GraphMaxParams::new(rows, l.out, fw, off[i], self.slope);
            let c = self.c;
            self.k.dispatch_1d(
                self.d,
                prog,
                Kernel::GraphMax,
                bytemuck::bytes_of(&gp),
                &[&self.s.sn, &c.row_patch, &c.row_adj, &c.row_off, f],
                rows * l.out,
            );
        }
    }

    /// Max and mean pooling of h3 (the last columns of F) into `gpool`.
    fn pool(&self, prog: &mut Program, st: &GcStack, f: &wgpu::Buffer) {
        let (b, w3, fw) = (self.c.patches, st.last_width(), st.face_width());
        self.k.dispatch_form(
            self.d,
            prog,
            Kernel::Pool,
            &params4(b as u32, w3 as u32, fw as u32, st.offsets()[2] as u32),
            &[f, &self.c.row_off, &self.s.gpool],
            b,
            b * w3,
        );
    }

    /// A per-row chain on `[F_j, z_p]`: the z half of the first layer once per patch into `u`,
    /// broadcast into the F half's GEMM; the rest ping-pong through `act`. Returns the buffer
    /// holding the chain's output, or writes the last layer into `last` when given.
    fn row_chain<'b>(
        &'b self,
        prog: &mut Program,
        ch: &Chain,
        f: &wgpu::Buffer,
        z: &wgpu::Buffer,
        last: Option<&'b wgpu::Buffer>,
    ) -> &'b wgpu::Buffer {
        let (s, c, first) = (self.s, self.c, &ch.layers[0]);
        let (wb, bb, kp) = self.w.get(&first.id.name());
        let (fw, zw, out) = (ch.split, ch.z_width(), first.out);
        let base = Gemm {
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
            rows: c.patches,
            act: Act::Linear,
            slope: self.slope,
        };
        gemm(self.k, self.d, prog, &base, &s.dummy);
        let rows = Gemm {
            x: f,
            x_stride: fw,
            k: fw,
            w_off: 0,
            bias: None,
            u: Some((&s.u, out, &c.row_patch)),
            y: &s.act[0],
            rows: c.rows,
            act: first.act,
            ..base
        };
        gemm(self.k, self.d, prog, &rows, &s.dummy);
        let mut cur = 0;
        let n = ch.layers.len();
        for (i, l) in ch.layers.iter().enumerate().skip(1) {
            let y = match last {
                Some(b) if i + 1 == n => b,
                _ => &s.act[1 - cur],
            };
            self.dense(prog, l, &s.act[cur], y, c.rows);
            cur = 1 - cur;
        }
        match last {
            Some(b) if n > 1 => b,
            _ => &s.act[cur],
        }
    }

    /// A per-patch chain from `x0`: hidden layers ping-pong through `pp`, except the one at
    /// `keep.0`, written into `keep.1` (the classifier's q); the last layer into `y`.
    fn patch_chain(
        &self,
        prog: &mut Program,
        ch: &Chain,
        x0: &wgpu::Buffer,
        keep: Option<(usize, &wgpu::Buffer)>,
        y: &wgpu::Buffer,
    ) {
        let mut x = x0;
        let n = ch.layers.len();
        for (i, l) in ch.layers.iter().enumerate() {
            let out = match keep {
                _ if i + 1 == n => y,
                Some((k, q)) if k == i => q,
                _ => &self.s.pp[i % 2],
            };
            self.dense(prog, l, x, out, self.c.patches);
            x = out;
        }
    }
}

/// Records the network on `s.x8` and the filtering of the chunk's centre normals into
/// `filtered`, walking `net::Architecture` like `cpu::forward` does.
#[allow(clippy::too_many_arguments)]
pub fn encode_network(
    k: &Kernels,
    d: &wgpu::Device,
    prog: &mut Program,
    a: &Architecture,
    w: &GpuWeights,
    c: &ChunkLayout,
    s: &NetScratch,
    normal: &wgpu::Buffer,
    filtered: &wgpu::Buffer,
) {
    let r = Recorder {
        k,
        d,
        w,
        c,
        s,
        slope: a.slope,
    };
    let (b, n) = (c.patches, a.n);
    // M_n.
    r.gc_stack(prog, &a.mn_gc, &s.f_mn);
    r.pool(prog, &a.mn_gc, &s.f_mn);
    r.row_chain(prog, &a.mn_mlp, &s.f_mn, &s.gpool, Some(&s.wn));
    // Classifier: q is its last hidden layer.
    r.gc_stack(prog, &a.cls_gc, &s.f_cls);
    r.pool(prog, &a.cls_gc, &s.f_cls);
    let q_layer = a.cls_fc.layers.len() - 2;
    r.patch_chain(prog, &a.cls_fc, &s.gpool, Some((q_layer, &s.q)), &s.logits);
    // M_g.
    r.gc_stack(prog, &a.mg_gc, &s.f_mg);
    let g = r.row_chain(prog, &a.mg_mlp, &s.f_mg, &s.q, None);
    k.dispatch_1d(
        d,
        prog,
        Kernel::Similarity,
        &params4(b as u32, n as u32, a.d_g() as u32, 0),
        &[g, &c.row_off, &s.sim],
        b * n,
    );
    r.patch_chain(prog, &a.sim_fc, &s.sim, None, &s.wg);
    // Coefficients and filtering of the centre normals.
    k.dispatch_form(
        d,
        prog,
        Kernel::Filter,
        &params4(b as u32, n as u32, 0, 0),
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
