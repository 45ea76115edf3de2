//! Training building blocks on the GPU, each the port of a CPU function in `crate::train`:
//! the backward of a Linear layer with its activation (dv, dW = dvᵀ·X, db, dX = dv·W, through
//! transposes and the forward GEMM kernel), GraphConv forward/backward, pooling, similarity,
//! losses, block copies and the Adam update. `gpu::trainer` composes them into a training step.

use super::kernels::{params4, Kernel, Kernels, Program};
use super::ops::{gemm, gemm_split_k, pad4, splits_for, Gemm, GraphMaxParams, MAX_SPLITS};
use super::scratch;
use crate::net::Act;

/// Parameter block of `transpose.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct TransposeParams {
    rows: u32,
    cols: u32,
    src_stride: u32,
    src_off: u32,
    dst_stride: u32,
    p0: u32,
    p1: u32,
    p2: u32,
}

/// A matrix inside a buffer: rows of `stride` floats, starting at column `off`.
#[derive(Clone, Copy)]
pub struct Strided<'a> {
    /// The buffer.
    pub buf: &'a wgpu::Buffer,
    /// Row stride in floats.
    pub stride: usize,
    /// First column.
    pub off: usize,
}

impl<'a> Strided<'a> {
    /// A compact `[rows, width]` matrix.
    pub fn dense(buf: &'a wgpu::Buffer, width: usize) -> Self {
        Self {
            buf,
            stride: width,
            off: 0,
        }
    }
}

/// Records `dst = srcᵀ` for a `[rows, cols]` block into `cols` rows of `dst_stride ≥ rows`
/// floats; the padding columns are written as zeros.
#[allow(clippy::too_many_arguments)]
pub fn transpose(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    src: Strided,
    rows: usize,
    cols: usize,
    dst: &wgpu::Buffer,
    dst_stride: usize,
) {
    debug_assert!(dst_stride >= rows);
    let p = TransposeParams {
        rows: rows as u32,
        cols: cols as u32,
        src_stride: src.stride as u32,
        src_off: src.off as u32,
        dst_stride: dst_stride as u32,
        p0: 0,
        p1: 0,
        p2: 0,
    };
    k.dispatch_1d(
        d,
        pass,
        Kernel::Transpose,
        bytemuck::bytes_of(&p),
        &[src.buf, dst],
        cols * dst_stride,
    );
}

/// Parameter block of `adam.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct AdamParams {
    n: u32,
    lr: f32,
    beta1: f32,
    beta2: f32,
    eps: f32,
    c1: f32,
    c2: f32,
    p0: u32,
}

/// Records one Adam update of `n` parameters (`step` counts from 1, as on the CPU).
#[allow(clippy::too_many_arguments)]
pub fn adam(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    g: &wgpu::Buffer,
    m: &wgpu::Buffer,
    v: &wgpu::Buffer,
    w: &wgpu::Buffer,
    n: usize,
    cfg: &crate::train::adam::AdamConfig,
    lr: f32,
    step: u64,
) {
    let t = step as i32;
    let p = AdamParams {
        n: n as u32,
        lr,
        beta1: cfg.beta1,
        beta2: cfg.beta2,
        eps: cfg.eps,
        c1: 1.0 - cfg.beta1.powi(t),
        c2: 1.0 - cfg.beta2.powi(t),
        p0: 0,
    };
    k.dispatch_1d(
        d,
        pass,
        Kernel::Adam,
        bytemuck::bytes_of(&p),
        &[g, m, v, w],
        n,
    );
}

/// Scratch for [`linear_backward`] on up to `rows` rows and `k`/`out` widths.
pub struct LinearBackwardScratch {
    dv: wgpu::Buffer,
    dv_t: wgpu::Buffer,
    x_t: wgpu::Buffer,
    w_t: wgpu::Buffer,
    dv_pad: wgpu::Buffer,
    /// Split-K partial products of dW (`MAX_SPLITS × out × k`).
    partials: wgpu::Buffer,
    /// The rows it was made for: dW's split count follows this capacity, not a batch's rows.
    rows: usize,
    dummy: wgpu::Buffer,
}

impl LinearBackwardScratch {
    /// Buffers for `rows × k → out` layers. The transposed buffers are zero-initialised, so
    /// their padding columns stay zero.
    pub fn new(d: &wgpu::Device, rows: usize, k: usize, out: usize) -> Self {
        let rp = pad4(rows);
        Self {
            dv: scratch(d, "dv", rows * out),
            dv_t: scratch(d, "dv_t", out * rp),
            x_t: scratch(d, "x_t", k * rp),
            w_t: scratch(d, "w_t", k * pad4(out)),
            dv_pad: scratch(d, "dv_pad", rp * pad4(out)),
            partials: scratch(d, "dW partials", MAX_SPLITS * out * k),
            rows,
            dummy: scratch(d, "dummy", 4),
        }
    }
}

/// Buffers of one Linear layer's backward.
pub struct LinearBackward<'a> {
    /// Layer input `[rows, k]` (strided).
    pub x: Strided<'a>,
    /// Pre-activation `[rows, out]`; for LReLU the output serves as well (same sign when
    /// the slope is positive), so the forward need not keep both.
    pub v: &'a wgpu::Buffer,
    /// Output `[rows, out]` (read by the sigmoid's derivative).
    pub y: &'a wgpu::Buffer,
    /// Upstream gradient `[rows, out]`.
    pub dy: &'a wgpu::Buffer,
    /// Weights `[out, k]`.
    pub w: &'a wgpu::Buffer,
    /// Receives dW `[out, k]` (overwritten).
    pub dw: &'a wgpu::Buffer,
    /// Receives db (overwritten, its first `bias_cols` entries).
    pub db: &'a wgpu::Buffer,
    /// Outputs that have a bias (`out`, or the W_self half of a stacked GraphConv).
    pub bias_cols: usize,
    /// Receives dX `[rows, k]` (overwritten), if wanted.
    pub dx: Option<&'a wgpu::Buffer>,
    /// Sizes.
    pub rows: usize,
    /// Input width (multiple of 4).
    pub k: usize,
    /// Outputs.
    pub out: usize,
    /// Activation of the forward.
    pub act: Act,
    /// Leaky-ReLU slope.
    pub slope: f32,
}

/// Records the backward of `y = act(x Wᵀ + b)`, the GPU port of `cpu::grad_ops::lin_bwd`.
pub fn linear_backward(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    l: &LinearBackward,
    s: &LinearBackwardScratch,
) {
    let (rows, kk, out) = (l.rows, l.k, l.out);
    let rp = pad4(rows);
    let op = pad4(out);
    let ab = [rows as u32 * out as u32, l.act as u32, l.slope.to_bits(), 0];
    k.dispatch_1d(
        d,
        pass,
        Kernel::ActBackward,
        bytemuck::cast_slice(&ab),
        &[l.dy, l.v, l.y, &s.dv],
        rows * out,
    );
    // One workgroup per column.
    let cols = l.bias_cols;
    k.dispatch_form(
        d,
        pass,
        Kernel::ColSum,
        &params4(rows as u32, cols as u32, out as u32, 0),
        &[&s.dv, l.db],
        cols,
        cols,
    );
    // dW = dvᵀ · X: both operands transposed so the reduction over rows is the GEMM's k.
    transpose(
        k,
        d,
        pass,
        Strided::dense(&s.dv, out),
        rows,
        out,
        &s.dv_t,
        rp,
    );
    transpose(k, d, pass, l.x, rows, kk, &s.x_t, rp);
    let g = Gemm {
        x: &s.dv_t,
        x_stride: rp,
        x_off: 0,
        k: rp,
        w: &s.x_t,
        w_stride: rp,
        w_off: 0,
        bias: None,
        u: None,
        y: l.dw,
        y_stride: kk,
        y_off: 0,
        out: kk,
        rows: out,
        act: Act::Linear,
        slope: l.slope,
    };
    // Output `out × k` is small, the reduction runs over every row: split it on GPUs.
    let splits = splits_for(k, out, pad4(s.rows), kk);
    gemm_split_k(k, d, pass, &g, &s.dummy, &s.partials, splits);
    let Some(dx) = l.dx else { return };
    // dX = dv · W = dv · (Wᵀ)ᵀ, with dv's columns padded to a multiple of 4.
    transpose(k, d, pass, Strided::dense(l.w, kk), out, kk, &s.w_t, op);
    transpose(
        k,
        d,
        pass,
        Strided::dense(&s.dv_t, rp),
        out,
        rp,
        &s.dv_pad,
        op,
    );
    let g = Gemm {
        x: &s.dv_pad,
        x_stride: op,
        x_off: 0,
        k: op,
        w: &s.w_t,
        w_stride: op,
        w_off: 0,
        bias: None,
        u: None,
        y: dx,
        y_stride: kk,
        y_off: 0,
        out: kk,
        rows,
        act: Act::Linear,
        slope: l.slope,
    };
    gemm(k, d, pass, &g, &s.dummy);
}

/// Stacked-row layout buffers a GraphConv needs (forward and backward).
pub struct GraphRows<'a> {
    /// Row → patch.
    pub row_patch: &'a wgpu::Buffer,
    /// Packed in-patch adjacency.
    pub row_adj: &'a wgpu::Buffer,
    /// Patch → first row.
    pub row_off: &'a wgpu::Buffer,
    /// Reverse adjacency offsets (see `network::reverse_adjacency`).
    pub rev_off: &'a wgpu::Buffer,
    /// Reverse adjacency items.
    pub rev: &'a wgpu::Buffer,
    /// Rows.
    pub rows: usize,
}

/// One GraphConv layer's buffers: stacked weights `[W_self; W_nb]` (`[2·out, kin]`) and bias
/// `[b; 0]`, what the forward keeps (pre-activation, arg-max rows), and scratch.
pub struct GraphConvBuffers<'a> {
    /// Input features `[rows, kin]`.
    pub x: Strided<'a>,
    /// Input width (multiple of 4).
    pub kin: usize,
    /// Stacked weights.
    pub w2: &'a wgpu::Buffer,
    /// Stacked bias.
    pub b2: &'a wgpu::Buffer,
    /// Outputs.
    pub out: usize,
    /// Output h (forward) or its gradient dh (backward), `[rows, out]`.
    pub h: Strided<'a>,
    /// Pre-activation `[rows, out]`.
    pub pre: &'a wgpu::Buffer,
    /// Arg-max rows `[rows, out]`.
    pub arg: &'a wgpu::Buffer,
    /// Scratch `[rows, 2·out]`: the GEMM output (forward) or `[dv | dn]` (backward).
    pub sn: &'a wgpu::Buffer,
    /// Leaky-ReLU slope.
    pub slope: f32,
}

/// Records a GraphConv forward that keeps what its backward needs: `sn = x · [W_self; W_nb]ᵀ + b`,
/// then `h`, the pre-activation and the arg-max rows (GPU port of `cpu::grad_ops::gc_fwd`).
pub fn graph_conv_forward(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    g: &GraphRows,
    l: &GraphConvBuffers,
    dummy: &wgpu::Buffer,
) {
    let out = l.out;
    let gm = Gemm {
        x: l.x.buf,
        x_stride: l.x.stride,
        x_off: l.x.off,
        k: l.kin,
        w: l.w2,
        w_stride: l.kin,
        w_off: 0,
        bias: Some(l.b2),
        u: None,
        y: l.sn,
        y_stride: 2 * out,
        y_off: 0,
        out: 2 * out,
        rows: g.rows,
        act: Act::Linear,
        slope: l.slope,
    };
    gemm(k, d, pass, &gm, dummy);
    let p = GraphMaxParams::new(g.rows, out, l.h.stride, l.h.off, l.slope);
    k.dispatch_1d(
        d,
        pass,
        Kernel::GraphMaxTrain,
        bytemuck::bytes_of(&p),
        &[
            l.sn,
            g.row_patch,
            g.row_adj,
            g.row_off,
            l.h.buf,
            l.pre,
            l.arg,
        ],
        g.rows * out,
    );
}

/// Records a GraphConv backward from `l.h` (= dh): `[dv | dn]` by the reverse-adjacency
/// gather, then d[W_self; W_nb], d[b; ·] (the W_self half only) and, if `dx` is given, dX by
/// the Linear backward's products (GPU port of `gc_bwd`).
#[allow(clippy::too_many_arguments)]
pub fn graph_conv_backward(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    g: &GraphRows,
    l: &GraphConvBuffers,
    dw2: &wgpu::Buffer,
    db2: &wgpu::Buffer,
    dx: Option<&wgpu::Buffer>,
    s: &LinearBackwardScratch,
) {
    let out = l.out;
    let p = GraphMaxParams::new(g.rows, out, l.h.stride, l.h.off, l.slope);
    k.dispatch_1d(
        d,
        pass,
        Kernel::GraphMaxBackward,
        bytemuck::bytes_of(&p),
        &[l.h.buf, l.pre, l.arg, g.rev_off, g.rev, l.sn],
        g.rows * out,
    );
    let lb = LinearBackward {
        x: l.x,
        v: l.sn,
        y: l.sn,
        dy: l.sn,
        w: l.w2,
        dw: dw2,
        db: db2,
        bias_cols: out,
        dx,
        rows: g.rows,
        k: l.kin,
        out: 2 * out,
        act: Act::Linear,
        slope: l.slope,
    };
    linear_backward(k, d, pass, &lb, s);
}

/// Parameter block of `copy_block.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CopyParams {
    rows: u32,
    cols: u32,
    src_stride: u32,
    src_off: u32,
    dst_stride: u32,
    dst_off: u32,
    accumulate: u32,
    broadcast: u32,
}

/// Records `dst (+)= src` for a `[rows, cols]` block; with `row_patch`, source row = the
/// row's patch (broadcasting per-patch values onto rows).
#[allow(clippy::too_many_arguments)]
pub fn copy_block(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    src: Strided,
    dst: Strided,
    rows: usize,
    cols: usize,
    accumulate: bool,
    row_patch: Option<&wgpu::Buffer>,
) {
    let p = CopyParams {
        rows: rows as u32,
        cols: cols as u32,
        src_stride: src.stride as u32,
        src_off: src.off as u32,
        dst_stride: dst.stride as u32,
        dst_off: dst.off as u32,
        accumulate: accumulate as u32,
        broadcast: row_patch.is_some() as u32,
    };
    // Without a broadcast the map binding is unused; any buffer will do.
    let map = row_patch.unwrap_or(src.buf);
    k.dispatch_1d(
        d,
        pass,
        Kernel::CopyBlock,
        bytemuck::bytes_of(&p),
        &[src.buf, map, dst.buf],
        rows * cols,
    );
}

/// Records masked pooling that keeps the arg-max rows (`[B, 2w]` and `[B, w]`), the GPU port
/// of `cpu::grad_ops::pool_fwd`; `h` rows at `h_stride`/`h_off`.
#[allow(clippy::too_many_arguments)]
pub fn pool_forward(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    h: &wgpu::Buffer,
    h_stride: usize,
    h_off: usize,
    width: usize,
    row_off: &wgpu::Buffer,
    patches: usize,
    g: &wgpu::Buffer,
    arg: &wgpu::Buffer,
) {
    k.dispatch_form(
        d,
        pass,
        Kernel::PoolTrain,
        &params4(patches as u32, width as u32, h_stride as u32, h_off as u32),
        &[h, row_off, g, arg],
        patches,
        patches * width,
    );
}

/// Records the pooling backward into `dh` (accumulating), port of `pool_bwd`.
#[allow(clippy::too_many_arguments)]
pub fn pool_backward(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    dg: &wgpu::Buffer,
    arg: &wgpu::Buffer,
    width: usize,
    row_patch: &wgpu::Buffer,
    row_off: &wgpu::Buffer,
    rows: usize,
    dh: &wgpu::Buffer,
    h_stride: usize,
    h_off: usize,
) {
    k.dispatch_1d(
        d,
        pass,
        Kernel::PoolBackward,
        &params4(rows as u32, width as u32, h_stride as u32, h_off as u32),
        &[dg, arg, row_patch, row_off, dh],
        rows * width,
    );
}

/// Records per-patch sums of row vectors (`[B, width]`), the split layer's per-patch reduction.
#[allow(clippy::too_many_arguments)]
pub fn patch_sum(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    x: Strided,
    width: usize,
    row_off: &wgpu::Buffer,
    patches: usize,
    out: &wgpu::Buffer,
) {
    k.dispatch_form(
        d,
        pass,
        Kernel::PatchSum,
        &params4(patches as u32, width as u32, x.stride as u32, x.off as u32),
        &[x.buf, row_off, out],
        patches,
        patches * width,
    );
}

/// Records the similarity backward (`dG` for every row), port of `sim_bwd`.
#[allow(clippy::too_many_arguments)]
pub fn similarity_backward(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    ds: &wgpu::Buffer,
    g: &wgpu::Buffer,
    n: usize,
    dg_width: usize,
    row_patch: &wgpu::Buffer,
    row_off: &wgpu::Buffer,
    rows: usize,
    dg: &wgpu::Buffer,
) {
    k.dispatch_1d(
        d,
        pass,
        Kernel::SimilarityBackward,
        &params4(rows as u32, n as u32, dg_width as u32, 0),
        &[ds, g, row_patch, row_off, dg],
        rows * dg_width,
    );
}

/// Parameter block of `loss_grads.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LossParams {
    /// Patches in the batch.
    pub patches: u32,
    /// Slots N.
    pub n: u32,
    /// Weight of L_Mn in the stage loss.
    pub w_mn: f32,
    /// Weight of L_cls.
    pub w_cls: f32,
    /// Weight of L_normal.
    pub w_norm: f32,
    /// 1 / batch size.
    pub inv_b: f32,
    /// Padding.
    pub p0: u32,
    /// Padding.
    pub p1: u32,
}

/// Records the per-patch losses and output gradients (see `loss_grads.wgsl` for the packing).
#[allow(clippy::too_many_arguments)]
pub fn loss_grads(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    p: &LossParams,
    wn: &wgpu::Buffer,
    wg: &wgpu::Buffer,
    logits: &wgpu::Buffer,
    row_targets: &wgpu::Buffer,
    patch_targets: &wgpu::Buffer,
    row_off: &wgpu::Buffer,
    dwn: &wgpu::Buffer,
    patch_out: &wgpu::Buffer,
) {
    k.dispatch_1d(
        d,
        pass,
        Kernel::LossGrads,
        bytemuck::bytes_of(p),
        &[
            wn,
            wg,
            logits,
            row_targets,
            patch_targets,
            row_off,
            dwn,
            patch_out,
        ],
        p.patches as usize,
    );
}
