//! Gathering sampled observation rows into the network's (ragged) input
//! for training.

use crate::net::NetInput;
use agents::ObsRows;
use dfdx::prelude::*;

/// Builds a [`NetInput`] from ownships `pick` of `rows`, in that order.
pub fn gather(dev: &Cpu, rows: &ObsRows, pick: &[usize]) -> NetInput {
    let mut out = ObsRows::default();
    for &k in pick {
        out.push(rows.own_row(k), rows.intruders_of(k));
    }
    let (n, intruders) = (out.len(), out.intruder_count());
    NetInput {
        own: dev.tensor_from_vec(out.own, (n, Const)),
        intruders: dev.tensor_from_vec(out.intruders, (intruders, Const)),
        offsets: out.offsets,
    }
}
