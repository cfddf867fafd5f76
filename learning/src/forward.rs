//! The network's forward pass, written once ([`forward`]) over the steps a
//! [`Pass`] provides: on dfdx's tape for training ([`crate::Network::forward`],
//! the fused operations of [`crate::ops`]) and in reusable buffers for
//! tape-free inference ([`crate::infer::InferenceNet::infer`]). Layers are
//! named by [`Layer`] (the table of `net.rs`); each pass finds their
//! weights itself.

use crate::arch::{Framework, ACTIONS, HIDDEN, LEAKY_SLOPE, TRUNK};
pub(crate) use crate::layers::Layer;
use crate::ops::Activation;

/// One of the network's two inputs (data: they get no gradient).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Input {
    /// Ownship rows, one per ownship.
    Own,
    /// Intruder rows, ragged by ownship.
    Intruders,
}

/// The steps of a forward pass over batches `X<N>` of rows `N` wide. A step
/// consumes the batches it is given; [`Pass::branch`] gives a second handle
/// on a batch used twice.
pub(crate) trait Pass {
    /// A batch of rows, `N` values each.
    type X<const N: usize>;

    /// The layers `layers` in turn on input `input`.
    fn input<const O: usize>(&mut self, input: Input, layers: &[(Layer, Activation)]) -> Self::X<O>;

    /// The layers `layers` in turn on `x`.
    fn stack<const I: usize, const O: usize>(
        &mut self,
        x: Self::X<I>,
        layers: &[(Layer, Activation)],
    ) -> Self::X<O>;

    /// One layer on the concatenation `[a, b]`: `act(a·Waᵀ + b·Wbᵀ + bias)`,
    /// the bias `a`'s layer's.
    fn pair<const IA: usize, const IB: usize, const O: usize>(
        &mut self,
        a: (Layer, Self::X<IA>),
        b: (Layer, Self::X<IB>),
        act: Activation,
    ) -> Self::X<O>;

    /// The row-wise softmax of `x`.
    fn softmax<const N: usize>(&mut self, x: &Self::X<N>) -> Self::X<N>;

    /// Each ownship's row of `own` attends over its own rows of `h`
    /// ([`crate::ops::attention_pool`]).
    fn attention<const D: usize>(&mut self, own: Self::X<D>, h: Self::X<D>) -> Self::X<D>;

    /// A second handle on `x`.
    fn branch<const N: usize>(&mut self, x: &Self::X<N>) -> Self::X<N>;

    /// An output layer (no activation) on `x`, its products in f32 whatever
    /// the pass's precision: a value or a logit read to a bf16 rounding of
    /// its inputs (2⁻⁹ relative, over 256 terms) is off by more than the
    /// one-step differences that advantages are made of.
    fn head<const I: usize, const O: usize>(&mut self, x: Self::X<I>, layer: Layer) -> Self::X<O> {
        kernels::with_precision(kernels::Precision::F32, || self.stack(x, &[(layer, Activation::Identity)]))
    }

    /// Intruder rows in the batch.
    fn intruder_rows(&self) -> usize;
}

/// What [`forward`] computes.
pub(crate) struct Outputs<P: Pass> {
    /// Policy logits.
    pub(crate) logits: P::X<ACTIONS>,
    /// State values.
    pub(crate) value: P::X<1>,
    /// Intent logits per intruder row (MAASA, with intruders).
    pub(crate) intent: Option<P::X<ACTIONS>>,
}

/// The MAASA network (D2MAV-A: without the intent head) on pass `p`; see
/// [`crate::net`] for its diagram.
pub(crate) fn forward<P: Pass>(p: &mut P, framework: Framework) -> Outputs<P> {
    use Layer::*;
    let leaky = Activation::Leaky(LEAKY_SLOPE);
    let own: P::X<HIDDEN> = p.input(Input::Own, &[(Own1, leaky), (Own2, leaky)]);
    let h: P::X<HIDDEN> = p.input(Input::Intruders, &[(Int1, leaky), (Int2, leaky)]);
    // Without intruder rows there is nothing to predict (and dfdx's softmax needs a row).
    let (h, intent) = if framework.has_intent() && p.intruder_rows() > 0 {
        let h_in = p.branch(&h);
        let layers =
            [(Intent1, leaky), (Intent2, leaky), (Intent3, leaky), (IntentOut, Activation::Identity)];
        let logits: P::X<ACTIONS> = p.stack(h_in, &layers);
        let probs = p.softmax(&logits);
        (p.pair((MergeH, h), (MergeP, probs), leaky), Some(logits))
    } else {
        (h, None)
    };
    let query = p.branch(&own);
    let pooled = p.attention(query, h);
    let trunk: P::X<TRUNK> = p.pair((Fc1Own, own), (Fc1Ctx, pooled), leaky);
    let trunk: P::X<TRUNK> = p.stack(trunk, &[(Fc2, leaky)]);
    let value_in = p.branch(&trunk);
    let value = p.head(value_in, ValueHead);
    let logits = p.head(trunk, Policy);
    Outputs { logits, value, intent }
}

#[cfg(test)]
mod tests {
    use super::Layer;

    #[test]
    fn every_layer_once_in_order() {
        // Frozen weights are indexed by `Layer as usize`.
        for (i, l) in Layer::ALL.iter().enumerate() {
            assert_eq!(*l as usize, i, "{l:?}");
        }
    }
}
