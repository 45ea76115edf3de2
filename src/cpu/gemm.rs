//! The CPU GEMMs every layer runs (the `gemm` crate, chosen per instruction set at run time)
//! and the bias-and-activation epilogue that follows them; the references of the GPU's
//! `gpu::ops` GEMMs.

use super::simd::simd_dispatch;
use crate::net::Act;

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
    if kdim == 0 {
        if !accumulate {
            for r in 0..rows {
                y[r * ys..r * ys + out].fill(0.0);
            }
        }
        return;
    }
    // SAFETY: the assert above keeps every strided write inside `y` (the reads are checked by
    // `gemm_xwt_raw`).
    unsafe {
        gemm_xwt_raw(
            y.as_mut_ptr(),
            ys,
            x,
            xs,
            w,
            ws,
            rows,
            kdim,
            out,
            accumulate,
        )
    }
}

/// `x · Wᵀ` as [`gemm_xwt`] into a fresh dense `[rows, out]` matrix, without zero-filling it
/// first (the product writes every element).
pub fn gemm_xwt_new(
    x: &[f32],
    xs: usize,
    w: &[f32],
    ws: usize,
    rows: usize,
    kdim: usize,
    out: usize,
) -> Vec<f32> {
    if rows == 0 || out == 0 || kdim == 0 {
        return vec![0.0; rows * out];
    }
    let mut y = Vec::with_capacity(rows * out);
    // SAFETY: the capacity holds rows × out floats, and a product that does not read its
    // destination writes every one of them before the length is set.
    unsafe {
        gemm_xwt_raw(y.as_mut_ptr(), out, x, xs, w, ws, rows, kdim, out, false);
        y.set_len(rows * out);
    }
    y
}

/// The `gemm` crate call behind [`gemm_xwt`] and [`gemm_xwt_new`] (`rows`, `out` and `kdim`
/// non-zero); checks that `x` and `w` hold the strided blocks it reads.
///
/// # Safety
/// `y` must be valid for writes (and reads when `accumulate`) of `(rows − 1) · ys + out`
/// floats.
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_xwt_raw(
    y: *mut f32,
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
    assert!(x.len() >= (rows - 1) * xs + kdim, "gemm: input too small");
    assert!(w.len() >= (out - 1) * ws + kdim, "gemm: weights too small");
    // Single-threaded: parallelism comes from running sub-batches side by side (see `forward`).
    let par = gemm::Parallelism::None;
    // SAFETY: the asserts keep the reads inside `x` and `w`; `y` is the caller's contract.
    unsafe {
        gemm::gemm(
            rows,
            out,
            kdim,
            y,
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

simd_dispatch! {
    /// `y[r, o] = act(y[r, o] + b[o])` over the `b.len()`-wide rows of `y`: the bias and
    /// activation of a layer in one pass.
    pub fn bias_act(y: &mut [f32], b: &[f32], act: Act, slope: f32) {
        for row in y.chunks_mut(b.len()) {
            for (v, &bo) in row.iter_mut().zip(b) {
                *v = act.apply(*v + bo, slope);
            }
        }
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
    // SAFETY: the assert above keeps every strided write (and read, when accumulating)
    // inside `dst`.
    unsafe {
        gemm_strided_raw(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            dst_rs,
            dst_cs,
            accumulate,
            (lhs, lhs_rs, lhs_cs),
            (rhs, rhs_rs, rhs_cs),
        )
    }
}

/// The `gemm` crate call behind [`gemm_strided`] and [`gemm_strided_new`] (`m`, `n`, `k`
/// non-zero); checks that `lhs` and `rhs` (each with its row and column strides) hold the
/// blocks it reads.
///
/// # Safety
/// `dst` must be valid for writes (and reads when `accumulate`) of every strided element
/// `i · dst_rs + j · dst_cs`, `i < m`, `j < n`.
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_strided_raw(
    m: usize,
    n: usize,
    k: usize,
    dst: *mut f32,
    dst_rs: usize,
    dst_cs: usize,
    accumulate: bool,
    (lhs, lhs_rs, lhs_cs): (&[f32], usize, usize),
    (rhs, rhs_rs, rhs_cs): (&[f32], usize, usize),
) {
    let last = |rs: usize, cs: usize, r: usize, c: usize| (r - 1) * rs + (c - 1) * cs;
    assert!(
        lhs.len() > last(lhs_rs, lhs_cs, m, k),
        "gemm: lhs too small"
    );
    assert!(
        rhs.len() > last(rhs_rs, rhs_cs, k, n),
        "gemm: rhs too small"
    );
    // SAFETY: the asserts keep the reads inside `lhs` and `rhs`; `dst` is the caller's
    // contract.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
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

/// `lhs · rhs` (strided as in [`gemm_strided`]) into a fresh dense `[m, n]` matrix, without
/// zero-filling it first (the product writes every element).
#[allow(clippy::too_many_arguments)]
pub fn gemm_strided_new(
    m: usize,
    n: usize,
    k: usize,
    lhs: &[f32],
    lhs_rs: usize,
    lhs_cs: usize,
    rhs: &[f32],
    rhs_rs: usize,
    rhs_cs: usize,
) -> Vec<f32> {
    if m == 0 || n == 0 || k == 0 {
        return vec![0.0; m * n];
    }
    let mut dst: Vec<f32> = Vec::with_capacity(m * n);
    // SAFETY: the capacity holds m × n floats, and a product that does not read its
    // destination writes every one of them before the length is set.
    unsafe {
        gemm_strided_raw(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            n,
            1,
            false,
            (lhs, lhs_rs, lhs_cs),
            (rhs, rhs_rs, rhs_cs),
        );
        dst.set_len(m * n);
    }
    dst
}
