//! Gathering sampled observation rows into the network's (ragged) input
//! for training.

use crate::net::NetInput;
use agents::{INTRUDER_FEATURES, OWNSHIP_FEATURES};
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
