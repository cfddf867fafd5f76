//! Tape-free batched inference: a network's weights frozen into plain
//! arrays ([`InferenceNet`]) and run on the same kernels as the fused operations,
//! in reusable buffers ([`Workspace`]), so that acting allocates nothing once
//! the buffers have grown to the largest batch. Rollouts freeze the weights
//! once per update; `tests/net.rs` checks [`InferenceNet::infer`] against
//! [`Network::forward`].
//!
//! ```
//! use dfdx::prelude::*;
//! use agents::ObsRows;
//! use learning::infer::{InferenceNet, Workspace};
//! use learning::{Framework, Network};
//!
//! let net = Network::<f32, Cpu>::new(&Cpu::default());
//! let frozen = InferenceNet::new(&net, Framework::Maasa);
//! // One ownship with one intruder.
//! let mut rows = ObsRows::default();
//! rows.push(&[0.1; 8], &[0.2; 10]);
//! let mut ws = Workspace::default();
//! let out = frozen.infer(&rows, &mut ws);
//! assert!((out.probs[0].iter().sum::<f32>() - 1.0).abs() < 1e-5);
//! assert_eq!(out.intent.map(|i| i.len()), Some(1));
//! ```

use crate::kernels::{
    self, AttentionState, DenseInput, PackedWeight, Precision, PrecisionUnavailable, Segments,
};
use crate::net::{Framework, Network, HIDDEN, LEAKY_SLOPE, TRUNK};
use crate::ops::{read, Attention};
use agents::ObsRows;
use dfdx::nn::modules::{Linear, UnbiasedLinear};
use dfdx::prelude::*;

/// One layer's weights: `w` (outputs × inputs, row-major) and the bias
/// (empty: none), and `wᵀ` packed for bf16 tiles when run in bf16.
#[derive(Debug, Clone)]
struct Layer {
    w: Vec<f32>,
    b: Vec<f32>,
    cols: usize,
    packed: Option<PackedWeight>,
}

impl Layer {
    fn of<const I: usize, const O: usize>(l: &Linear<I, O, f32, Cpu>) -> Self {
        Self { w: read(&l.weight), b: read(&l.bias), cols: I, packed: None }
    }

    fn unbiased<const I: usize, const O: usize>(l: &UnbiasedLinear<I, O, f32, Cpu>) -> Self {
        Self { w: read(&l.weight), b: Vec::new(), cols: I, packed: None }
    }

    fn on<'a>(&'a self, x: &'a [f32]) -> DenseInput<'a> {
        DenseInput { x, w: &self.w, cols: self.cols, packed: self.packed.as_ref() }
    }
}

/// A network's weights, copied out of dfdx, for inference.
#[derive(Debug, Clone)]
pub struct InferenceNet {
    framework: Framework,
    attention: Attention,
    layers: Vec<Layer>,
    precision: Precision,
}

// Indices into `InferenceNet::layers`, in `Network`'s field order.
const OWN1: usize = 0;
const OWN2: usize = 1;
const INT1: usize = 2;
const INT2: usize = 3;
const INTENT: [usize; 3] = [4, 5, 6];
const INTENT_OUT: usize = 7;
const MERGE_H: usize = 8;
const MERGE_P: usize = 9;
const QUERY: usize = 10;
const KEY: usize = 11;
const VALUE: usize = 12;
const FC1_OWN: usize = 13;
const FC1_CTX: usize = 14;
const FC2: usize = 15;
const POLICY: usize = 16;
const VALUE_HEAD: usize = 17;

/// Reusable buffers of [`InferenceNet::infer`].
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    own: [Vec<f32>; 2],
    h: [Vec<f32>; 3],
    intent_logits: Vec<f32>,
    attention: AttentionState,
    pooled: Vec<f32>,
    trunk: [Vec<f32>; 2],
    logits: Vec<f32>,
    values: Vec<f32>,
    probs: Vec<[f32; 3]>,
    intent: Vec<[f32; 3]>,
    /// The two halves of a large batch, each with its own buffers.
    halves: Option<Box<[(ObsRows, Workspace); 2]>>,
}

/// Ownships from which a batch is run as two halves on two threads: one
/// fork per inference costs less than threading each of its ~30 kernels.
const SPLIT_FROM: usize = 32;

/// What [`InferenceNet::infer`] computed, borrowed from its [`Workspace`].
#[derive(Debug, Clone, Copy)]
pub struct Inference<'a> {
    /// (decelerate, hold, accelerate) per ownship.
    pub probs: &'a [[f32; 3]],
    /// Value per ownship.
    pub values: &'a [f32],
    /// Predicted distribution of each intruder row, if MAASA.
    pub intent: Option<&'a [[f32; 3]]>,
}

impl InferenceNet {
    /// Copies the weights of `net`.
    pub fn new(net: &Network<f32, Cpu>, framework: Framework) -> Self {
        let layers = vec![
            Layer::of(&net.own1),
            Layer::of(&net.own2),
            Layer::of(&net.int1),
            Layer::of(&net.int2),
            Layer::of(&net.intent1),
            Layer::of(&net.intent2),
            Layer::of(&net.intent3),
            Layer::of(&net.intent_out),
            Layer::of(&net.merge_h),
            Layer::unbiased(&net.merge_p),
            Layer::of(&net.query),
            Layer::of(&net.key),
            Layer::of(&net.value),
            Layer::of(&net.fc1_own),
            Layer::unbiased(&net.fc1_ctx),
            Layer::of(&net.fc2),
            Layer::of(&net.policy),
            Layer::of(&net.value_head),
        ];
        Self { framework, attention: net.attention(), layers, precision: Precision::F32 }
    }

    /// The same weights, run in `precision` (f32 by default).
    pub fn with_precision(mut self, precision: Precision) -> Result<Self, PrecisionUnavailable> {
        precision.check()?;
        for l in &mut self.layers {
            l.packed = (precision == Precision::Bf16).then(|| kernels::pack_weight(&l.w, l.cols));
        }
        Ok(Self { precision, ..self })
    }

    /// The arithmetic of its products.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// The network's framework.
    pub fn framework(&self) -> Framework {
        self.framework
    }

    /// Action distributions, values and (MAASA) intent distributions of `rows`.
    pub fn infer<'w>(&self, rows: &ObsRows, ws: &'w mut Workspace) -> Inference<'w> {
        let b = rows.len();
        assert_eq!(rows.offsets.len(), b + 1, "ObsRows: one offset per ownship, plus one");
        if b < SPLIT_FROM {
            self.run(rows, ws);
        } else {
            let halves = ws.halves.get_or_insert_with(Default::default);
            let [(ra, wa), (rb, wb)] = &mut **halves;
            // Always split at the middle ownship, so results do not depend on the thread count.
            for (r, range) in [(&mut *ra, 0..b / 2), (&mut *rb, b / 2..b)] {
                r.clear();
                r.extend_from(rows, range);
            }
            rayon::join(|| self.run(ra, wa), || self.run(rb, wb));
            ws.probs.clear();
            ws.values.clear();
            ws.intent.clear();
            for (r, w) in [(&*ra, &*wa), (&*rb, &*wb)] {
                ws.probs.extend_from_slice(&w.probs);
                ws.values.extend_from_slice(&w.values[..r.len()]);
                ws.intent.extend_from_slice(&w.intent);
            }
        }
        Inference {
            probs: &ws.probs,
            values: &ws.values[..b],
            intent: self.framework.has_intent().then_some(ws.intent.as_slice()),
        }
    }

    /// The forward pass of `rows`, leaving its outputs in `ws`.
    fn run(&self, rows: &ObsRows, ws: &mut Workspace) {
        kernels::with_precision(self.precision, || self.run_in_scope(rows, ws));
    }

    fn run_in_scope(&self, rows: &ObsRows, ws: &mut Workspace) {
        let l = &self.layers;
        let (b, offsets) = (rows.len(), rows.offsets.as_slice());
        let n = offsets[b] as usize;
        let leaky = Some(LEAKY_SLOPE);
        let Workspace {
            own, h, intent_logits, attention, pooled, trunk, logits, values, probs, intent, ..
        } = ws;
        let dense = |y: &mut Vec<f32>, rows: usize, inputs: &[DenseInput<'_>], bias: &[f32], slope| {
            kernels::dense(y, rows, inputs, bias, slope, None);
        };
        let [o1, o2] = own;
        dense(o1, b, &[l[OWN1].on(&rows.own)], &l[OWN1].b, leaky);
        dense(o2, b, &[l[OWN2].on(&o1[..b * HIDDEN])], &l[OWN2].b, leaky);
        let [h1, h2, h3] = h;
        dense(h1, n, &[l[INT1].on(&rows.intruders)], &l[INT1].b, leaky);
        dense(h2, n, &[l[INT2].on(&h1[..n * HIDDEN])], &l[INT2].b, leaky);
        let mut keys = &h2[..n * HIDDEN];
        intent.clear();
        if self.framework.has_intent() && n > 0 {
            dense(h1, n, &[l[INTENT[0]].on(&h2[..n * HIDDEN])], &l[INTENT[0]].b, leaky);
            dense(h3, n, &[l[INTENT[1]].on(&h1[..n * HIDDEN])], &l[INTENT[1]].b, leaky);
            dense(h1, n, &[l[INTENT[2]].on(&h3[..n * HIDDEN])], &l[INTENT[2]].b, leaky);
            dense(intent_logits, n, &[l[INTENT_OUT].on(&h1[..n * HIDDEN])], &l[INTENT_OUT].b, None);
            kernels::softmax3(&intent_logits[..n * 3], intent);
            let p = intent.as_flattened();
            dense(h3, n, &[l[MERGE_H].on(&h2[..n * HIDDEN]), l[MERGE_P].on(p)], &l[MERGE_H].b, leaky);
            keys = &h3[..n * HIDDEN];
        }
        let seg = Segments { offsets, d: HIDDEN, scale: self.attention.scale(HIDDEN) };
        let (q, k, v) = (&l[QUERY], &l[KEY], &l[VALUE]);
        let weights = self.attention.weights((&q.w, &q.b), &k.w, (&v.w, &v.b));
        kernels::attention(&o2[..b * HIDDEN], keys, seg, weights, attention, pooled);
        let pooled = &pooled[..b * HIDDEN];
        let [t1, t2] = trunk;
        let own = &o2[..b * HIDDEN];
        dense(t1, b, &[l[FC1_OWN].on(own), l[FC1_CTX].on(pooled)], &l[FC1_OWN].b, leaky);
        dense(t2, b, &[l[FC2].on(&t1[..b * TRUNK])], &l[FC2].b, leaky);
        dense(logits, b, &[l[POLICY].on(&t2[..b * TRUNK])], &l[POLICY].b, None);
        dense(values, b, &[l[VALUE_HEAD].on(&t2[..b * TRUNK])], &l[VALUE_HEAD].b, None);
        kernels::softmax3(&logits[..b * 3], probs);
    }
}
