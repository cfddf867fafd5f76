//! CPU kernels behind the fused operations of the `learning` crate's
//! network (its `ops` and `infer` modules): matrix
//! products on the `gemm` crate (runtime-dispatched AVX2 / AVX-512
//! micro-kernels, split over rayon's threads when the product is large) and
//! single-pass element-wise work, split over *fixed* row chunks so that
//! results never depend on the number of threads.
//!
//! Products run in the [`Precision`] of the calling thread's scope
//! ([`with_precision`]): f32 on gemm, or bf16 inputs with f32 accumulation
//! on AMX tiles or AVX512-BF16 dot products (`bf16.rs`). Everything else is f32 whatever the precision.
//! This crate holds the workspace's only `unsafe` (the products' and the
//! tiles'), every block with its SAFETY comment.
//!
//! A dense layer `y = leaky(x·Wᵀ + b)`, checked by hand (slope 0.2):
//!
//! ```
//! use kernels::{dense, DenseInput, WeightView};
//! // Two rows of 2 inputs; 2 outputs: W = [[1, 0], [1, -1]], b = [0, -1].
//! let (x, w, b) = ([1.0f32, 2.0, 3.0, 1.0], [1.0f32, 0.0, 1.0, -1.0], [0.0f32, -1.0]);
//! let mut y = Vec::new();
//! dense(&mut y, 2, &[DenseInput { x: &x, w: WeightView::plain(&w), cols: 2 }], &b, Some(0.2), None);
//! // Row 1: [1, 1 − 2 − 1 = −2 → −0.4]; row 2: [3, 3 − 1 − 1 = 1].
//! assert_eq!(&y[..4], &[1.0, -0.4, 3.0, 1.0]);
//! ```

mod bf16;
mod precision;
mod products;
mod scratch;

pub use precision::{bf16_unit, precision, vector_isa, with_precision, Precision, PrecisionUnavailable};
pub use products::{matmul, matmul_into, Mat};
pub use scratch::scratch;

use multiversion::multiversion;
use rayon::prelude::*;

/// Elements from which element-wise work is split over threads.
const PARALLEL_ELEMENTS: usize = 1 << 18;
/// Rows per chunk of element-wise work and of column sums (fixed, for determinism).
const CHUNK_ROWS: usize = 128;
/// Elements per chunk of work that has no rows.
const ELEMENT_CHUNK: usize = 1 << 14;

/// Runs `f` on chunks of `CHUNK_ROWS` rows of `y` (`cols` wide) and the
/// matching chunks of `z`, in parallel when large.
fn zip_row_chunks<B: Send>(y: &mut [f32], z: &mut [B], cols: usize, f: impl Fn(&mut [f32], &mut [B]) + Sync) {
    let c = CHUNK_ROWS * cols.max(1);
    if y.len() >= PARALLEL_ELEMENTS {
        y.par_chunks_mut(c).zip(z.par_chunks_mut(c)).for_each(|(a, b)| f(a, b));
    } else {
        y.chunks_mut(c).zip(z.chunks_mut(c)).for_each(|(a, b)| f(a, b));
    }
}

#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma"))]
fn add_bias(y: &mut [f32], bias: &[f32], slope: Option<f32>) {
    for row in y.chunks_exact_mut(bias.len()) {
        match slope {
            Some(slope) => row.iter_mut().zip(bias).for_each(|(v, b)| {
                let z = *v + *b;
                *v = if z > 0.0 { z } else { z * slope };
            }),
            None => row.iter_mut().zip(bias).for_each(|(v, b)| *v += *b),
        }
    }
}

#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma"))]
fn sign_mask(y: &[f32], positive: &mut [u8]) {
    positive.iter_mut().zip(y).for_each(|(p, y)| *p = (*y > 0.0) as u8);
}

#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma"))]
fn scale_negative(g: &mut [f32], positive: &[u8], slope: f32) {
    g.iter_mut().zip(positive).for_each(|(g, &p)| *g = if p != 0 { *g } else { *g * slope });
}

/// Adds `bias` to every row of `y`, then applies the leaky ReLU of slope
/// `slope` when given. With `positive`, records which outputs are above 0
/// (where the activation's derivative is 1, for the backward pass).
pub fn bias_activation(y: &mut [f32], bias: &[f32], slope: Option<f32>, positive: Option<&mut [u8]>) {
    let cols = bias.len();
    match positive {
        Some(p) => zip_row_chunks(y, &mut p[..], cols, |y, p| {
            add_bias(y, bias, slope);
            sign_mask(y, p);
        }),
        None => zip_row_chunks(y, &mut vec![(); y.len()], cols, |y, _| add_bias(y, bias, slope)),
    }
}

/// Turns the gradient of a leaky ReLU's output into that of its input, in place.
pub fn leaky_backward(g: &mut [f32], slope: f32, positive: &[u8]) {
    if g.len() >= PARALLEL_ELEMENTS {
        g.par_chunks_mut(ELEMENT_CHUNK)
            .zip(positive.par_chunks(ELEMENT_CHUNK))
            .for_each(|(g, p)| scale_negative(g, p, slope));
    } else {
        scale_negative(g, positive, slope);
    }
}

#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma"))]
fn add_rows(acc: &mut [f32], rows: &[f32], keep: Option<&[bool]>) {
    for (r, row) in rows.chunks_exact(acc.len()).enumerate() {
        if keep.is_none_or(|k| k[r]) {
            acc.iter_mut().zip(row).for_each(|(s, v)| *s += *v);
        }
    }
}

/// `dst[j] += Σ_rows src[r·cols + j]` over the rows with `keep[r]` (all when
/// `None`), summed chunk by chunk in a fixed order.
pub fn add_column_sums(dst: &mut [f32], src: &[f32], keep: Option<&[bool]>) {
    let cols = dst.len();
    let chunk = CHUNK_ROWS * cols;
    let partial = |(c, rows): (usize, &[f32])| {
        let mut s = vec![0.0f32; cols];
        add_rows(&mut s, rows, keep.map(|k| &k[c * CHUNK_ROWS..(c * CHUNK_ROWS + rows.len() / cols)]));
        s
    };
    let partials: Vec<Vec<f32>> = if src.len() >= PARALLEL_ELEMENTS {
        src.par_chunks(chunk).enumerate().map(partial).collect()
    } else {
        src.chunks(chunk).enumerate().map(partial).collect()
    };
    for p in partials {
        dst.iter_mut().zip(&p).for_each(|(d, v)| *d += v);
    }
}

#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma"))]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    // Eight independent sums: the compiler keeps them in SIMD registers.
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `y += a·x`.
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma"))]
fn axpy(y: &mut [f32], a: f32, x: &[f32]) {
    y.iter_mut().zip(x).for_each(|(y, x)| *y += a * x);
}

/// Splits `buf` (`width` values per row) into the row ranges of `offsets`.
fn segments_mut<'a>(mut buf: &'a mut [f32], offsets: &[u32], width: usize) -> Vec<&'a mut [f32]> {
    let mut out = Vec::with_capacity(offsets.len().saturating_sub(1));
    for w in offsets.windows(2) {
        let (seg, rest) = buf.split_at_mut((w[1] - w[0]) as usize * width);
        out.push(seg);
        buf = rest;
    }
    out
}

/// Runs `f(i, segment i of buf, row i of rows)` in order, without allocating.
fn for_segments(
    mut buf: &mut [f32],
    offsets: &[u32],
    width: usize,
    rows: &mut [f32],
    cols: usize,
    mut f: impl FnMut(usize, &mut [f32], &mut [f32]),
) {
    for (i, (w, row)) in offsets.windows(2).zip(rows.chunks_mut(cols)).enumerate() {
        let (seg, rest) = buf.split_at_mut((w[1] - w[0]) as usize * width);
        f(i, seg, row);
        buf = rest;
    }
}

/// Shapes of one attention pooling: ownship `i` attends over rows
/// `offsets[i]..offsets[i + 1]` of `h`, rows `d` wide.
#[derive(Clone, Copy)]
pub struct Segments<'a> {
    /// Row offsets, one per ownship plus one (the last is the row count).
    pub offsets: &'a [u32],
    /// Row width.
    pub d: usize,
    /// The factor on the scores (`1/√d` in the scaled form).
    pub scale: f32,
}

/// Softmax attention with one query row per ownship: `w` (one weight per
/// row of `h`) and `pooled_i = Σ_j w_j h_j` (0 for an ownship with no row).
pub fn attend(s: Segments<'_>, query: &[f32], h: &[f32], w: &mut [f32], pooled: &mut [f32]) {
    let one = |i: usize, w: &mut [f32], out: &mut [f32]| {
        let (a, d) = (s.offsets[i] as usize, s.d);
        let q = &query[i * d..(i + 1) * d];
        let mut max = f32::NEG_INFINITY;
        for (j, wj) in w.iter_mut().enumerate() {
            *wj = s.scale * dot(q, &h[(a + j) * d..(a + j + 1) * d]);
            max = max.max(*wj);
        }
        let mut sum = 0.0;
        for wj in w.iter_mut() {
            *wj = (*wj - max).exp();
            sum += *wj;
        }
        out.fill(0.0);
        for (j, wj) in w.iter_mut().enumerate() {
            *wj /= sum;
            axpy(out, *wj, &h[(a + j) * d..(a + j + 1) * d]);
        }
    };
    if h.len() >= PARALLEL_ELEMENTS {
        let ws = segments_mut(w, s.offsets, 1);
        pooled.par_chunks_mut(s.d).zip(ws).enumerate().for_each(|(i, (out, w))| one(i, w, out));
    } else {
        for_segments(w, s.offsets, 1, pooled, s.d, one);
    }
}

/// The backward pass of [`attend`]: given the gradient of `pooled`, writes
/// that of `query` and adds that of `h` to `dh`.
pub fn attend_backward(
    s: Segments<'_>,
    (query, h, w): (&[f32], &[f32], &[f32]),
    g_pooled: &[f32],
    d_query: &mut [f32],
    dh: &mut [f32],
) {
    let one = |i: usize, dq: &mut [f32], dh: &mut [f32]| {
        let (a, d) = (s.offsets[i] as usize, s.d);
        let (q, g) = (&query[i * d..(i + 1) * d], &g_pooled[i * d..(i + 1) * d]);
        let n = dh.len() / d;
        let row = |j: usize| &h[(a + j) * d..(a + j + 1) * d];
        // dL/dw_j = g·h_j; through the softmax, dL/ds_j = w_j (g·h_j − Σ_l w_l g·h_l).
        let mean: f32 = (0..n).map(|j| w[a + j] * dot(g, row(j))).sum();
        dq.fill(0.0);
        for j in 0..n {
            let wj = w[a + j];
            let ds = wj * (dot(g, row(j)) - mean) * s.scale;
            let dhj = &mut dh[j * d..(j + 1) * d];
            axpy(dq, ds, row(j));
            axpy(dhj, wj, g);
            axpy(dhj, ds, q);
        }
    };
    if h.len() >= PARALLEL_ELEMENTS {
        let dhs = segments_mut(dh, s.offsets, s.d);
        d_query.par_chunks_mut(s.d).zip(dhs).enumerate().for_each(|(i, (dq, dh))| one(i, dq, dh));
    } else {
        for_segments(dh, s.offsets, s.d, d_query, s.d, |i, dh, dq| one(i, dq, dh));
    }
}

/// One input of a dense layer: `x` (rows × `cols`, row-major) and the
/// weight that maps it.
#[derive(Clone, Copy)]
pub struct DenseInput<'a> {
    /// The input rows.
    pub x: &'a [f32],
    /// The weight that maps them.
    pub w: WeightView<'a>,
    /// The input width.
    pub cols: usize,
}

/// A weight `w` (outputs × inputs, row-major) as products read it, with its
/// [`FrozenWeight`] forms when the caller keeps them.
#[derive(Clone, Copy)]
pub struct WeightView<'a> {
    /// The weight, outputs × inputs.
    pub w: &'a [f32],
    /// Its transpose and bf16 panels, for a weight that does not change.
    pub frozen: Option<&'a FrozenWeight>,
}

impl<'a> WeightView<'a> {
    /// A weight without prepared forms (one that changes between products).
    pub fn plain(w: &'a [f32]) -> Self {
        Self { w, frozen: None }
    }

    /// `wᵀ` (`cols` × outputs) as the right operand of `x·wᵀ` over `rows`
    /// rows. gemm packs a transposed operand at every call, which for the
    /// few rows of a rollout step is most of the product, but reads a
    /// row-major one in place: the frozen transpose is used wherever gemm
    /// would take its packing kernels anyway. Its products of at most
    /// 16 × 16 outputs and of one row take dot-product kernels instead,
    /// whose order of summation depends on the layout, so those keep `w`
    /// and results are bit-identical with or without the frozen form
    /// (tested below).
    pub fn right(&self, rows: usize, cols: usize) -> Mat<'a> {
        let outputs = self.w.len() / cols.max(1);
        match self.frozen {
            Some(f) if rows >= 2 && rows * outputs > 16 * 16 => Mat::rows(&f.wt, outputs),
            _ => Mat::transposed(self.w, cols),
        }
    }

    /// `wᵀ` packed for the bf16 tiles, when frozen in bf16.
    fn packed(&self) -> Option<&'a PackedWeight> {
        self.frozen.and_then(|f| f.packed.as_ref())
    }
}

/// A weight frozen for many products (inference between two updates),
/// prepared once: `wᵀ` row-major, and packed for the bf16 tiles when run in
/// bf16 (packing is most of a small product).
#[derive(Debug, Clone)]
pub struct FrozenWeight {
    wt: Vec<f32>,
    packed: Option<PackedWeight>,
}

impl FrozenWeight {
    /// The f32 forms of `w` (outputs × `cols`, row-major).
    pub fn of(w: &[f32], cols: usize) -> Self {
        let outputs = w.len() / cols.max(1);
        let wt = (0..cols * outputs).map(|i| w[(i % outputs) * cols + i / outputs]).collect();
        Self { wt, packed: None }
    }

    /// Packs the bf16 panels of `w` (the weight this was made of) for
    /// products in `precision`, or drops them; the transpose stays.
    pub fn set_precision(&mut self, w: &[f32], cols: usize, precision: Precision) {
        let outputs = w.len() / cols.max(1);
        self.packed = (precision == Precision::Bf16)
            .then(|| bf16::Panels::of(bf16::Strided { data: w, rs: 1, cs: cols }, (cols, outputs)));
    }
}

/// A weight's transpose packed for the bf16 tiles.
pub type PackedWeight = bf16::Panels;

/// `y = act(Σ x·wᵀ + bias)` over `rows` rows, `bias.len()` outputs each
/// (leaky ReLU of slope `slope`, or none), recording the activation's
/// derivative in `positive` when given.
pub fn dense(
    y: &mut Vec<f32>,
    rows: usize,
    inputs: &[DenseInput<'_>],
    bias: &[f32],
    slope: Option<f32>,
    positive: Option<&mut [u8]>,
) {
    let out = bias.len();
    fn view<'a>(i: &DenseInput<'a>, rows: usize) -> (Mat<'a>, Mat<'a>) {
        (Mat::rows(i.x, i.cols), i.w.right(rows, i.cols))
    }
    let (first, rest) = inputs.split_first().expect("a dense layer has an input");
    let bf16 = precision() == Precision::Bf16;
    let (x, w) = view(first, rows);
    match first.w.packed().filter(|_| bf16) {
        Some(p) => bf16::matmul_panels(scratch(y, rows * out), rows, x.strided(), p, false),
        None => matmul_into(y, (rows, out, first.cols), x, w),
    }
    let y = &mut y[..rows * out];
    for i in rest {
        let (x, w) = view(i, rows);
        match i.w.packed().filter(|_| bf16) {
            Some(p) => bf16::matmul_panels(y, rows, x.strided(), p, true),
            None => matmul(y, (rows, out, i.cols), x, w, true),
        }
    }
    bias_activation(y, bias, slope, positive);
}

/// The weights of an attention pooling (row-major, `d × d` and `d`).
#[derive(Clone, Copy)]
pub struct AttentionWeights<'a> {
    /// The query projection `(W_q, b_q)`; `None`: the ownship row is the query.
    pub query: Option<(WeightView<'a>, &'a [f32])>,
    /// The key projection `W_k` (its bias cancels in the softmax).
    pub wk: &'a [f32],
    /// The value projection `W_v`.
    pub wv: WeightView<'a>,
    /// The value bias; `None`: no bias, and a tanh on the pooled output.
    pub bv: Option<&'a [f32]>,
}

/// The intermediate values of an attention pooling, kept for its backward pass.
#[derive(Debug, Clone, Default)]
pub struct AttentionState {
    /// The queries, `own·W_qᵀ + b_q` (b × d); empty when the ownship row is the query.
    pub q: Vec<f32>,
    /// The queries in intruder space, `q·W_k` (b × d).
    pub qk: Vec<f32>,
    /// The attention weight of each intruder row (n).
    pub w: Vec<f32>,
    /// The weighted mean of each ownship's rows of `h` (b × d).
    pub mean_h: Vec<f32>,
}

/// Attention pooling (the `learning` crate's `ops::attention_pool`): `pooled_i =
/// W_v (Σ_j w_ij h_j) + b_v` over ownship `i`'s rows of `h`, or `tanh(W_v
/// Σ_j w_ij h_j)` without a value bias; 0 with no rows.
pub fn attention(
    own: &[f32],
    h: &[f32],
    seg: Segments<'_>,
    p: AttentionWeights<'_>,
    st: &mut AttentionState,
    pooled: &mut Vec<f32>,
) {
    let (b, d) = (seg.offsets.len() - 1, seg.d);
    let n = seg.offsets[b] as usize;
    let q = match p.query {
        Some((wq, bq)) => {
            dense(&mut st.q, b, &[DenseInput { x: own, w: wq, cols: d }], bq, None, None);
            &st.q[..b * d]
        }
        None => &own[..b * d],
    };
    matmul_into(&mut st.qk, (b, d, d), Mat::rows(q, d), Mat::rows(p.wk, d));
    let (w, mean_h) = (scratch(&mut st.w, n), scratch(&mut st.mean_h, b * d));
    attend(seg, &st.qk[..b * d], &h[..n * d], w, mean_h);
    matmul_into(pooled, (b, d, d), Mat::rows(mean_h, d), p.wv.right(b, d));
    let pooled = &mut pooled[..b * d];
    match p.bv {
        Some(bv) => {
            for (row, o) in pooled.chunks_exact_mut(d).zip(seg.offsets.windows(2)) {
                if o[1] > o[0] {
                    row.iter_mut().zip(bv).for_each(|(y, b)| *y += b);
                }
            }
        }
        // tanh(0) = 0: an ownship with no rows still pools to 0.
        None => pooled.iter_mut().for_each(|y| *y = y.tanh()),
    }
}

/// Row-wise softmax of 3 logits.
pub fn softmax3(logits: &[f32], out: &mut Vec<[f32; 3]>) {
    out.clear();
    out.extend(logits.chunks_exact(3).map(|l| {
        let m = l[0].max(l[1]).max(l[2]);
        let e = [(l[0] - m).exp(), (l[1] - m).exp(), (l[2] - m).exp()];
        let s = e[0] + e[1] + e[2];
        [e[0] / s, e[1] / s, e[2] / s]
    }));
}

#[cfg(test)]
mod tests {
    use super::{dense, DenseInput, FrozenWeight, WeightView};

    /// Seeded values in [-1, 1).
    fn values(n: usize, seed: u64) -> Vec<f32> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect()
    }

    #[test]
    fn frozen_weights_give_the_plain_products_bit_for_bit() {
        // The layer shapes of the network (inputs, outputs), and batches on
        // both sides of gemm's small-product and single-row kernels.
        let shapes = [(8, 128), (10, 128), (128, 128), (128, 3), (3, 128), (128, 256), (256, 256), (256, 1)];
        for (cols, out) in shapes {
            let (w, w2, bias) = (values(cols * out, 1), values(cols * out, 2), values(out, 3));
            let (f, f2) = (FrozenWeight::of(&w, cols), FrozenWeight::of(&w2, cols));
            for rows in [1, 2, 3, 7, 17, 40, 129] {
                let (x, x2) = (values(rows * cols, 4), values(rows * cols, 5));
                let run = |frozen: bool| {
                    let inputs = [
                        DenseInput { x: &x, w: WeightView { w: &w, frozen: frozen.then_some(&f) }, cols },
                        DenseInput { x: &x2, w: WeightView { w: &w2, frozen: frozen.then_some(&f2) }, cols },
                    ];
                    let mut y = Vec::new();
                    dense(&mut y, rows, &inputs, &bias, Some(0.2), None);
                    y.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                };
                assert_eq!(run(true), run(false), "{rows} rows of {cols} inputs to {out}");
            }
        }
    }
}
