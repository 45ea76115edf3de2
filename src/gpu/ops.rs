//! GPU ops of the network, each the port of a function in `cpu::ops` (the GEMM with fused
//! bias, per-patch addend and activation; GraphConv's neighbour-max parameters).

use super::kernels::{
    Kernel, Kernels, Program, GEMM_THREAD_OUTS, GEMM_THREAD_ROWS, GEMM_TILE, GEMM_TILE_K, GEMM_WG,
};
use crate::net::Act;

/// Parameter block of the GEMM kernels (`gemm_io.wgsl`).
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
    k_chunk: u32,
    split_stride: u32,
}

/// Parameter block of `graph_max.wgsl` (both entries) and `graph_max_backward.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GraphMaxParams {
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
#[derive(Clone, Copy)]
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

/// Records one GEMM, in the form [`Kernels::variant`] names.
pub fn gemm(k: &Kernels, d: &wgpu::Device, pass: &mut Program, g: &Gemm, dummy: &wgpu::Buffer) {
    record_gemm(k, d, pass, g, dummy, None);
}

/// Most partial products [`gemm_split_k`] makes (its scratch holds this many outputs).
pub const MAX_SPLITS: usize = 16;

/// How many column chunks a `rows × k × out` product is split into on the tiled kernels:
/// enough workgroups to fill a GPU (about 256) when the output alone gives few, each chunk
/// at least 256 columns; 1 (no split) on the other variants.
pub fn splits_for(k: &Kernels, rows: usize, kk: usize, out: usize) -> usize {
    if !k.variant.tiled_gemm() {
        return 1;
    }
    let tiles = rows.div_ceil(GEMM_TILE as usize) * out.div_ceil(GEMM_TILE as usize);
    (256usize.div_ceil(tiles))
        .min(kk.div_ceil(256))
        .clamp(1, MAX_SPLITS)
}

/// A GEMM without bias, addend or activation, its reduction split into `splits` chunks
/// (from [`splits_for`]; 1 = a plain [`gemm()`]): each chunk's partial product goes to
/// `partials` (at least `splits × rows × y_stride` floats), then `split_sum.wgsl` adds them
/// into `g.y` (`y_off` 0). The dW products of training, whose output is small and whose
/// reduction runs over the whole batch. The dispatches depend on `splits` and the output
/// size only, not on `g.k`, so a recorded step takes another batch's size by
/// `Program::update`; chunks past `g.k` are empty.
pub fn gemm_split_k(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    g: &Gemm,
    dummy: &wgpu::Buffer,
    partials: &wgpu::Buffer,
    splits: usize,
) {
    assert!(g.bias.is_none() && g.u.is_none() && g.act == Act::Linear && g.y_off == 0);
    assert!(splits <= MAX_SPLITS);
    if splits <= 1 || g.rows == 0 || !k.variant.tiled_gemm() {
        return gemm(k, d, pass, g, dummy);
    }
    let tk = GEMM_TILE_K as usize;
    let chunk = g.k.div_ceil(splits).div_ceil(tk).max(1) * tk;
    let n = g.rows * g.y_stride;
    let partial = Gemm { y: partials, ..*g };
    record_gemm(k, d, pass, &partial, dummy, Some((chunk, n, splits)));
    k.dispatch_1d(
        d,
        pass,
        Kernel::SplitSum,
        &super::kernels::params4(n as u32, splits as u32, n as u32, 0),
        &[partials, g.y],
        n,
    );
}

fn record_gemm(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    g: &Gemm,
    dummy: &wgpu::Buffer,
    split: Option<(usize, usize, usize)>,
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
        k_chunk: split.map_or(0, |s| s.0 as u32),
        split_stride: split.map_or(0, |s| s.1 as u32),
    };
    let (u, rp) = g.u.map_or((dummy, dummy), |u| (u.0, u.2));
    let (out, rows) = (g.out as u32, g.rows as u32);
    let (kernel, groups) = if k.variant.tiled_gemm() {
        (
            Kernel::GemmTiled,
            (
                out.div_ceil(GEMM_TILE),
                rows.div_ceil(GEMM_TILE),
                split.map_or(1, |s| s.2 as u32),
            ),
        )
    } else {
        (
            Kernel::Gemm,
            (
                out.div_ceil(GEMM_WG * GEMM_THREAD_OUTS),
                rows.div_ceil(GEMM_WG * GEMM_THREAD_ROWS),
                1,
            ),
        )
    };
    k.dispatch(
        d,
        pass,
        kernel,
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
