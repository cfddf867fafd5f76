//! PPO with GAE and the joint loss `L = Lπ + c_v·Lv + c_ce·L_CE` (the
//! paper's eq. 4–9), one model at a time. Every hyperparameter is a named
//! field of [`PpoConfig`]; the defaults are the paper's Table I where it
//! gives one, CleanRL's otherwise.

use crate::arch::Framework;
use crate::batch::gather;
use crate::params::{Adam, CpuGrads, CpuNet};
use crate::rollout::Samples;
use dfdx::prelude::*;
use kernels::{with_precision, Precision};
use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// PPO settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PpoConfig {
    /// Adam learning rate (Table I: 1e-4).
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run.
    pub anneal_lr: bool,
    /// Discount γ (Table I: 0.99).
    pub gamma: f32,
    /// GAE λ (Table I: 0.95).
    pub gae_lambda: f32,
    /// PPO ratio clip ε (Table I: 0.4).
    pub clip_coef: f32,
    /// Entropy coefficient β (Table I: 1e-4).
    pub ent_coef: f32,
    /// Value-loss coefficient (the paper's sum: 1).
    pub vf_coef: f32,
    /// Intent cross-entropy coefficient (the paper's sum: 1; unused by D2MAV-A).
    pub intent_coef: f32,
    /// Clip the value update to ±`clip_coef` around the acting value.
    pub clip_vloss: bool,
    /// Normalise advantages per minibatch.
    pub norm_adv: bool,
    /// Passes over each update's samples.
    pub update_epochs: usize,
    /// Samples per gradient step.
    pub minibatch_size: usize,
    /// Clip the global gradient norm to this.
    pub max_grad_norm: Option<f32>,
    /// Stop an update's epochs early once the approximate KL exceeds this.
    pub target_kl: Option<f32>,
    /// Weight of the cross-entropy towards a kickstarting teacher's
    /// advisories (0: none). The trainer sets it each update from its
    /// [`crate::kickstart::Kickstart`] schedule.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub teacher_coef: f32,
    /// How the weights start.
    #[serde(default)]
    pub init: Init,
    /// The arithmetic of the network's matrix products in the update.
    #[serde(default)]
    pub precision: Precision,
}

/// Weight initialisation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// Orthogonal, CleanRL's gains ([`crate::params::orthogonal_init`]).
    #[default]
    Orthogonal,
    /// Glorot-uniform, as the paper's authors' Keras code ([`crate::params::glorot_init`]).
    Glorot,
    /// dfdx's own (uniform in ±1/√fan_in).
    Dfdx,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-4,
            anneal_lr: false,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_coef: 0.4,
            ent_coef: 1e-4,
            vf_coef: 1.0,
            intent_coef: 1.0,
            clip_vloss: false,
            norm_adv: true,
            update_epochs: 2,
            minibatch_size: 1024,
            max_grad_norm: Some(0.5),
            target_kl: None,
            teacher_coef: 0.0,
            init: Init::Orthogonal,
            precision: Precision::F32,
        }
    }
}

/// What one update did to one model.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Samples used.
    pub samples: usize,
    /// Gradient steps taken.
    pub minibatches: usize,
    /// Mean clipped surrogate loss (without the entropy term).
    pub policy_loss: f32,
    /// Mean value loss.
    pub value_loss: f32,
    /// Mean intent cross entropy (0 for D2MAV-A).
    pub intent_ce: f32,
    /// Mean policy entropy.
    pub entropy: f32,
    /// Mean approximate KL, `E[(r − 1) − ln r]`.
    pub approx_kl: f32,
    /// Fraction of samples whose ratio was clipped.
    pub clip_frac: f32,
    /// `1 − Var(returns − values) / Var(returns)` over the acting values.
    pub explained_variance: f32,
    /// Mean global gradient norm before clipping.
    pub grad_norm: f32,
    /// Mean cross-entropy to the kickstarting teacher's advisories, when
    /// the update had one ([`crate::kickstart`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teacher_ce: Option<f32>,
}

/// A loss that is not a finite number.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("the {which} loss is not finite ({value}) in update minibatch {minibatch}")]
pub struct NonFiniteLoss {
    /// Which term.
    pub which: &'static str,
    /// Its value.
    pub value: f32,
    /// Minibatch index within the update.
    pub minibatch: usize,
}

/// One PPO update of `net` on `samples`, its products in `cfg.precision`.
/// `grads` is the reusable gradient buffer of `net`. With
/// `cfg.teacher_coef > 0` and teacher labels in `samples`, the loss gains
/// `teacher_coef · −E[w ln π(a*)]`, `w` each sample's teacher weight (1 where none is given; [`crate::kickstart`]).
///
/// # Panics
/// If `cfg.precision` is not [`Precision::supported`] here.
pub fn update(
    net: &mut CpuNet,
    opt: &mut Adam,
    grads: &mut Option<CpuGrads>,
    framework: Framework,
    samples: &Samples,
    cfg: &PpoConfig,
    rng: &mut impl Rng,
) -> Result<UpdateStats, NonFiniteLoss> {
    with_precision(cfg.precision, || update_in_scope(net, opt, grads, framework, samples, cfg, rng))
}

fn update_in_scope(
    net: &mut CpuNet,
    opt: &mut Adam,
    grads: &mut Option<CpuGrads>,
    framework: Framework,
    samples: &Samples,
    cfg: &PpoConfig,
    rng: &mut impl Rng,
) -> Result<UpdateStats, NonFiniteLoss> {
    let n = samples.len();
    let (teacher_coef, taught) =
        (cfg.teacher_coef, cfg.teacher_coef > 0.0 && samples.teacher_actions.len() == n);
    // Weights only where a teacher gave some (`kickstart`): else the plain mean.
    let weighted = taught && samples.teacher_weights.len() == n;
    let mut stats =
        UpdateStats { samples: n, explained_variance: explained_variance(samples), ..Default::default() };
    if n == 0 {
        return Ok(stats);
    }
    let dev = Cpu::default();
    let mut order: Vec<usize> = (0..n).collect();
    let mut sums = [0.0f64; 8];
    for _ in 0..cfg.update_epochs {
        order.shuffle(rng);
        let mut epoch_kl = (0.0f64, 0usize);
        for chunk in order.chunks(cfg.minibatch_size.max(1)) {
            let m = chunk.len();
            let input = gather(&dev, &samples.rows, chunk);
            let labels: Vec<usize> =
                chunk.iter().flat_map(|&s| samples.intruder_labels(s)).map(|&a| a as usize).collect();
            let actions: Vec<usize> = chunk.iter().map(|&i| samples.actions[i] as usize).collect();
            let old_logp: Vec<f32> = chunk.iter().map(|&i| samples.logp[i]).collect();
            let old_v: Vec<f32> = chunk.iter().map(|&i| samples.values[i]).collect();
            let returns: Vec<f32> = chunk.iter().map(|&i| samples.returns[i]).collect();
            let mut adv: Vec<f32> = chunk.iter().map(|&i| samples.advantages[i]).collect();
            if cfg.norm_adv && m > 1 {
                let mean = adv.iter().sum::<f32>() / m as f32;
                let std = (adv.iter().map(|a| (a - mean).powi(2)).sum::<f32>() / (m - 1) as f32).sqrt();
                adv.iter_mut().for_each(|a| *a = (*a - mean) / (std + 1e-8));
            }

            let g = grads.take().unwrap_or_else(|| net.alloc_grads());
            let (_, tape) = input.own.clone().traced(g).split_tape();
            let out = net.forward(&input, framework, tape);
            let logp_all = out.logits.log_softmax::<Axis<1>>();
            let entropy = -(logp_all.retaped::<OwnedTape<f32, Cpu>>().exp()
                * logp_all.retaped::<OwnedTape<f32, Cpu>>())
            .sum::<(usize,), Axis<1>>()
            .mean();
            let teacher_ce = taught.then(|| {
                let labels: Vec<usize> = chunk.iter().map(|&i| samples.teacher_actions[i] as usize).collect();
                let logp_teacher =
                    logp_all.retaped::<OwnedTape<f32, Cpu>>().select(dev.tensor_from_vec(labels, (m,)));
                if weighted {
                    let w: Vec<f32> = chunk.iter().map(|&i| samples.teacher_weights[i]).collect();
                    -(logp_teacher * dev.tensor_from_vec(w, (m,))).mean()
                } else {
                    -logp_teacher.mean()
                }
            });
            let logp = logp_all.select(dev.tensor_from_vec(actions, (m,)));
            let log_ratio = logp - dev.tensor_from_vec(old_logp, (m,));
            let log_ratios: Vec<f32> = log_ratio.as_vec();
            // The ratio carries the network's tape into the loss: never branch it off.
            let ratio = log_ratio.exp();
            let adv_t = dev.tensor_from_vec(adv, (m,));
            let surr1 = ratio.retaped::<OwnedTape<f32, Cpu>>() * adv_t.clone();
            let surr2 = ratio.clamp(1.0 - cfg.clip_coef, 1.0 + cfg.clip_coef) * adv_t;
            let policy_loss = -surr1.minimum(surr2).mean();

            let returns_t = dev.tensor_from_vec(returns, (m,));
            let value_loss = if cfg.clip_vloss {
                let old = dev.tensor_from_vec(old_v, (m,));
                let clipped = (out.value.retaped::<OwnedTape<f32, Cpu>>() - old.clone())
                    .clamp(-cfg.clip_coef, cfg.clip_coef)
                    + old;
                let a = (out.value - returns_t.clone()).square();
                let b = (clipped - returns_t).square();
                a.maximum(b).mean()
            } else {
                (out.value - returns_t).square().mean()
            };

            let (pl, vl, ent) = (policy_loss.array(), value_loss.array(), entropy.array());
            let mut loss = policy_loss + value_loss * cfg.vf_coef - entropy * cfg.ent_coef;
            let mut ce_value = 0.0;
            let mut teacher_value = 0.0;
            if let Some(ce) = teacher_ce {
                teacher_value = ce.array();
                loss = loss + ce * teacher_coef;
            }
            if let Some(intent) = out.intent.filter(|_| !labels.is_empty()) {
                let rows = labels.len();
                let picked = intent.log_softmax::<Axis<1>>().select(dev.tensor_from_vec(labels, (rows,)));
                let ce = -picked.mean();
                ce_value = ce.array();
                loss = loss + ce * cfg.intent_coef;
            }
            for (which, value) in [
                ("policy", pl),
                ("value", vl),
                ("entropy", ent),
                ("intent", ce_value),
                ("teacher", teacher_value),
            ] {
                if !value.is_finite() {
                    return Err(NonFiniteLoss { which, value, minibatch: stats.minibatches });
                }
            }
            let mut g = loss.backward();
            let norm = opt.step(net, &mut g);
            net.zero_grads(&mut g);
            *grads = Some(g);

            let kl = log_ratios.iter().map(|l| (l.exp() - 1.0) - l).sum::<f32>() / m as f32;
            let clipped =
                log_ratios.iter().filter(|l| (l.exp() - 1.0).abs() > cfg.clip_coef).count() as f32 / m as f32;
            for (s, v) in sums.iter_mut().zip([pl, vl, ce_value, ent, kl, clipped, norm, teacher_value]) {
                *s += v as f64;
            }
            stats.minibatches += 1;
            epoch_kl = (epoch_kl.0 + kl as f64, epoch_kl.1 + 1);
        }
        if let Some(target) = cfg.target_kl {
            if epoch_kl.0 / epoch_kl.1.max(1) as f64 > target as f64 {
                break;
            }
        }
    }
    let d = stats.minibatches.max(1) as f64;
    // Averaged in f64; reported as f32 like the losses themselves.
    #[allow(clippy::cast_possible_truncation)]
    let mean = |i: usize| (sums[i] / d) as f32;
    stats.policy_loss = mean(0);
    stats.value_loss = mean(1);
    stats.intent_ce = mean(2);
    stats.entropy = mean(3);
    stats.approx_kl = mean(4);
    stats.clip_frac = mean(5);
    stats.grad_norm = mean(6);
    stats.teacher_ce = taught.then(|| mean(7));
    Ok(stats)
}

fn is_zero(x: &f32) -> bool {
    *x == 0.0
}

fn explained_variance(s: &Samples) -> f32 {
    let n = s.len();
    if n < 2 {
        return f32::NAN;
    }
    let var = |x: &mut dyn Iterator<Item = f32>| {
        let v: Vec<f32> = x.collect();
        let mean = v.iter().sum::<f32>() / n as f32;
        v.iter().map(|a| (a - mean).powi(2)).sum::<f32>() / n as f32
    };
    let var_y = var(&mut s.returns.iter().copied());
    let var_diff = var(&mut s.returns.iter().zip(&s.values).map(|(r, v)| r - v));
    if var_y == 0.0 {
        f32::NAN
    } else {
        1.0 - var_diff / var_y
    }
}
