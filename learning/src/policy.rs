//! A trained model as an [`agents::Policy`].

use crate::arch::Framework;
use crate::checkpoint::{load, CheckpointError};
use crate::infer::{InferenceNet, Workspace};
use crate::net::Network;
use crate::params::CpuNet;
use crate::rollout::sample;
use agents::{ModelBatch, Normalisation, Policy};
use airspace::SpeedAdvisory;
use dfdx::prelude::*;
use kernels::{Precision, PrecisionUnavailable};
use rand::RngCore;
use std::path::Path;
use std::sync::Arc;

/// One model of a checkpoint, acting by sampling its policy (or greedily).
pub struct LearnedPolicy {
    net: Arc<InferenceNet>,
    model: usize,
    /// Take the most likely advisory instead of sampling.
    pub greedy: bool,
    /// The last batch's intent predictions, one per intruder row.
    last_intent: Option<Vec<[f32; 3]>>,
    ws: Workspace,
}

impl Clone for LearnedPolicy {
    /// Shares the weights; gets its own buffers.
    fn clone(&self) -> Self {
        Self { greedy: self.greedy, ..Self::new(self.net.clone(), self.model) }
    }
}

impl LearnedPolicy {
    /// A policy from frozen weights, acting as model `model`.
    pub fn new(net: Arc<InferenceNet>, model: usize) -> Self {
        Self { net, model, greedy: false, last_intent: None, ws: Workspace::default() }
    }

    /// The same policy, its network run in `precision`.
    pub fn with_precision(self, precision: Precision) -> Result<Self, PrecisionUnavailable> {
        let net = Arc::new(InferenceNet::clone(&self.net).with_precision(precision)?);
        Ok(Self { net, ..self })
    }

    /// A policy from a network.
    pub fn from_net(net: &CpuNet, framework: Framework, model: usize) -> Self {
        Self::new(Arc::new(InferenceNet::new(net, framework)), model)
    }

    /// The frozen network it acts with.
    pub fn network(&self) -> &InferenceNet {
        &self.net
    }

    /// One policy per model of the checkpoint at `path`.
    pub fn load_all(path: &Path) -> Result<Vec<LearnedPolicy>, CheckpointError> {
        let ckpt = load(path)?;
        let dev = Cpu::default();
        (0..ckpt.meta.reward_functions.len())
            .map(|m| {
                let mut net = Network::new(&dev).with_attention(ckpt.meta.attention);
                ckpt.restore_net(m, &mut net, path)?;
                Ok(LearnedPolicy::from_net(&net, ckpt.meta.framework, m))
            })
            .collect()
    }
}

impl Policy for LearnedPolicy {
    fn name(&self) -> String {
        format!("{}-model{}", self.net.framework().name(), self.model)
    }

    fn act(
        &mut self,
        batch: &ModelBatch,
        _norm: &Normalisation,
        rng: &mut dyn RngCore,
        actions: &mut [SpeedAdvisory],
        probs: Option<&mut [[f32; 3]]>,
    ) -> bool {
        if batch.is_empty() {
            self.last_intent = None;
            return probs.is_some();
        }
        let out = self.net.infer(&batch.rows, &mut self.ws);
        match out.intent {
            Some(intent) => {
                // Reuse the last batch's buffer.
                let last = self.last_intent.get_or_insert_with(Vec::new);
                last.clear();
                last.extend_from_slice(intent);
            }
            None => self.last_intent = None,
        }
        for (a, p) in actions.iter_mut().zip(out.probs) {
            let i = if self.greedy {
                (0..3).max_by(|&x, &y| p[x].total_cmp(&p[y])).expect("three actions")
            } else {
                sample(p, rng)
            };
            *a = SpeedAdvisory::ALL[i];
        }
        if let Some(dst) = probs {
            dst.copy_from_slice(out.probs);
            return true;
        }
        false
    }

    fn predicted_intent(&self, _batch: &ModelBatch, out: &mut Vec<[f32; 3]>) -> bool {
        let Some(intent) = &self.last_intent else { return false };
        out.clear();
        out.extend_from_slice(intent);
        true
    }
}
