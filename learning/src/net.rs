//! The MAASA network (the paper's Fig. 1–2) and D2MAV-A, the same network
//! without the intent head, in dfdx.
//!
//! ```text
//! ownship (B, 8)  ─ Linear 128 ─ Linear 128 ────────────────┬──────────── query ─┐
//! intruders (N, 10) ─ Linear 128 ─ Linear 128 ─┬─────────┐   │                    │
//!            intent (MAASA): 3 × Linear 128 ─ Linear 3 ─ softmax ─┤              attention ─ pooled (B, 128)
//!                                     [h, p] ─ Linear 128 ─ keys, values ──────────┘
//! [ownship 128, pooled 128] ─ Linear 256 ─ Linear 256 ─┬─ policy (3)
//!                                                      └─ value (1)
//! ```
//!
//! Every layer but the attention projections and the output heads is
//! followed by a leaky ReLU of slope [`LEAKY_SLOPE`](crate::arch::LEAKY_SLOPE). Intruders are ragged:
//! the `N` intruder rows of all `B` ownships run as one flat batch, and
//! ownship `i` attends over its own rows only, so there is no padding and an
//! ownship with no intruder pools to zero. A layer on a concatenation
//! `[a, b]` is `W_a·a + W_b·b` (the same affine map as one Linear on the
//! concatenated vector). The pass itself is written once, in
//! `forward.rs`, over named layers (`layers.rs`: the one table of them);
//! here it runs on dfdx's tape, each step
//! a fused operation of [`crate::ops`], and [`crate::infer`] runs the same
//! pass on frozen weights. The weights are dfdx `Linear` modules, so
//! dfdx's visitors, optimiser kernel and safetensors apply unchanged.

use crate::arch::{Framework, ACTIONS};
use crate::forward::{forward, Input, Outputs, Pass};
use crate::layers::Layer;
pub use crate::layers::Network;
use crate::ops::{self, Activation, Attention, NextLayer, Operand};
use agents::{INTRUDER_FEATURES, OWNSHIP_FEATURES};
use dfdx::prelude::*;

/// A minibatch of observations: `b` ownships and their intruders, ragged
/// (ownship `i` has rows `offsets[i]..offsets[i + 1]` of `intruders`).
#[derive(Debug, Clone)]
pub struct NetInput {
    /// Ownship rows, (b, 8).
    pub own: Tensor<(usize, Const<OWNSHIP_FEATURES>), f32, Cpu>,
    /// Intruder rows, (n, 10), ownship-major.
    pub intruders: Tensor<(usize, Const<INTRUDER_FEATURES>), f32, Cpu>,
    /// Row offsets of each ownship's intruders, b + 1 of them.
    pub offsets: Vec<u32>,
}

impl NetInput {
    /// Ownships in the batch.
    pub fn batch(&self) -> usize {
        self.own.shape().0
    }

    /// Intruder rows in the batch.
    pub fn intruder_rows(&self) -> usize {
        self.intruders.shape().0
    }
}

/// The network's outputs.
pub struct NetOutput<T: Tape<f32, Cpu>> {
    /// Policy logits, (b, 3).
    pub logits: Tensor<(usize, Const<ACTIONS>), f32, Cpu, T>,
    /// State values, (b,).
    pub value: Tensor<(usize,), f32, Cpu, T>,
    /// Intent logits per intruder row (MAASA only), (n, 3).
    pub intent: Option<Tensor<(usize, Const<ACTIONS>), f32, Cpu, T>>,
}

impl<D: Device<f32>> Network<f32, D> {
    /// A freshly initialised network (dfdx's default uniform initialisation)
    /// with the default attention.
    pub fn new(dev: &D) -> Self {
        Self::build(dev)
    }

    /// The same weights with attention `form`.
    pub fn with_attention(self, form: Attention) -> Self {
        Self { attention: form, ..self }
    }

    /// The form of its attention.
    pub fn attention(&self) -> Attention {
        self.attention
    }
}

impl Network<f32, Cpu> {
    /// The forward pass, on the fused operations of [`crate::ops`]. `T` is
    /// `NoneTape` for inference and `OwnedTape` for training.
    pub fn forward<T: Tape<f32, Cpu> + Merge<T>>(
        &self,
        x: &NetInput,
        framework: Framework,
        tape: T,
    ) -> NetOutput<T> {
        let mut pass = Taped { net: self, x, tape: Some(tape) };
        let Outputs { logits, value, intent } = forward(&mut pass, framework);
        let value = value.reshape_like(&(x.batch(),));
        NetOutput { logits, value, intent }
    }
}

/// The forward pass on dfdx's tape. The first input stack takes the
/// caller's tape; later ones start their own, merged where they meet.
struct Taped<'a, T> {
    net: &'a Network<f32, Cpu>,
    x: &'a NetInput,
    tape: Option<T>,
}

impl<T: Tape<f32, Cpu> + Merge<T>> Taped<'_, T> {
    fn rest(&self, layers: &[(Layer, Activation)]) -> Vec<NextLayer> {
        layers.iter().map(|&(l, act)| NextLayer::of(self.net.weights(l), act)).collect()
    }
}

impl<T: Tape<f32, Cpu> + Merge<T>> Pass for Taped<'_, T> {
    type X<const N: usize> = Tensor<(usize, Const<N>), f32, Cpu, T>;

    fn input<const O: usize>(&mut self, input: Input, layers: &[(Layer, Activation)]) -> Self::X<O> {
        let ((first, act), rest) = layers.split_first().expect("a stack has a layer");
        let tape = self.tape.take().unwrap_or_default();
        let (dev, weights) = (self.x.own.device(), self.net.weights(*first));
        let (rows, part) = match input {
            Input::Own => (self.x.batch(), Operand::new(&self.x.own, weights, false)),
            Input::Intruders => (self.x.intruder_rows(), Operand::new(&self.x.intruders, weights, false)),
        };
        ops::fused(dev, rows, (vec![part], *act), self.rest(rest), tape)
    }

    fn stack<const I: usize, const O: usize>(
        &mut self,
        x: Self::X<I>,
        layers: &[(Layer, Activation)],
    ) -> Self::X<O> {
        let ((first, act), rest) = layers.split_first().expect("a stack has a layer");
        let rows = x.shape().0;
        let parts = vec![Operand::new(&x, self.net.weights(*first), true)];
        let (x, tape) = x.split_tape();
        ops::fused(x.device(), rows, (parts, *act), self.rest(rest), tape)
    }

    fn pair<const IA: usize, const IB: usize, const O: usize>(
        &mut self,
        (la, a): (Layer, Self::X<IA>),
        (lb, b): (Layer, Self::X<IB>),
        act: Activation,
    ) -> Self::X<O> {
        ops::pair((self.net.weights(la), a), (self.net.weights(lb), b), act)
    }

    fn softmax<const N: usize>(&mut self, x: &Self::X<N>) -> Self::X<N> {
        x.retaped::<T>().softmax::<Axis<1>>()
    }

    fn attention<const D: usize>(&mut self, own: Self::X<D>, h: Self::X<D>) -> Self::X<D> {
        let layers = [Layer::Query, Layer::Key, Layer::Value].map(|l| self.net.weights(l));
        ops::attend(own, h, &self.x.offsets, layers, self.net.attention)
    }

    fn branch<const N: usize>(&mut self, x: &Self::X<N>) -> Self::X<N> {
        x.retaped::<T>()
    }

    fn intruder_rows(&self) -> usize {
        self.x.intruder_rows()
    }
}
