//! Padding ragged observation rows into the network's dense input, and
//! batched inference.

use crate::net::{Framework, NetInput, ACTIONS};
use crate::params::CpuNet;
use agents::{ModelBatch, INTRUDER_FEATURES, OWNSHIP_FEATURES};
use dfdx::prelude::*;

/// Builds a [`NetInput`] from `n` ownships: `own(i)` is ownship `i`'s row and
/// `intruders(i)` its intruder rows (flat, a multiple of the row width).
/// Slots are padded to the most intruders of any ownship (at least 1, so an
/// ownship with none still has a masked slot).
pub fn pad<'a>(
    dev: &Cpu,
    n: usize,
    own: impl Fn(usize) -> &'a [f32],
    intruders: impl Fn(usize) -> &'a [f32],
) -> NetInput<Cpu> {
    let k = (0..n).map(|i| intruders(i).len() / INTRUDER_FEATURES).max().unwrap_or(0).max(1);
    let mut o = Vec::with_capacity(n * OWNSHIP_FEATURES);
    let mut x = vec![0.0f32; n * k * INTRUDER_FEATURES];
    let mut m = vec![0.0f32; n * k];
    for i in 0..n {
        o.extend_from_slice(own(i));
        let rows = intruders(i);
        let start = i * k * INTRUDER_FEATURES;
        x[start..start + rows.len()].copy_from_slice(rows);
        m[i * k..i * k + rows.len() / INTRUDER_FEATURES].fill(1.0);
    }
    NetInput {
        own: dev.tensor_from_vec(o, (n, Const)),
        intruders: dev.tensor_from_vec(x, (n * k, Const)),
        mask: dev.tensor_from_vec(m, (n, k)),
    }
}

/// The input for one model's agents at one step.
pub fn input_of(dev: &Cpu, batch: &ModelBatch) -> NetInput<Cpu> {
    pad(
        dev,
        batch.len(),
        |i| batch.ownship_row(i),
        |i| {
            let r = batch.intruder_range(i);
            &batch.intruders[r.start * INTRUDER_FEATURES..r.end * INTRUDER_FEATURES]
        },
    )
}

/// Action distributions, state values and (MAASA) intent distributions per
/// intruder slot of one batch, without a tape.
pub struct Inference {
    /// (decelerate, hold, accelerate) per agent.
    pub probs: Vec<[f32; ACTIONS]>,
    /// Value per agent.
    pub values: Vec<f32>,
    /// Predicted intruder distributions, per agent and slot (padded), if MAASA.
    pub intent: Option<Vec<[f32; ACTIONS]>>,
    /// Slots per agent in `intent`.
    pub slots: usize,
}

/// Runs `net` on `input`.
pub fn infer(net: &CpuNet, framework: Framework, input: &NetInput<Cpu>) -> Inference {
    let out = net.forward(input, framework, NoneTape);
    let to_rows = |v: Vec<f32>| v.chunks_exact(ACTIONS).map(|c| [c[0], c[1], c[2]]).collect::<Vec<_>>();
    Inference {
        probs: to_rows(out.logits.softmax::<Axis<1>>().as_vec()),
        values: out.value.as_vec(),
        intent: out.intent.map(|t| to_rows(t.softmax::<Axis<1>>().as_vec())),
        slots: input.slots(),
    }
}
