//! The matrix products of the kernels, `dst [+]= a·b` on strided views:
//! f32 on gemm (its one call, [`gemm_raw`], is with the bf16 kernels the only
//! `unsafe` of the crate), or bf16 products ([`super::bf16`]: AMX tiles or AVX512-BF16) when the calling
//! thread's scope says so ([`super::with_precision`]).
#![allow(unsafe_code)]

use crate::bf16;
use crate::precision::{precision, Precision};
use rayon::prelude::*;

/// Multiply-adds from which a product is worth splitting over threads.
const PARALLEL_MACS: usize = 1 << 23;

/// A strided view of a matrix: element (i, j) is `data[i·rs + j·cs]`.
#[derive(Clone, Copy)]
pub struct Mat<'a> {
    data: &'a [f32],
    rs: usize,
    cs: usize,
}

impl<'a> Mat<'a> {
    /// A row-major matrix with `cols` columns.
    pub fn rows(data: &'a [f32], cols: usize) -> Self {
        Self { data, rs: cols, cs: 1 }
    }

    /// The transpose of a row-major matrix with `cols` columns.
    pub fn transposed(data: &'a [f32], cols: usize) -> Self {
        Self { data, rs: 1, cs: cols }
    }

    /// The view starting `k` steps along its columns (`along_cols`) or rows.
    fn skip(self, k: usize, along_cols: bool) -> Self {
        let off = k * if along_cols { self.cs } else { self.rs };
        Self { data: &self.data[off.min(self.data.len())..], ..self }
    }

    pub(super) fn strided(self) -> bf16::Strided<'a> {
        bf16::Strided { data: self.data, rs: self.rs, cs: self.cs }
    }

    fn fits(&self, rows: usize, cols: usize) -> bool {
        rows == 0 || cols == 0 || (rows - 1) * self.rs + (cols - 1) * self.cs < self.data.len()
    }
}

/// Depth of one slice of a long product (weight gradients sum over every row).
const K_SLICE: usize = 2048;

/// `dst (m×n, row-major) = a (m×k) · b (k×n)`, or `dst += a·b` when `accumulate`.
///
/// A product much deeper than wide (a weight gradient, summed over
/// thousands of rows) is split into fixed slices of depth `K_SLICE`, run in
/// parallel and added in order: gemm alone parallelises only over the
/// output, which is small here.
pub fn matmul(dst: &mut [f32], (m, n, k): (usize, usize, usize), a: Mat<'_>, b: Mat<'_>, accumulate: bool) {
    assert!(dst.len() >= m * n && a.fits(m, k) && b.fits(k, n), "matmul: operand too small");
    if precision() == Precision::Bf16 {
        return bf16::matmul(dst, (m, n, k), a.strided(), b.strided(), accumulate);
    }
    if k >= 2 * K_SLICE && k >= 8 * m.max(n) {
        let partials: Vec<Vec<f32>> = (0..k.div_ceil(K_SLICE))
            .into_par_iter()
            .map(|s| {
                let (k0, depth) = (s * K_SLICE, K_SLICE.min(k - s * K_SLICE));
                let mut p = vec![0.0; m * n];
                gemm_call(&mut p, (m, n, depth), a.skip(k0, true), b.skip(k0, false), false, false);
                p
            })
            .collect();
        let dst = &mut dst[..m * n];
        if !accumulate {
            dst.fill(0.0);
        }
        for p in partials {
            dst.iter_mut().zip(&p).for_each(|(d, v)| *d += v);
        }
        return;
    }
    gemm_call(dst, (m, n, k), a, b, accumulate, m * n * k >= PARALLEL_MACS);
}

/// `dst[..m·n] = a·b`. A `dst` already long enough is overwritten in place;
/// a shorter one is regrown without first being zeroed (gemm and the tiles
/// write every element), which saves a pass over memory per fresh output.
pub fn matmul_into(dst: &mut Vec<f32>, (m, n, k): (usize, usize, usize), a: Mat<'_>, b: Mat<'_>) {
    let len = m * n;
    let sliced = k >= 2 * K_SLICE && k >= 8 * m.max(n);
    if precision() == Precision::Bf16 && dst.len() < len {
        assert!(a.fits(m, k) && b.fits(k, n), "matmul: operand too small");
        dst.clear();
        dst.reserve(len);
        bf16::matmul_uninit(&mut dst.spare_capacity_mut()[..len], (m, n, k), a.strided(), b.strided());
        // SAFETY: `matmul_uninit` wrote every one of the `len` values.
        unsafe { dst.set_len(len) };
        return;
    }
    if dst.len() >= len || k == 0 || sliced || precision() == Precision::Bf16 {
        if dst.len() < len {
            dst.resize(len, 0.0);
        }
        matmul(&mut dst[..len], (m, n, k), a, b, false);
        return;
    }
    assert!(a.fits(m, k) && b.fits(k, n), "matmul: operand too small");
    dst.clear();
    dst.reserve(len);
    let out = dst.spare_capacity_mut()[..len].as_mut_ptr().cast::<f32>();
    // SAFETY: `out` is valid for writes of m·n elements. Without
    // `accumulate` gemm never reads the destination (it takes alpha as 0 and
    // every path tests alpha before reading) and, with k > 0, writes every
    // element, so all `len` elements are initialised before `set_len`.
    unsafe {
        gemm_raw(out, (m, n, k), a, b, false, len * k >= PARALLEL_MACS);
        dst.set_len(len);
    }
}

fn gemm_call(
    dst: &mut [f32],
    (m, n, k): (usize, usize, usize),
    a: Mat<'_>,
    b: Mat<'_>,
    accumulate: bool,
    parallel: bool,
) {
    assert!(dst.len() >= m * n, "matmul: destination too small");
    assert!(a.fits(m, k) && b.fits(k, n), "matmul: operand too small");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return;
    }
    // SAFETY: `dst` is an exclusive borrow of at least m·n initialised elements.
    unsafe { gemm_raw(dst.as_mut_ptr(), (m, n, k), a, b, accumulate, parallel) }
}

/// The one call into gemm: `dst (m×n, row-major) [+]= a·b`.
///
/// # Safety
/// `dst` must be valid for writes of m·n elements (and initialised, when
/// `accumulate`) and alias neither operand; `a` and `b` must fit `m × k`
/// and `k × n` (then every element gemm reads is in bounds).
unsafe fn gemm_raw(
    dst: *mut f32,
    (m, n, k): (usize, usize, usize),
    a: Mat<'_>,
    b: Mat<'_>,
    accumulate: bool,
    parallel: bool,
) {
    debug_assert!(a.fits(m, k) && b.fits(k, n));
    let parallelism = if parallel { gemm::Parallelism::Rayon(0) } else { gemm::Parallelism::None };
    // SAFETY: the caller's contract; gemm reads a[i·rs + j·cs] for i < m,
    // j < k (and b likewise for k × n) and writes dst[i·n + j] for i < m, j < n.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            n as isize,
            accumulate,
            a.data.as_ptr(),
            a.cs as isize,
            a.rs as isize,
            b.data.as_ptr(),
            b.cs as isize,
            b.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        )
    }
}
