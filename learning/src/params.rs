//! Whole-network operations over every parameter tensor, by name: the Adam
//! step with global gradient-norm clipping (dfdx's Adam kernel, with the
//! moments kept here so that checkpoints can hold them), orthogonal
//! initialisation, and export/import of values for checkpoints.

use crate::net::Network;
use dfdx::nn::tensor_collection::{
    RecursiveWalker, ScalarOptions, TensorCollection, TensorOptions, TensorVisitor, ViewTensorMut,
    ViewTensorName,
};
use dfdx::optim::AdamConfig;
use dfdx::prelude::*;
use rand::Rng;
use rand_distr::StandardNormal;
use std::collections::BTreeMap;

/// The network type trained here (dfdx's CPU device).
pub type CpuNet = Network<f32, Cpu>;
/// Gradients of a [`CpuNet`].
pub type CpuGrads = Gradients<f32, Cpu>;

/// Named parameter values, in a stable order.
pub type NamedValues = BTreeMap<String, (Vec<usize>, Vec<f32>)>;

enum ParamOp<'a> {
    SquaredNorm(&'a mut CpuGrads, &'a mut f64),
    Scale(&'a mut CpuGrads, f32),
    Adam { cfg: &'a AdamConfig, t: i32, grads: &'a mut CpuGrads, m1: &'a mut CpuGrads, m2: &'a mut CpuGrads },
    Export(&'a mut NamedValues),
    ExportMoments(&'a mut CpuGrads, &'a mut NamedValues),
    Import(&'a NamedValues, &'a mut Vec<String>),
    ImportMoments(&'a mut CpuGrads, &'a NamedValues, &'a mut Vec<String>),
    Orthogonal(&'a mut dyn rand::RngCore),
    Glorot(&'a mut dyn rand::RngCore),
}

struct ParamVisitor<'a>(ParamOp<'a>);

impl TensorVisitor<f32, Cpu> for ParamVisitor<'_> {
    type Viewer = (ViewTensorMut, ViewTensorName);
    type Err = <Cpu as HasErr>::Err;
    type E2 = f32;
    type D2 = Cpu;

    fn visit<S: Shape>(
        &mut self,
        _opts: TensorOptions<S, f32, Cpu>,
        (t, name): (&mut Tensor<S, f32, Cpu>, String),
    ) -> Result<Option<Tensor<S, f32, Cpu>>, Self::Err> {
        match &mut self.0 {
            ParamOp::SquaredNorm(grads, sum) => {
                **sum += grads.get_or_alloc_mut(t)?.iter().map(|g| (*g as f64).powi(2)).sum::<f64>();
            }
            ParamOp::Scale(grads, k) => grads.get_or_alloc_mut(t)?.iter_mut().for_each(|g| *g *= *k),
            ParamOp::Adam { cfg, t: step, grads, m1, m2 } => {
                let g = grads.get_or_alloc_mut(t)?;
                cfg.try_update(*step, t, m1.get_or_alloc_mut(t)?, m2.get_or_alloc_mut(t)?, g)?;
            }
            ParamOp::Export(out) => {
                out.insert(name, (t.shape().concrete().into(), t.as_vec()));
            }
            ParamOp::ExportMoments(m, out) => {
                out.insert(name, (t.shape().concrete().into(), m.get_or_alloc_mut(t)?.to_vec()));
            }
            ParamOp::Import(values, missing) => match values.get(&name) {
                Some((shape, v)) if shape.as_slice() == t.shape().concrete().as_ref() => t.copy_from(v),
                _ => missing.push(name),
            },
            ParamOp::ImportMoments(m, values, missing) => match values.get(&name) {
                Some((shape, v)) if shape.as_slice() == t.shape().concrete().as_ref() => {
                    m.get_or_alloc_mut(t)?.copy_from_slice(v);
                }
                _ => missing.push(name),
            },
            ParamOp::Orthogonal(rng) => orthogonal(t, &name, &mut **rng),
            ParamOp::Glorot(rng) => glorot(t, &mut **rng),
        }
        Ok(None)
    }

    fn visit_scalar<N: num_traits::NumCast>(
        &mut self,
        opts: ScalarOptions<N>,
        _: (&mut N, String),
    ) -> Result<Option<N>, Self::Err> {
        Ok(Some(opts.default))
    }
}

fn walk(net: &mut CpuNet, op: ParamOp<'_>) {
    let mut w = ParamVisitor(op);
    CpuNet::iter_tensors(&mut RecursiveWalker { m: (net, String::new()), f: &mut w })
        .expect("CPU tensor operations do not fail");
}

/// CleanRL's initialisation: orthogonal weights with gain √2 in hidden
/// layers, 0.01 for the policy head, 1 for the value and intent heads; zero biases.
fn orthogonal<S: Shape>(t: &mut Tensor<S, f32, Cpu>, name: &str, rng: &mut dyn rand::RngCore) {
    let dims = t.shape().concrete();
    let dims = dims.as_ref();
    if dims.len() != 2 {
        t.copy_from(&vec![0.0; t.shape().num_elements()]);
        return;
    }
    let (rows, cols) = (dims[0], dims[1]);
    let gain = if name.starts_with("policy") {
        0.01
    } else if name.starts_with("value_head") || name.starts_with("intent_out") {
        1.0
    } else {
        std::f64::consts::SQRT_2
    };
    // QR of a Gaussian matrix taller than wide; Q's columns are orthonormal.
    let (tall, wide) = (rows.max(cols), rows.min(cols));
    let g = nalgebra::DMatrix::<f64>::from_fn(tall, wide, |_, _| rng.sample(StandardNormal));
    let qr = g.qr();
    let (mut q, r) = (qr.q(), qr.r());
    // Sign correction makes the distribution uniform (Mezzadri 2007).
    for j in 0..wide {
        if r[(j, j)] < 0.0 {
            q.column_mut(j).neg_mut();
        }
    }
    let mut out = vec![0.0f32; rows * cols];
    for i in 0..rows {
        for j in 0..cols {
            let v = if rows >= cols { q[(i, j)] } else { q[(j, i)] };
            // f64 → f32 rounds (weights are f32; the factorisation runs in f64).
            #[allow(clippy::cast_possible_truncation)]
            let w = (gain * v) as f32;
            out[i * cols + j] = w;
        }
    }
    t.copy_from(&out);
}

/// Re-initialises every parameter orthogonally (CleanRL's gains: √2 in hidden layers, 0.01 for the policy head, 1 for the value and intent heads; zero biases).
pub fn orthogonal_init(net: &mut CpuNet, rng: &mut impl Rng) {
    walk(net, ParamOp::Orthogonal(rng));
}

/// Re-initialises every parameter the way the paper's authors' Keras code
/// does: Glorot-uniform weights, `U(±√(6 / (fan_in + fan_out)))`, zero biases.
pub fn glorot_init(net: &mut CpuNet, rng: &mut impl Rng) {
    walk(net, ParamOp::Glorot(rng));
}

fn glorot<S: Shape>(t: &mut Tensor<S, f32, Cpu>, rng: &mut dyn rand::RngCore) {
    let dims = t.shape().concrete();
    let dims = dims.as_ref();
    if dims.len() != 2 {
        t.copy_from(&vec![0.0; t.shape().num_elements()]);
        return;
    }
    let limit = (6.0 / (dims[0] + dims[1]) as f64).sqrt();
    // f64 → f32 rounds: drawn in f64 as the authors' Glorot, stored as f32 weights.
    #[allow(clippy::cast_possible_truncation)]
    let out: Vec<f32> = (0..dims[0] * dims[1]).map(|_| rng.gen_range(-limit..limit) as f32).collect();
    t.copy_from(&out);
}

/// Every parameter's shape and values, by name.
pub fn export(net: &mut CpuNet) -> NamedValues {
    let mut out = NamedValues::new();
    walk(net, ParamOp::Export(&mut out));
    out
}

/// Sets every parameter from `values`; returns the names that were missing
/// or had the wrong shape (nothing is changed for those).
pub fn import(net: &mut CpuNet, values: &NamedValues) -> Vec<String> {
    let mut missing = Vec::new();
    walk(net, ParamOp::Import(values, &mut missing));
    missing
}

/// Adam (dfdx's kernel) with global gradient-norm clipping, its moments kept
/// here so checkpoints can save and restore them.
#[derive(Debug, Clone)]
pub struct Adam {
    /// Learning rate, betas, epsilon.
    pub cfg: AdamConfig,
    /// Clip the global gradient norm to this, if set.
    pub max_grad_norm: Option<f32>,
    t: i32,
    m1: CpuGrads,
    m2: CpuGrads,
}

impl Adam {
    /// A fresh optimiser.
    pub fn new(cfg: AdamConfig, max_grad_norm: Option<f32>) -> Self {
        Self { cfg, max_grad_norm, t: 0, m1: Gradients::leaky(), m2: Gradients::leaky() }
    }

    /// Updates taken so far.
    pub fn steps(&self) -> i32 {
        self.t
    }

    /// One update from `grads`; returns the global gradient norm before clipping.
    pub fn step(&mut self, net: &mut CpuNet, grads: &mut CpuGrads) -> f32 {
        let mut sum = 0.0;
        walk(net, ParamOp::SquaredNorm(grads, &mut sum));
        // Summed in f64 for accuracy; the norm is compared with an f32 limit.
        #[allow(clippy::cast_possible_truncation)]
        let norm = sum.sqrt() as f32;
        if let Some(max) = self.max_grad_norm {
            if norm > max {
                walk(net, ParamOp::Scale(grads, max / (norm + 1e-6)));
            }
        }
        self.t += 1;
        walk(net, ParamOp::Adam { cfg: &self.cfg, t: self.t, grads, m1: &mut self.m1, m2: &mut self.m2 });
        norm
    }

    /// The moments and step count, for a checkpoint.
    pub fn export(&mut self, net: &mut CpuNet) -> (i32, NamedValues, NamedValues) {
        let (mut a, mut b) = (NamedValues::new(), NamedValues::new());
        walk(net, ParamOp::ExportMoments(&mut self.m1, &mut a));
        walk(net, ParamOp::ExportMoments(&mut self.m2, &mut b));
        (self.t, a, b)
    }

    /// Restores moments and step count; returns missing or mis-shaped names.
    pub fn import(&mut self, net: &mut CpuNet, t: i32, m1: &NamedValues, m2: &NamedValues) -> Vec<String> {
        self.t = t;
        let mut missing = Vec::new();
        walk(net, ParamOp::ImportMoments(&mut self.m1, m1, &mut missing));
        walk(net, ParamOp::ImportMoments(&mut self.m2, m2, &mut missing));
        missing
    }
}
