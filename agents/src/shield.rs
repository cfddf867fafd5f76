//! A runtime-assurance shield for any policy (the simplex pattern): the
//! policy flies; at each decision, for each aircraft, the shield predicts
//! the closest approach to each intruder over a lookahead under the
//! advisory the policy proposes, and where a loss of separation is
//! predicted it substitutes the fallback policy's advisory.
//!
//! The prediction is the simulator's exact encounter code
//! ([`airspace::separation::encounter`]) on straight-line motions built from
//! the observation: the ownship accelerates at the envelope's rate towards
//! the speed its proposed advisory sets ([`airspace::Performance::target`])
//! and then holds it; an intruder keeps accelerating the way it is (its
//! acceleration feature) up to the envelope's limit. Routes' turns inside
//! the lookahead are not modelled, nor are the intruders' next advisories:
//! the shield is as good as that prediction. A predicted loss is a closest
//! approach below `margin · separation`.
//!
//! When a loss is predicted under the proposal, [`Substitution`] decides
//! whether the fallback's advisory is flown: always (the simplex pattern as
//! written), or only when the same prediction says the fallback's advisory
//! keeps separation, or when it at least puts the loss later. With a hold
//! ([`Shield::hold_s`]), an aircraft once handed to the fallback keeps
//! flying it for that long, so that the policy cannot undo a resolution
//! the next decision (0, the default: decided afresh at every decision).
//!
//! Every override is recorded (aircraft, decision, proposed, substituted);
//! [`Policy::take_shield_counts`] gives the decisions and overrides so far.

use crate::obs::{Kinematics, ModelBatch, Normalisation};
use crate::policy::Policy;
use airspace::separation::{encounter, Motion};
use airspace::{AircraftId, SpeedAdvisory};
use glam::DVec2;
use rand::RngCore;

/// One substituted advisory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Override {
    /// The aircraft.
    pub aircraft: AircraftId,
    /// The shield's decision count when it happened (its calls' agents, in order).
    pub decision: u64,
    /// What the policy proposed.
    pub proposed: SpeedAdvisory,
    /// What the fallback gave instead.
    pub substituted: SpeedAdvisory,
}

/// When the shield substitutes the fallback's advisory for a proposal
/// predicted to lose separation (and different from the fallback's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Substitution {
    /// Always: the fallback is trusted wherever the proposal is not.
    Always,
    /// Only where the fallback's advisory is itself predicted to keep
    /// separation; otherwise the proposal is flown.
    FallbackSafe,
    /// Where the fallback's advisory is predicted to keep separation or to
    /// lose it later than the proposal (more time to resolve). The default:
    /// measured best of the three (README, "Runtime assurance").
    #[default]
    LaterLoss,
}

impl Substitution {
    /// Every rule, by its name.
    pub const ALL: [(&'static str, Self); 3] =
        [("always", Self::Always), ("fallback-safe", Self::FallbackSafe), ("later-loss", Self::LaterLoss)];

    /// The rule's name (as [`std::str::FromStr`] reads it).
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(_, r)| *r == self).map_or("", |(n, _)| n)
    }

    /// Whether to substitute, given the first predicted loss under the
    /// proposal (s from now) and, asked only when the rule needs it, under
    /// the fallback's advisory.
    pub fn substitutes(self, proposed: f64, fallback: impl FnOnce() -> Option<f64>) -> bool {
        match self {
            Self::Always => true,
            Self::FallbackSafe => fallback().is_none(),
            Self::LaterLoss => fallback().is_none_or(|t| t > proposed),
        }
    }
}

impl std::str::FromStr for Substitution {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL.iter().find(|(n, _)| *n == s).map(|(_, r)| *r).ok_or_else(|| {
            let names: Vec<_> = Self::ALL.iter().map(|(n, _)| *n).collect();
            format!("unknown shield substitution `{s}`: expected {}", names.join(", "))
        })
    }
}

/// A policy under a shield (see the module docs).
pub struct Shield {
    inner: Box<dyn Policy>,
    fallback: Box<dyn Policy>,
    /// Prediction horizon, s.
    pub lookahead: f64,
    /// Factor on the separation below which a closest approach is a predicted loss.
    pub margin: f64,
    /// When a predicted loss makes it fly the fallback's advisory.
    pub substitution: Substitution,
    /// How long an aircraft keeps flying the fallback after an override, s
    /// (0: every decision is the substitution rule's afresh).
    pub hold_s: f64,
    /// Until when each aircraft of the episode flies the fallback, by id.
    held_until: Vec<f64>,
    /// The episode `held_until` is of.
    episode: Option<u64>,
    decisions: u64,
    overrides: Vec<Override>,
    counted: (u64, u64),
    scratch: Vec<SpeedAdvisory>,
    /// Which agents of the last call were overridden.
    last: Vec<bool>,
}

impl Shield {
    /// `inner` shielded by `fallback`, with a 300 s lookahead and a 1.05
    /// margin: MVP's own (BlueSky's defaults). With 120 s the shield stepped
    /// in after speed changes alone could no longer open the gap (Hold +
    /// shield lost 34–310 aircraft in 5,000 on B–D, against 0 at 300 s).
    pub fn new(inner: Box<dyn Policy>, fallback: Box<dyn Policy>) -> Self {
        Self {
            inner,
            fallback,
            lookahead: 300.0,
            margin: 1.05,
            substitution: Substitution::default(),
            hold_s: 0.0,
            held_until: Vec::new(),
            episode: None,
            decisions: 0,
            overrides: Vec::new(),
            counted: (0, 0),
            scratch: Vec::new(),
            last: Vec::new(),
        }
    }

    /// Every override so far.
    pub fn overrides(&self) -> &[Override] {
        &self.overrides
    }

    /// `self` with substitution rule `rule`.
    #[must_use]
    pub fn with_substitution(mut self, rule: Substitution) -> Self {
        self.substitution = rule;
        self
    }

    /// When agent `k` of `batch`, flying `advisory`, is first predicted to
    /// lose separation with an intruder within the lookahead (s from now).
    pub fn predicted_loss(
        &self,
        batch: &ModelBatch,
        norm: &Normalisation,
        k: usize,
        advisory: SpeedAdvisory,
    ) -> Option<f64> {
        let own = norm.kinematics_of(batch.rows.own_row(k));
        let (own_motion, n) =
            motion(norm, &own, norm.performance.target(advisory, own.speed), self.lookahead);
        let losses = batch.rows.intruder_range(k).filter_map(|r| {
            let intruder = norm.kinematics_of(batch.rows.intruder_row(r));
            let target = match intruder.acceleration {
                a if a > 0.0 => norm.performance.speed_max,
                a if a < 0.0 => norm.performance.speed_min,
                _ => intruder.speed,
            };
            let (theirs, m) = motion(norm, &intruder, target, self.lookahead);
            encounter(&own_motion[..n], &theirs[..m], self.margin * norm.separation).and_then(|e| e.loss)
        });
        losses.min_by(f64::total_cmp)
    }
}

/// Straight-line motion from decoded kinematics `k`, accelerating at the
/// envelope's rate to `target` and then holding it, over `[0, horizon]`: one
/// or two pieces, in a fixed array (no allocation per pair), with how many
/// are used.
fn motion(norm: &Normalisation, k: &Kinematics, target: f64, horizon: f64) -> ([Motion; 2], usize) {
    let (p, v, along) = (k.position, k.speed, k.direction());
    let rate = norm.performance.acceleration;
    let change = (target - v).clamp(-rate * horizon, rate * horizon);
    let ramp = change.abs() / rate;
    let hold = |t0: f64, position: DVec2, velocity: DVec2| Motion {
        t0,
        t1: horizon,
        position,
        velocity,
        acceleration: DVec2::ZERO,
    };
    if ramp <= 0.0 {
        return ([hold(0.0, p, along * v); 2], 1);
    }
    let first = Motion {
        t0: 0.0,
        t1: ramp,
        position: p,
        velocity: along * v,
        acceleration: along * rate * change.signum(),
    };
    let second = hold(ramp, first.position_at(ramp), first.velocity_at(ramp));
    ([first, second], if ramp < horizon { 2 } else { 1 })
}

impl Policy for Shield {
    fn name(&self) -> String {
        format!("{}+shield({})", self.inner.name(), self.fallback.name())
    }

    fn act(
        &mut self,
        batch: &ModelBatch,
        norm: &Normalisation,
        rng: &mut dyn RngCore,
        actions: &mut [SpeedAdvisory],
        probs: Option<&mut [[f32; 3]]>,
    ) -> bool {
        let wrote = self.inner.act(batch, norm, rng, actions, probs);
        self.scratch.clear();
        self.scratch.resize(actions.len(), SpeedAdvisory::Hold);
        self.fallback.act(batch, norm, rng, &mut self.scratch, None);
        self.last.clear();
        self.last.resize(actions.len(), false);
        // Aircraft ids start again from 0 each episode.
        if self.episode != Some(batch.episode) {
            self.episode = Some(batch.episode);
            self.held_until.clear();
        }
        for (k, a) in actions.iter_mut().enumerate() {
            let decision = self.decisions;
            self.decisions += 1;
            let safe = self.scratch[k];
            let id = batch.agents[k].0 as usize;
            let held = self.held_until.get(id).is_some_and(|&until| batch.time < until);
            let substitute = *a != safe
                && (held
                    || self.predicted_loss(batch, norm, k, *a).is_some_and(|t| {
                        self.substitution.substitutes(t, || self.predicted_loss(batch, norm, k, safe))
                    }));
            if substitute && !held && self.hold_s > 0.0 {
                if self.held_until.len() <= id {
                    self.held_until.resize(id + 1, f64::NEG_INFINITY);
                }
                self.held_until[id] = batch.time + self.hold_s;
            }
            if substitute {
                self.overrides.push(Override {
                    aircraft: batch.agents[k],
                    decision,
                    proposed: *a,
                    substituted: safe,
                });
                *a = safe;
                self.last[k] = true;
            }
        }
        // The distributions are the inner policy's: they describe what it proposed.
        wrote
    }

    fn predicted_intent(&self, batch: &ModelBatch, out: &mut Vec<[f32; 3]>) -> bool {
        self.inner.predicted_intent(batch, out)
    }

    fn overridden(&self, out: &mut Vec<bool>) -> bool {
        out.clone_from(&self.last);
        true
    }

    fn take_shield_counts(&mut self) -> Option<(u64, u64)> {
        let now = (self.decisions, self.overrides.len() as u64);
        let delta = (now.0 - self.counted.0, now.1 - self.counted.1);
        self.counted = now;
        Some(delta)
    }
}
