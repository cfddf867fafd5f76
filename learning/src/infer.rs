//! Tape-free batched inference: a network's weights frozen into plain
//! arrays ([`InferenceNet`]) and the network's one forward pass run on them
//! with the kernels of the fused operations, in reusable buffers
//! ([`Workspace`]), so that acting allocates nothing once the buffers have
//! grown to the largest batch. Rollouts freeze the weights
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

use crate::arch::Framework;
use crate::forward::{forward, Input, Layer, Outputs, Pass};
use crate::net::Network;
use crate::ops::{Activation, Attention, Weights};
use agents::ObsRows;
use dfdx::prelude::*;
use kernels::{
    self, AttentionState, DenseInput, FrozenWeight, Precision, PrecisionUnavailable, Segments, WeightView,
};

/// One layer's weights: `w` (outputs × inputs, row-major), its prepared
/// forms ([`FrozenWeight`]) and the bias (empty: none).
#[derive(Debug, Clone)]
struct FrozenLayer {
    w: Vec<f32>,
    b: Vec<f32>,
    cols: usize,
    frozen: FrozenWeight,
}

impl FrozenLayer {
    fn of(weights: Weights) -> Self {
        let frozen = FrozenWeight::of(&weights.w, weights.cols);
        Self { w: weights.w, b: weights.b, cols: weights.cols, frozen }
    }

    fn weight(&self) -> WeightView<'_> {
        WeightView { w: &self.w, frozen: Some(&self.frozen) }
    }

    fn on<'a>(&'a self, x: &'a [f32], rows: usize) -> DenseInput<'a> {
        DenseInput { x: &x[..rows * self.cols], w: self.weight(), cols: self.cols }
    }
}

/// A network's weights, copied out of dfdx, for inference.
#[derive(Debug, Clone)]
pub struct InferenceNet {
    framework: Framework,
    attention: Attention,
    /// Indexed by [`Layer`].
    layers: Vec<FrozenLayer>,
    precision: Precision,
}

/// Reusable buffers of [`InferenceNet::infer`].
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    pool: Pool,
    attention: AttentionState,
    values: Vec<f32>,
    probs: Vec<[f32; 3]>,
    intent: Vec<[f32; 3]>,
    /// The two halves of a large batch, each with its own buffers.
    halves: Option<Box<[(ObsRows, Workspace); 2]>>,
}

/// The buffers of a forward pass's batches, each counted by its handles and
/// reused once none is left. Slots are handed out in the same order at every
/// call, so once each has grown to the largest batch nothing is allocated.
#[derive(Debug, Clone, Default)]
struct Pool {
    bufs: Vec<Vec<f32>>,
    handles: Vec<u32>,
    free: Vec<usize>,
}

impl Pool {
    /// Every slot free, the lowest handed out first.
    fn reset(&mut self) {
        self.handles.iter_mut().for_each(|h| *h = 0);
        self.free.clear();
        self.free.extend((0..self.bufs.len()).rev());
    }

    /// A free slot, with one handle, its buffer taken out to be written.
    fn take(&mut self) -> (usize, Vec<f32>) {
        let id = self.free.pop().unwrap_or_else(|| {
            self.bufs.push(Vec::new());
            self.handles.push(0);
            self.bufs.len() - 1
        });
        self.handles[id] = 1;
        (id, std::mem::take(&mut self.bufs[id]))
    }

    fn release(&mut self, id: usize) {
        self.handles[id] -= 1;
        if self.handles[id] == 0 {
            self.free.push(id);
        }
    }
}

/// A batch of the frozen pass: slot `id` of the pool, `rows` rows `N` wide.
#[derive(Debug, Clone, Copy)]
struct Slot<const N: usize> {
    id: usize,
    rows: usize,
}

/// The forward pass on frozen weights, in the buffers of a [`Workspace`].
struct Frozen<'a> {
    net: &'a InferenceNet,
    rows: &'a ObsRows,
    pool: &'a mut Pool,
    attention: &'a mut AttentionState,
    /// The intent head's distributions, left here by its softmax.
    intent: &'a mut Vec<[f32; 3]>,
}

/// A layer's input: the network's input data or a slot.
#[derive(Clone, Copy)]
enum Source {
    Data(Input),
    Slot(usize),
}

impl Frozen<'_> {
    fn data(&self, input: Input) -> &[f32] {
        match input {
            Input::Own => &self.rows.own,
            Input::Intruders => &self.rows.intruders,
        }
    }

    /// `act(Σ x·Wᵀ + bias)` of one or two inputs into a fresh slot, the bias the first layer's.
    fn dense(&mut self, rows: usize, inputs: &[(Layer, Source)], act: Activation) -> usize {
        let (id, mut y) = self.pool.take();
        let l = &self.net.layers;
        let x = |s: Source| match s {
            Source::Data(input) => self.data(input),
            Source::Slot(i) => &self.pool.bufs[i],
        };
        let on = |(layer, s): (Layer, Source)| l[layer as usize].on(x(s), rows);
        let bias = &l[inputs[0].0 as usize].b;
        match *inputs {
            [a] => kernels::dense(&mut y, rows, &[on(a)], bias, act.slope(), None),
            [a, b] => kernels::dense(&mut y, rows, &[on(a), on(b)], bias, act.slope(), None),
            _ => unreachable!("a layer has one or two inputs"),
        }
        self.pool.bufs[id] = y;
        id
    }

    /// `layers` in turn from `source` (a slot given up once read).
    fn chain(&mut self, rows: usize, mut source: Source, layers: &[(Layer, Activation)]) -> usize {
        for &(layer, act) in layers {
            let out = self.dense(rows, &[(layer, source)], act);
            if let Source::Slot(i) = source {
                self.pool.release(i);
            }
            source = Source::Slot(out);
        }
        match source {
            Source::Slot(i) => i,
            Source::Data(_) => unreachable!("a stack has a layer"),
        }
    }
}

impl Pass for Frozen<'_> {
    type X<const N: usize> = Slot<N>;

    fn input<const O: usize>(&mut self, input: Input, layers: &[(Layer, Activation)]) -> Slot<O> {
        let rows = match input {
            Input::Own => self.rows.len(),
            Input::Intruders => self.rows.intruder_count(),
        };
        Slot { id: self.chain(rows, Source::Data(input), layers), rows }
    }

    fn stack<const I: usize, const O: usize>(
        &mut self,
        x: Slot<I>,
        layers: &[(Layer, Activation)],
    ) -> Slot<O> {
        Slot { id: self.chain(x.rows, Source::Slot(x.id), layers), rows: x.rows }
    }

    fn pair<const IA: usize, const IB: usize, const O: usize>(
        &mut self,
        (la, a): (Layer, Slot<IA>),
        (lb, b): (Layer, Slot<IB>),
        act: Activation,
    ) -> Slot<O> {
        let id = self.dense(a.rows, &[(la, Source::Slot(a.id)), (lb, Source::Slot(b.id))], act);
        self.pool.release(a.id);
        self.pool.release(b.id);
        Slot { id, rows: a.rows }
    }

    fn softmax<const N: usize>(&mut self, x: &Slot<N>) -> Slot<N> {
        assert_eq!(N, 3, "the frozen softmax is over the three advisories");
        kernels::softmax3(&self.pool.bufs[x.id][..x.rows * 3], self.intent);
        let (id, mut y) = self.pool.take();
        y.clear();
        y.extend_from_slice(self.intent.as_flattened());
        self.pool.bufs[id] = y;
        Slot { id, rows: x.rows }
    }

    fn attention<const D: usize>(&mut self, own: Slot<D>, h: Slot<D>) -> Slot<D> {
        let (id, mut y) = self.pool.take();
        let (net, l) = (self.net, &self.net.layers);
        let seg = Segments { offsets: &self.rows.offsets, d: D, scale: net.attention.scale(D) };
        let [q, k, v] = [Layer::Query, Layer::Key, Layer::Value].map(|x| &l[x as usize]);
        let weights = net.attention.weights((q.weight(), &q.b), &k.w, (v.weight(), &v.b));
        let (own_x, h_x) = (&self.pool.bufs[own.id][..own.rows * D], &self.pool.bufs[h.id][..h.rows * D]);
        kernels::attention(own_x, h_x, seg, weights, self.attention, &mut y);
        self.pool.bufs[id] = y;
        self.pool.release(own.id);
        self.pool.release(h.id);
        Slot { id, rows: own.rows }
    }

    fn branch<const N: usize>(&mut self, x: &Slot<N>) -> Slot<N> {
        self.pool.handles[x.id] += 1;
        *x
    }

    fn intruder_rows(&self) -> usize {
        self.rows.intruder_count()
    }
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
        let layers = Layer::ALL.iter().map(|&l| FrozenLayer::of(net.weights(l))).collect();
        Self { framework, attention: net.attention(), layers, precision: Precision::F32 }
    }

    /// The same weights, run in `precision` (f32 by default).
    pub fn with_precision(mut self, precision: Precision) -> Result<Self, PrecisionUnavailable> {
        precision.check()?;
        for l in &mut self.layers {
            l.frozen.set_precision(&l.w, l.cols, precision);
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
        let Workspace { pool, attention, values, probs, intent, .. } = ws;
        pool.reset();
        intent.clear();
        let mut pass = Frozen { net: self, rows, pool, attention, intent };
        let Outputs { logits, value, intent: _ } = forward(&mut pass, self.framework);
        let b = rows.len();
        kernels::softmax3(&pass.pool.bufs[logits.id][..b * 3], probs);
        values.clear();
        values.extend_from_slice(&pass.pool.bufs[value.id][..b]);
    }
}
