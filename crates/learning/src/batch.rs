//! Gathering observation rows into the network's (ragged) input, and
//! batched inference.

use crate::net::{Framework, NetInput, ACTIONS};
use crate::params::CpuNet;
use agents::{ModelBatch, INTRUDER_FEATURES, OWNSHIP_FEATURES};
use dfdx::prelude::*;

/// Builds a [`NetInput`] from `n` ownships: `own(i)` is ownship `i`'s row and
/// `intruders(i)` its intruder rows (flat, a multiple of the row width).
pub fn gather<'a>(
    dev: &Cpu,
    n: usize,
    own: impl Fn(usize) -> &'a [f32],
    intruders: impl Fn(usize) -> &'a [f32],
) -> NetInput {
    let mut o = Vec::with_capacity(n * OWNSHIP_FEATURES);
    let mut x = Vec::new();
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0u32);
    for i in 0..n {
        o.extend_from_slice(own(i));
        x.extend_from_slice(intruders(i));
        offsets.push((x.len() / INTRUDER_FEATURES) as u32);
    }
    let rows = x.len() / INTRUDER_FEATURES;
    NetInput {
        own: dev.tensor_from_vec(o, (n, Const)),
        intruders: dev.tensor_from_vec(x, (rows, Const)),
        offsets,
    }
}

/// The input for the agents of several batches of one model, in order
/// (one batch per environment played in lockstep).
pub fn input_of<'a>(dev: &Cpu, batches: impl IntoIterator<Item = &'a ModelBatch>) -> NetInput {
    let (mut o, mut x, mut offsets) = (Vec::new(), Vec::new(), vec![0u32]);
    for b in batches {
        let base = (x.len() / INTRUDER_FEATURES) as u32;
        o.extend_from_slice(&b.ownship);
        x.extend_from_slice(&b.intruders);
        offsets.extend(b.offsets.iter().skip(1).map(|r| r + base));
    }
    let (n, rows) = (o.len() / OWNSHIP_FEATURES, x.len() / INTRUDER_FEATURES);
    NetInput { own: dev.tensor_from_vec(o, (n, Const)), intruders: dev.tensor_from_vec(x, (rows, Const)), offsets }
}

/// Action distributions, state values and (MAASA) intent distributions of
/// one batch, without a tape.
pub struct Inference {
    /// (decelerate, hold, accelerate) per agent.
    pub probs: Vec<[f32; ACTIONS]>,
    /// Value per agent.
    pub values: Vec<f32>,
    /// Predicted distribution of each intruder row (same rows as the input), if MAASA.
    pub intent: Option<Vec<[f32; ACTIONS]>>,
}

/// Runs `net` on `input`.
pub fn infer(net: &CpuNet, framework: Framework, input: &NetInput) -> Inference {
    let out = net.forward(input, framework, NoneTape);
    let to_rows = |v: Vec<f32>| v.chunks_exact(ACTIONS).map(|c| [c[0], c[1], c[2]]).collect::<Vec<_>>();
    Inference {
        probs: to_rows(out.logits.softmax::<Axis<1>>().as_vec()),
        values: out.value.as_vec(),
        intent: match out.intent {
            Some(t) => Some(to_rows(t.softmax::<Axis<1>>().as_vec())),
            None => framework.has_intent().then(Vec::new),
        },
    }
}
