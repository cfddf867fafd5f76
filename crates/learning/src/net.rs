//! The MAASA network (the paper's Fig. 1–2) and D2MAV-A, the same network
//! without the intent head, in dfdx.
//!
//! ```text
//! ownship (B, 8)  ─ Linear 128 ─ Linear 128 ────────────────┬──────────── query ─┐
//! intruders (B·K, 10) ─ Linear 128 ─ Linear 128 ─┬─────────┐ │                    │
//!            intent (MAASA): 3 × Linear 128 ─ Linear 3 ─ softmax ─┤              attention ─ pooled (B, 128)
//!                                     [h, p] ─ Linear 128 ─ keys, values ──────────┘
//! [ownship 128, pooled 128] ─ Linear 256 ─ Linear 256 ─┬─ policy (3)
//!                                                      └─ value (1)
//! ```
//!
//! Every layer but the attention projections and the output heads is
//! followed by a leaky ReLU of slope [`LEAKY_SLOPE`]. Intruders run as one
//! flat `(B·K, F)` batch (dfdx loops over the batch of 3-D matmuls). A layer on
//! a concatenation `[a, b]` is written as `W_a·a + W_b·b` (the same affine map
//! as one Linear on the concatenated vector), which avoids realising the
//! concatenation's runtime width. Attention is scaled dot-product with one
//! query per ownship; padded intruder slots get a score of −10⁹ and their
//! weight is then multiplied by the mask, so padding never gets weight and an
//! ownship with no intruder pools to zero.

use agents::{INTRUDER_FEATURES, OWNSHIP_FEATURES};
use dfdx::nn::modules::{Linear, Module, ModuleVisitor, TensorCollection, UnbiasedLinear};
use dfdx::prelude::*;
use serde::{Deserialize, Serialize};

/// The leaky ReLU slope (the paper's Table I).
pub const LEAKY_SLOPE: f32 = 0.2;
/// Width of the preprocessing, intent and attention layers.
pub const HIDDEN: usize = 128;
/// Width of the two layers before the heads.
pub const TRUNK: usize = 256;
/// Number of actions.
pub const ACTIONS: usize = 3;
/// Score given to padded intruder slots before the softmax.
const MASKED_SCORE: f32 = -1e9;

/// Which of the two networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Framework {
    /// With the intent head, trained jointly with the cross-entropy loss.
    Maasa,
    /// Without it (L_CE = 0).
    D2mavA,
}

impl Framework {
    /// Whether the network has and trains an intent head.
    pub fn has_intent(self) -> bool {
        self == Framework::Maasa
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Framework::Maasa => "maasa",
            Framework::D2mavA => "d2mav-a",
        }
    }
}

/// The weights of one model (one reward function). D2MAV-A leaves the intent
/// and merge layers unused.
#[derive(Debug, Clone)]
pub struct Network<E: Dtype, D: Device<E>> {
    own1: Linear<OWNSHIP_FEATURES, HIDDEN, E, D>,
    own2: Linear<HIDDEN, HIDDEN, E, D>,
    int1: Linear<INTRUDER_FEATURES, HIDDEN, E, D>,
    int2: Linear<HIDDEN, HIDDEN, E, D>,
    intent1: Linear<HIDDEN, HIDDEN, E, D>,
    intent2: Linear<HIDDEN, HIDDEN, E, D>,
    intent3: Linear<HIDDEN, HIDDEN, E, D>,
    intent_out: Linear<HIDDEN, ACTIONS, E, D>,
    merge_h: Linear<HIDDEN, HIDDEN, E, D>,
    merge_p: UnbiasedLinear<ACTIONS, HIDDEN, E, D>,
    query: Linear<HIDDEN, HIDDEN, E, D>,
    key: Linear<HIDDEN, HIDDEN, E, D>,
    value: Linear<HIDDEN, HIDDEN, E, D>,
    fc1_own: Linear<HIDDEN, TRUNK, E, D>,
    fc1_ctx: UnbiasedLinear<HIDDEN, TRUNK, E, D>,
    fc2: Linear<TRUNK, TRUNK, E, D>,
    policy: Linear<TRUNK, ACTIONS, E, D>,
    value_head: Linear<TRUNK, 1, E, D>,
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
            (
                (
                    Self::module("own1", |s| &s.own1, |s| &mut s.own1),
                    Self::module("own2", |s| &s.own2, |s| &mut s.own2),
                    Self::module("int1", |s| &s.int1, |s| &mut s.int1),
                    Self::module("int2", |s| &s.int2, |s| &mut s.int2),
                    Self::module("intent1", |s| &s.intent1, |s| &mut s.intent1),
                    Self::module("intent2", |s| &s.intent2, |s| &mut s.intent2),
                ),
                (
                    Self::module("intent3", |s| &s.intent3, |s| &mut s.intent3),
                    Self::module("intent_out", |s| &s.intent_out, |s| &mut s.intent_out),
                    Self::module("merge_h", |s| &s.merge_h, |s| &mut s.merge_h),
                    Self::module("merge_p", |s| &s.merge_p, |s| &mut s.merge_p),
                    Self::module("query", |s| &s.query, |s| &mut s.query),
                    Self::module("key", |s| &s.key, |s| &mut s.key),
                ),
                (
                    Self::module("value", |s| &s.value, |s| &mut s.value),
                    Self::module("fc1_own", |s| &s.fc1_own, |s| &mut s.fc1_own),
                    Self::module("fc1_ctx", |s| &s.fc1_ctx, |s| &mut s.fc1_ctx),
                    Self::module("fc2", |s| &s.fc2, |s| &mut s.fc2),
                    Self::module("policy", |s| &s.policy, |s| &mut s.policy),
                    Self::module("value_head", |s| &s.value_head, |s| &mut s.value_head),
                ),
            ),
            |(
                (own1, own2, int1, int2, intent1, intent2),
                (intent3, intent_out, merge_h, merge_p, query, key),
                (value, fc1_own, fc1_ctx, fc2, policy, value_head),
            )| Network {
                own1,
                own2,
                int1,
                int2,
                intent1,
                intent2,
                intent3,
                intent_out,
                merge_h,
                merge_p,
                query,
                key,
                value,
                fc1_own,
                fc1_ctx,
                fc2,
                policy,
                value_head,
            },
        )
    }
}

/// A minibatch of observations: `b` ownships, each with `k` intruder slots
/// (padded; `mask` is 1 for a real intruder, 0 for padding).
#[derive(Debug, Clone)]
pub struct NetInput<D: Device<f32>> {
    /// Ownship rows, (b, 8).
    pub own: Tensor<(usize, Const<OWNSHIP_FEATURES>), f32, D>,
    /// Intruder rows, (b·k, 10), ownship-major.
    pub intruders: Tensor<(usize, Const<INTRUDER_FEATURES>), f32, D>,
    /// (b, k).
    pub mask: Tensor<(usize, usize), f32, D>,
}

impl<D: Device<f32>> NetInput<D> {
    /// Ownships in the batch.
    pub fn batch(&self) -> usize {
        self.own.shape().0
    }

    /// Intruder slots per ownship.
    pub fn slots(&self) -> usize {
        self.mask.shape().1
    }
}

/// The network's outputs.
pub struct NetOutput<D: Device<f32>, T: Tape<f32, D>> {
    /// Policy logits, (b, 3).
    pub logits: Tensor<(usize, Const<ACTIONS>), f32, D, T>,
    /// State values, (b,).
    pub value: Tensor<(usize,), f32, D, T>,
    /// Intent logits per intruder slot (MAASA only), (b·k, 3).
    pub intent: Option<Tensor<(usize, Const<ACTIONS>), f32, D, T>>,
}

fn leaky<S: Shape, D: Device<f32>, T: Tape<f32, D>>(x: Tensor<S, f32, D, T>) -> Tensor<S, f32, D, T> {
    // slope·x + (1 − slope)·relu(x): two cheap element-wise passes in dfdx.
    let linear = x.retaped::<T>() * LEAKY_SLOPE;
    linear + x.relu() * (1.0 - LEAKY_SLOPE)
}

impl<D: Device<f32>> Network<f32, D> {
    /// A freshly initialised network (dfdx's default uniform initialisation).
    pub fn new(dev: &D) -> Self {
        Self::build(dev)
    }

    /// The forward pass. `T` is `NoneTape` for inference and `OwnedTape` for training.
    pub fn forward<T: Tape<f32, D> + Merge<T>>(
        &self,
        x: &NetInput<D>,
        framework: Framework,
        tape: T,
    ) -> NetOutput<D, T> {
        let (b, k) = (x.batch(), x.slots());
        let own = leaky(self.own2.forward(leaky(self.own1.forward(x.own.clone().put_tape(tape)))));
        let h = leaky(self.int2.forward(leaky(self.int1.forward(x.intruders.retaped::<T>()))));
        let (h, intent) = if framework.has_intent() {
            let z = leaky(self.intent1.forward(h.retaped::<T>()));
            let z = leaky(self.intent2.forward(z));
            let z = leaky(self.intent3.forward(z));
            let logits = self.intent_out.forward(z);
            let probs = logits.retaped::<T>().softmax::<Axis<1>>();
            let merged = leaky(self.merge_h.forward(h) + self.merge_p.forward(probs));
            (merged, Some(logits))
        } else {
            (h, None)
        };
        let shape3 = (b, k, Const::<HIDDEN>);
        let keys = self.key.forward(h.retaped::<T>()).reshape_like(&shape3);
        let values = self.value.forward(h).reshape_like(&shape3);
        let query = self.query.forward(own.retaped::<T>()).broadcast_like::<_, Axis<1>>(&shape3);
        let scale = 1.0 / (HIDDEN as f32).sqrt();
        let scores = (query * keys).sum::<(usize, usize), Axis<2>>() * scale;
        let mask = x.mask.clone();
        let penalty = (mask.clone() - 1.0) * (-MASKED_SCORE);
        let weights = (scores + penalty).softmax::<Axis<1>>() * mask;
        let pooled =
            (weights.broadcast_like::<_, Axis<2>>(&shape3) * values).sum::<(usize, Const<HIDDEN>), Axis<1>>();
        let trunk = leaky(self.fc1_own.forward(own) + self.fc1_ctx.forward(pooled));
        let trunk = leaky(self.fc2.forward(trunk));
        let value = self.value_head.forward(trunk.retaped::<T>()).reshape_like(&(b,));
        let logits = self.policy.forward(trunk);
        NetOutput { logits, value, intent }
    }
}
