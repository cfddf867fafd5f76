//! Fused operations on dfdx's tape, each with its own forward and backward
//! pass on the crate's CPU kernels (gemm and single-pass element-wise work):
//!
//! - [`linear`] / [`linear_pair`]: `act(x·Wᵀ + b)` (or `act(a·Waᵀ + b·Wbᵀ + bias)`,
//!   a layer on a concatenation `[a, b]`), with the leaky ReLU or no
//!   activation: one matrix product per input, then bias and activation in
//!   one pass; backward is two products per input and one pass;
//! - [`stack`]: several such layers in a row as one operation, whose
//!   intermediate activations stay inside it;
//! - [`attention_pool`]: the query, key and value projections and masked
//!   scaled dot-product attention with one query per ownship over its own
//!   (ragged) intruder rows, or the authors' form of it ([`Attention`]).
//!
//! Plain dfdx runs the same maps as 3–10 separate single-threaded kernels,
//! each with its own pass over memory. `tests/ops.rs` checks every op
//! against the plain dfdx composition (values and gradients) and against
//! finite differences.
//!
//! The attention is re-associated, exactly in real arithmetic: the score
//! `q·(W_k h_j + b_k)` is `(W_kᵀ q)·h_j` plus a term constant over `j`, which
//! the softmax cancels, and `Σ_j w_j (W_v h_j + b_v) = W_v (Σ_j w_j h_j) + b_v`
//! (weights summing to 1, or to 0 for an ownship with no intruder). The key
//! and value projections thus run once per ownship instead of once per
//! intruder; `b_k` gets no gradient (its true gradient is 0).
//!
//! Inputs are read with one copy (dfdx 0.13 lends no view of a tensor's
//! data); the copy is what the backward pass keeps.

use dfdx::nn::modules::{Linear, UnbiasedLinear};
use dfdx::prelude::*;
use kernels::{
    self, add_column_sums, attend_backward, leaky_backward, matmul, AttentionState, AttentionWeights,
    DenseInput, Mat, Segments, WeightView,
};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

type Grads = Gradients<f32, Cpu>;
/// A batch of rows, `I` wide, on tape `T`.
pub type Batch<const I: usize, T> = Tensor<(usize, Const<I>), f32, Cpu, T>;
/// A square layer.
type Square<const D: usize> = Linear<D, D, f32, Cpu>;

/// The activation after a fused linear layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Activation {
    /// `max(x, slope·x)`.
    Leaky(f32),
    /// None (output heads, projections).
    Identity,
}

impl Activation {
    pub(crate) fn slope(self) -> Option<f32> {
        match self {
            Activation::Leaky(s) => Some(s),
            Activation::Identity => None,
        }
    }
}

/// A tensor whose gradient an op's backward pass adds to.
trait GradSlot {
    fn slot<'g>(&self, grads: &'g mut Grads) -> Result<&'g mut [f32], CpuError>;
}

impl<S: Shape> GradSlot for Tensor<S, f32, Cpu> {
    fn slot<'g>(&self, grads: &'g mut Grads) -> Result<&'g mut [f32], CpuError> {
        Ok(grads.get_or_alloc_mut(self)?.as_mut_slice())
    }
}

/// A copy of a tensor's values (dfdx 0.13 lends no view of them).
pub(crate) fn read<S: Shape, T>(t: &Tensor<S, f32, Cpu, T>) -> Vec<f32> {
    let mut v = vec![0.0; t.shape().num_elements()];
    t.copy_into(&mut v);
    v
}

/// The gradient of an op's output, taken out of `grads` (only the op that
/// made a tensor reads its gradient, after every consumer has added to it).
fn take_output_grad<S: Shape>(grads: &mut Grads, out: &Tensor<S, f32, Cpu>) -> Result<Vec<f32>, CpuError> {
    Ok(std::mem::take(&mut **grads.get_or_alloc_mut(out)?))
}

/// A layer's weights with their static shape erased: copied out of the
/// tensors once per forward pass (what the kernels and the backward pass
/// read), with the tensors their gradients go to.
pub(crate) struct Weights {
    /// `W` (outputs × `cols`, row-major).
    pub(crate) w: Vec<f32>,
    /// The bias; empty for a bias-free layer.
    pub(crate) b: Vec<f32>,
    pub(crate) cols: usize,
    w_slot: Box<dyn GradSlot>,
    b_slot: Option<Box<dyn GradSlot>>,
}

impl Weights {
    /// A layer with a bias.
    pub(crate) fn of<const I: usize, const O: usize>(layer: &Linear<I, O, f32, Cpu>) -> Self {
        Self {
            w: read(&layer.weight),
            b: read(&layer.bias),
            cols: I,
            w_slot: Box::new(layer.weight.clone()),
            b_slot: Some(Box::new(layer.bias.clone())),
        }
    }

    /// A bias-free layer.
    pub(crate) fn unbiased<const I: usize, const O: usize>(layer: &UnbiasedLinear<I, O, f32, Cpu>) -> Self {
        Self {
            w: read(&layer.weight),
            b: Vec::new(),
            cols: I,
            w_slot: Box::new(layer.weight.clone()),
            b_slot: None,
        }
    }

    /// Its number of outputs.
    pub(crate) fn outputs(&self) -> usize {
        self.w.len() / self.cols.max(1)
    }
}

/// A dfdx layer module whose weights a fused operation reads.
pub(crate) trait WeightsOf {
    /// Its weights, copied.
    fn weights(&self) -> Weights;
}

impl<const I: usize, const O: usize> WeightsOf for Linear<I, O, f32, Cpu> {
    fn weights(&self) -> Weights {
        Weights::of(self)
    }
}

impl<const I: usize, const O: usize> WeightsOf for UnbiasedLinear<I, O, f32, Cpu> {
    fn weights(&self) -> Weights {
        Weights::unbiased(self)
    }
}

/// One input of a fused layer: its rows (a copy, which the backward pass
/// keeps), the tensor their gradient goes to (none for input data), and the
/// weights that map them.
pub(crate) struct Operand {
    x: Vec<f32>,
    x_slot: Option<Box<dyn GradSlot>>,
    layer: Weights,
}

impl Operand {
    /// `x` mapped by `layer`; `needs_grad`: whether `x` gets a gradient.
    pub(crate) fn new<const I: usize, T>(x: &Batch<I, T>, layer: Weights, needs_grad: bool) -> Self {
        assert_eq!(layer.cols, I, "a layer of {} inputs on rows {I} wide", layer.cols);
        Self {
            x: read(x),
            x_slot: needs_grad.then(|| Box::new(x.retaped::<NoneTape>()) as Box<dyn GradSlot>),
            layer,
        }
    }
}

/// The weight gradient of `y = x·Wᵀ + …`: `dW += dzᵀ·x` (`dz` rows × `out`, `x` rows × `cols`).
fn add_weight_grad(dw: &mut [f32], dz: &[f32], x: &[f32], (rows, out, cols): (usize, usize, usize)) {
    matmul(dw, (out, cols, rows), Mat::transposed(dz, out), Mat::rows(x, cols), true);
}

/// A layer after the first of a fused [`stack`]: its input is the output of
/// the layer before, kept inside the operation (no dfdx tensor, no copy, no
/// gradient buffer between the layers of a stack).
pub struct NextLayer {
    layer: Weights,
    act: Activation,
}

impl NextLayer {
    /// `layer` followed by `act`.
    pub fn new<const I: usize, const O: usize>(layer: &Linear<I, O, f32, Cpu>, act: Activation) -> Self {
        Self::of(Weights::of(layer), act)
    }

    pub(crate) fn of(layer: Weights, act: Activation) -> Self {
        assert!(!layer.b.is_empty(), "a stacked layer has a bias");
        Self { layer, act }
    }
}

/// `act(Σ_p x_p·W_pᵀ + bias)` on the tape `tape`, the bias the first
/// part's, then each of `rest`: one operation on the tape.
pub(crate) fn fused<const O: usize, T: Tape<f32, Cpu>>(
    dev: &Cpu,
    rows: usize,
    (parts, act): (Vec<Operand>, Activation),
    rest: Vec<NextLayer>,
    mut tape: T,
) -> Tensor<(usize, Const<O>), f32, Cpu, T> {
    let first = &parts.first().expect("a layer has an input").layer;
    assert!(!first.b.is_empty(), "a fused layer's first input carries the bias");
    let out_width = rest.last().map_or(first.outputs(), |t| t.layer.outputs());
    assert_eq!(out_width, O, "stack: the last layer's width is the output's");
    let acts = std::iter::once(act).chain(rest.iter().map(|t| t.act)).collect::<Vec<_>>();
    // Each layer's output (the next one's input) and activation derivative,
    // kept for the backward pass only.
    let mut outputs: Vec<Vec<f32>> = Vec::with_capacity(rest.len() + 1);
    let mut masks: Vec<Vec<u8>> = Vec::with_capacity(rest.len() + 1);
    for (l, act) in acts.iter().enumerate() {
        let layer = if l == 0 { first } else { &rest[l - 1].layer };
        let width = layer.outputs();
        let mut positive = vec![0u8; if act.slope().is_some() && T::OWNS_TAPE { rows * width } else { 0 }];
        let record = (!positive.is_empty()).then_some(&mut positive[..]);
        let mut y = Vec::new();
        if l == 0 {
            let inputs: Vec<DenseInput<'_>> = parts
                .iter()
                .map(|p| DenseInput { x: &p.x, w: WeightView::plain(&p.layer.w), cols: p.layer.cols })
                .collect();
            kernels::dense(&mut y, rows, &inputs, &first.b, act.slope(), record);
        } else {
            let input = [DenseInput { x: &outputs[l - 1], w: WeightView::plain(&layer.w), cols: layer.cols }];
            kernels::dense(&mut y, rows, &input, &layer.b, act.slope(), record);
        }
        outputs.push(y);
        masks.push(positive);
    }
    let out = dev.tensor_from_vec(outputs.pop().expect("a stack has a layer"), (rows, Const::<O>));
    if T::OWNS_TAPE {
        let out_id = out.clone();
        // The backward products run in the precision of the forward ones.
        let precision = kernels::precision();
        tape.add_backward_op(move |grads| {
            kernels::with_precision(precision, || {
                let mut dz = take_output_grad(grads, &out_id)?;
                for l in (0..acts.len()).rev() {
                    if let Some(slope) = acts[l].slope() {
                        leaky_backward(&mut dz, slope, &masks[l]);
                    }
                    let width = dz.len() / rows.max(1);
                    if l == 0 {
                        if let Some(b) = &parts[0].layer.b_slot {
                            add_column_sums(b.slot(grads)?, &dz, None);
                        }
                        for p in &parts {
                            let cols = p.layer.cols;
                            add_weight_grad(p.layer.w_slot.slot(grads)?, &dz, &p.x, (rows, width, cols));
                            if let Some(s) = &p.x_slot {
                                let dx = s.slot(grads)?;
                                matmul(
                                    dx,
                                    (rows, cols, width),
                                    Mat::rows(&dz, width),
                                    Mat::rows(&p.layer.w, cols),
                                    true,
                                );
                            }
                        }
                    } else {
                        // The input of layer l is the output of layer l − 1, kept here.
                        let (t, x) = (&rest[l - 1].layer, &outputs[l - 1]);
                        if let Some(b) = &t.b_slot {
                            add_column_sums(b.slot(grads)?, &dz, None);
                        }
                        add_weight_grad(t.w_slot.slot(grads)?, &dz, x, (rows, width, t.cols));
                        let mut dx = Vec::new();
                        kernels::matmul_into(
                            &mut dx,
                            (rows, t.cols, width),
                            Mat::rows(&dz, width),
                            Mat::rows(&t.w, t.cols),
                        );
                        dz = dx;
                    }
                }
                Ok(())
            })
        });
    }
    out.put_tape(tape)
}

/// `layers` applied in turn to `x`, the first with `act`: one fused
/// operation (see [`NextLayer`]).
pub fn stack<const I: usize, const O0: usize, const O: usize, T: Tape<f32, Cpu>>(
    (first, act): (&Linear<I, O0, f32, Cpu>, Activation),
    rest: Vec<NextLayer>,
    x: Batch<I, T>,
) -> Batch<O, T> {
    let rows = x.shape().0;
    let parts = vec![Operand::new(&x, Weights::of(first), true)];
    let (x, tape) = x.split_tape();
    fused(x.device(), rows, (parts, act), rest, tape)
}

/// `act(x·Wᵀ + b)`, fused.
pub fn linear<const I: usize, const O: usize, T: Tape<f32, Cpu>>(
    layer: &Linear<I, O, f32, Cpu>,
    x: Tensor<(usize, Const<I>), f32, Cpu, T>,
    act: Activation,
) -> Tensor<(usize, Const<O>), f32, Cpu, T> {
    stack((layer, act), Vec::new(), x)
}

/// `act(a·Waᵀ + b·Wbᵀ + bias)`: one layer on the concatenation `[a, b]`, fused.
pub fn linear_pair<const IA: usize, const IB: usize, const O: usize, T: Tape<f32, Cpu> + Merge<T>>(
    (la, a): (&Linear<IA, O, f32, Cpu>, Batch<IA, T>),
    (lb, b): (&UnbiasedLinear<IB, O, f32, Cpu>, Batch<IB, T>),
    act: Activation,
) -> Tensor<(usize, Const<O>), f32, Cpu, T> {
    pair((Weights::of(la), a), (Weights::unbiased(lb), b), act)
}

/// [`linear_pair`] on erased weights.
pub(crate) fn pair<const IA: usize, const IB: usize, const O: usize, T: Tape<f32, Cpu> + Merge<T>>(
    (la, a): (Weights, Batch<IA, T>),
    (lb, b): (Weights, Batch<IB, T>),
    act: Activation,
) -> Tensor<(usize, Const<O>), f32, Cpu, T> {
    let rows = a.shape().0;
    assert_eq!(rows, b.shape().0, "linear_pair: both inputs need the same rows");
    let parts = vec![Operand::new(&a, la, true), Operand::new(&b, lb, true)];
    let (a, ta) = a.split_tape();
    let (_, tb) = b.split_tape();
    fused(a.device(), rows, (parts, act), Vec::new(), ta.merge(tb))
}

/// The form of the attention pooling. With `s` the ownship's row, `h_j`
/// its intruders' rows and `w = softmax_j(score_j)` over its own rows only:
///
/// | form | `score_j` | pooled |
/// |---|---|---|
/// | [`Attention::Scaled`] | `(W_q s + b_q)·(W_k h_j + b_k) / √D` | `W_v Σ_j w_j h_j + b_v` |
/// | [`Attention::Authors`] | `(W_k h_j)·s` | `tanh(W_v Σ_j w_j h_j)` |
///
/// `Authors` is the attention of the authors' D2MAV-A code (Keras: a
/// bias-free Dense on the intruders dotted with the ownship encoding, a
/// softmax, the weighted sum, a bias-free tanh Dense), with one difference:
/// their softmax also runs over the zero-padded slots of a fixed-size
/// intruder array, ours over the real intruders only (padding would make
/// an aircraft's attention depend on the array's size). It leaves the
/// query layer and the value bias unused.
///
/// ```
/// use learning::ops::Attention;
/// assert_eq!(Attention::default(), Attention::Scaled);
/// assert_eq!(Attention::Authors.scale(128), 1.0);
/// assert_eq!(Attention::Scaled.scale(16), 0.25);
/// ```
#[derive(strum::IntoStaticStr, strum::EnumString, strum::VariantArray)]
#[strum(serialize_all = "kebab-case")]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Attention {
    /// Masked scaled dot-product attention with a query projection.
    #[default]
    Scaled,
    /// The authors' code: the ownship row as the query, unscaled, tanh output.
    Authors,
}

impl Attention {
    /// The factor on the scores for rows `d` wide.
    pub fn scale(self, d: usize) -> f32 {
        match self {
            Attention::Scaled => 1.0 / (d as f32).sqrt(),
            Attention::Authors => 1.0,
        }
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// Whether this is the default form (the one of checkpoints and run
    /// files written before the option existed, which leave it out).
    pub fn is_default(&self) -> bool {
        *self == Attention::default()
    }

    /// The kernel's view of the weights of this form.
    pub(crate) fn weights<'a>(
        self,
        (wq, bq): (WeightView<'a>, &'a [f32]),
        wk: &'a [f32],
        (wv, bv): (WeightView<'a>, &'a [f32]),
    ) -> AttentionWeights<'a> {
        match self {
            Attention::Scaled => AttentionWeights { query: Some((wq, bq)), wk, wv, bv: Some(bv) },
            Attention::Authors => AttentionWeights { query: None, wk, wv, bv: None },
        }
    }
}

/// Attention pooling: ownship `i` (row `i` of `own`) attends over the rows
/// `offsets[i]..offsets[i + 1]` of `h` in the given [`Attention`] form,
/// with the `query`, `key` and `value` layers; an ownship with no rows
/// pools to 0.
pub fn attention_pool<const D: usize, T: Tape<f32, Cpu> + Merge<T>>(
    own: Tensor<(usize, Const<D>), f32, Cpu, T>,
    h: Tensor<(usize, Const<D>), f32, Cpu, T>,
    offsets: &[u32],
    (query, key, value): (&Square<D>, &Square<D>, &Square<D>),
    form: Attention,
) -> Tensor<(usize, Const<D>), f32, Cpu, T> {
    attend(own, h, offsets, [Weights::of(query), Weights::of(key), Weights::of(value)], form)
}

/// [`attention_pool`] on erased weights `[query, key, value]`.
pub(crate) fn attend<const D: usize, T: Tape<f32, Cpu> + Merge<T>>(
    own: Tensor<(usize, Const<D>), f32, Cpu, T>,
    h: Tensor<(usize, Const<D>), f32, Cpu, T>,
    offsets: &[u32],
    layers: [Weights; 3],
    form: Attention,
) -> Tensor<(usize, Const<D>), f32, Cpu, T> {
    let (b, n) = (own.shape().0, h.shape().0);
    assert_eq!(offsets.len(), b + 1, "attention_pool: one offset per ownship, plus one");
    assert_eq!(offsets[b] as usize, n, "attention_pool: offsets end at the number of rows");
    assert!(layers.iter().all(|l| l.cols == D && l.outputs() == D), "attention_pool: square layers {D} wide");
    let (x_own, x_h) = (read(&own), read(&h));
    let seg = Segments { offsets, d: D, scale: form.scale(D) };
    let mut st = AttentionState::default();
    let mut y = Vec::new();
    let [q_l, k_l, v_l] = &layers;
    kernels::attention(
        &x_own,
        &x_h,
        seg,
        form.weights((WeightView::plain(&q_l.w), &q_l.b), &k_l.w, (WeightView::plain(&v_l.w), &v_l.b)),
        &mut st,
        &mut y,
    );
    let has: Vec<bool> = offsets.windows(2).map(|o| o[1] > o[0]).collect();
    // The tanh's backward reads its output.
    let kept_y = if form == Attention::Authors && T::OWNS_TAPE { y.clone() } else { Vec::new() };

    let (own, t_own) = own.split_tape();
    let (h, t_h) = h.split_tape();
    let mut tape = t_own.merge(t_h);
    let out = own.device().tensor_from_vec(y, (b, Const::<D>));
    if T::OWNS_TAPE {
        let offsets: Arc<[u32]> = offsets.into();
        let out_id = out.clone();
        tape.add_backward_op(move |grads| {
            let seg = Segments { offsets: &offsets, ..seg };
            let [query, key, value] = &layers;
            let AttentionState { q, qk, w, mean_h } = &st;
            let mut g = take_output_grad(grads, &out_id)?;
            match form {
                // pooled = mean_h·W_vᵀ + b_v (ownships with intruders).
                Attention::Scaled => {
                    if let Some(bv) = &value.b_slot {
                        add_column_sums(bv.slot(grads)?, &g, Some(&has));
                    }
                }
                // pooled = tanh(mean_h·W_vᵀ): through the tanh, g (1 − y²).
                Attention::Authors => g.iter_mut().zip(&kept_y).for_each(|(g, y)| *g *= 1.0 - y * y),
            }
            add_weight_grad(value.w_slot.slot(grads)?, &g, mean_h, (b, D, D));
            let mut g_mean = Vec::new();
            kernels::matmul_into(&mut g_mean, (b, D, D), Mat::rows(&g, D), Mat::rows(&value.w, D));
            let q = if form == Attention::Authors { &x_own } else { q };
            let mut g_qk = vec![0.0; b * D];
            attend_backward(seg, (qk, &x_h, w), &g_mean, &mut g_qk, h.slot(grads)?);
            // qk = q·W_k.
            matmul(key.w_slot.slot(grads)?, (D, D, b), Mat::transposed(q, D), Mat::rows(&g_qk, D), true);
            let mut g_q = Vec::new();
            kernels::matmul_into(&mut g_q, (b, D, D), Mat::rows(&g_qk, D), Mat::transposed(&key.w, D));
            match form {
                // q = own·W_qᵀ + b_q.
                Attention::Scaled => {
                    add_weight_grad(query.w_slot.slot(grads)?, &g_q, &x_own, (b, D, D));
                    if let Some(bq) = &query.b_slot {
                        add_column_sums(bq.slot(grads)?, &g_q, None);
                    }
                    matmul(own.slot(grads)?, (b, D, D), Mat::rows(&g_q, D), Mat::rows(&query.w, D), true);
                }
                // q = own.
                Attention::Authors => {
                    own.slot(grads)?.iter_mut().zip(&g_q).for_each(|(d, g)| *d += g);
                }
            }
            Ok(())
        });
    }
    out.put_tape(tape)
}
