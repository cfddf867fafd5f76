//! The network's layers, described once (the table of `layers!`): the
//! [`Network`]'s weights as dfdx modules, dfdx's visitor of them (their
//! checkpoint names), and [`Layer`], by which the forward pass
//! (`forward.rs`) names them. The network's diagram and its pass on dfdx's
//! tape are in [`crate::net`].

use crate::arch::{ACTIONS, HIDDEN, TRUNK};
use crate::ops::{Attention, Weights, WeightsOf};
use agents::{INTRUDER_FEATURES, OWNSHIP_FEATURES};
use dfdx::nn::modules::{Linear, ModuleVisitor, TensorCollection, UnbiasedLinear};
use dfdx::prelude::*;

/// The network's layers, described once: each row is a layer's parameter
/// name (as checkpoints save it), its [`Layer`] and its dfdx module with
/// inputs and outputs. From the table come [`Network`]'s fields, dfdx's
/// visitor of its parameters (their names), [`Layer`] with [`Layer::ALL`],
/// and [`Network::weights`]; the forward pass (`forward.rs`) names layers
/// by [`Layer`].
macro_rules! layers {
    ($($field:ident: $layer:ident = $module:ident<$i:tt, $o:tt>;)*) => {
        /// The weights of one model (one reward function), and the form of its
        /// attention ([`Attention`], not a weight: saved in a checkpoint's
        /// metadata). D2MAV-A leaves the intent and merge layers unused; the
        /// authors' attention the query layer and the value bias.
        #[derive(Debug, Clone)]
        pub struct Network<E: Dtype, D: Device<E>> {
            $(pub(crate) $field: $module<$i, $o, E, D>,)*
            pub(crate) attention: Attention,
        }

        impl<E, D: Device<E>> TensorCollection<E, D> for Network<E, D>
        where
            E: Dtype + num_traits::Float + rand_distr::uniform::SampleUniform,
        {
            type To<E2: Dtype, D2: Device<E2>> = Network<E2, D2>;

            fn iter_tensors<V: ModuleVisitor<Self, E, D>>(
                visitor: &mut V,
            ) -> Result<Option<Self::To<V::E2, V::D2>>, V::Err> {
                visitor.visit_fields(
                    nested!($(Self::module(stringify!($field), |s| &s.$field, |s| &mut s.$field)),*),
                    |nested_pattern!($($field),*)| Network {
                        $($field,)*
                        // Not a tensor: dfdx builds the default, `Network::new` sets it.
                        attention: Attention::default(),
                    },
                )
            }
        }

        /// The network's layers, in the order of its parameters. A layer on
        /// a concatenation `[a, b]` is two: the one with the bias (`MergeH`,
        /// `Fc1Own`) and a bias-free one (`MergeP`, `Fc1Ctx`).
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub(crate) enum Layer {
            $($layer,)*
        }

        impl Layer {
            /// Every layer, in order (`ALL[l as usize] == l`).
            pub(crate) const ALL: &'static [Layer] = &[$(Layer::$layer,)*];

            /// Its parameters' name (`NAME.weight`, `NAME.bias` in a checkpoint).
            pub(crate) fn name(self) -> &'static str {
                match self {
                    $(Layer::$layer => stringify!($field),)*
                }
            }

            /// Its (inputs, outputs) and whether it has a bias.
            pub(crate) fn shape(self) -> (usize, usize, bool) {
                match self {
                    $(Layer::$layer => ($i, $o, <$module<$i, $o, f32, Cpu> as Biased>::BIAS),)*
                }
            }
        }

        impl Network<f32, Cpu> {
            /// Layer `l`'s weights.
            pub(crate) fn weights(&self, l: Layer) -> Weights {
                match l {
                    $(Layer::$layer => self.$field.weights(),)*
                }
            }
        }
    };
}

/// Whether a layer module adds a bias.
trait Biased {
    const BIAS: bool;
}

impl<const I: usize, const O: usize> Biased for Linear<I, O, f32, Cpu> {
    const BIAS: bool = true;
}

impl<const I: usize, const O: usize> Biased for UnbiasedLinear<I, O, f32, Cpu> {
    const BIAS: bool = false;
}

/// `(a, (b, (c,)))` from `a, b, c`: dfdx visits tuples of at most six fields.
macro_rules! nested {
    ($a:expr) => { ($a,) };
    ($a:expr, $($rest:expr),+) => { ($a, nested!($($rest),+)) };
}

/// The pattern of [`nested!`]'s value.
macro_rules! nested_pattern {
    ($a:ident) => { ($a,) };
    ($a:ident, $($rest:ident),+) => { ($a, nested_pattern!($($rest),+)) };
}

layers! {
    own1: Own1 = Linear<OWNSHIP_FEATURES, HIDDEN>;
    own2: Own2 = Linear<HIDDEN, HIDDEN>;
    int1: Int1 = Linear<INTRUDER_FEATURES, HIDDEN>;
    int2: Int2 = Linear<HIDDEN, HIDDEN>;
    intent1: Intent1 = Linear<HIDDEN, HIDDEN>;
    intent2: Intent2 = Linear<HIDDEN, HIDDEN>;
    intent3: Intent3 = Linear<HIDDEN, HIDDEN>;
    intent_out: IntentOut = Linear<HIDDEN, ACTIONS>;
    merge_h: MergeH = Linear<HIDDEN, HIDDEN>;
    merge_p: MergeP = UnbiasedLinear<ACTIONS, HIDDEN>;
    query: Query = Linear<HIDDEN, HIDDEN>;
    key: Key = Linear<HIDDEN, HIDDEN>;
    value: Value = Linear<HIDDEN, HIDDEN>;
    fc1_own: Fc1Own = Linear<HIDDEN, TRUNK>;
    fc1_ctx: Fc1Ctx = UnbiasedLinear<HIDDEN, TRUNK>;
    fc2: Fc2 = Linear<TRUNK, TRUNK>;
    policy: Policy = Linear<TRUNK, ACTIONS>;
    value_head: ValueHead = Linear<TRUNK, 1>;
}
