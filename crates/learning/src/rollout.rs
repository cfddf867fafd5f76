//! Playing one training episode with the current weights: batched inference
//! per model per step, actions sampled from the policy, and each agent's
//! trajectory turned into advantages (GAE) and returns.

use crate::batch::{infer, input_of};
use crate::net::Framework;
use crate::params::CpuNet;
use agents::{Decisions, Env, Outcome, INTRUDER_FEATURES, OWNSHIP_FEATURES};
use airspace::SpeedAdvisory;
use dfdx::prelude::*;
use rand::Rng;

/// Transitions of one model, flat (the PPO learner's input).
#[derive(Debug, Clone, Default)]
pub struct Samples {
    /// Ownship rows.
    pub own: Vec<f32>,
    /// Intruder rows, ragged by `offsets`.
    pub intruders: Vec<f32>,
    /// Intruder row offsets per sample (one more than samples).
    pub offsets: Vec<u32>,
    /// The advisory each intruder actually took (intent labels).
    pub intruder_actions: Vec<u8>,
    /// The advisory taken.
    pub actions: Vec<u8>,
    /// Its log-probability under the acting policy.
    pub logp: Vec<f32>,
    /// The acting value estimate.
    pub values: Vec<f32>,
    /// The reward.
    pub rewards: Vec<f32>,
    /// GAE advantage.
    pub advantages: Vec<f32>,
    /// Value target (advantage + value).
    pub returns: Vec<f32>,
}

impl Samples {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Sample `i`'s ownship row.
    pub fn own_row(&self, i: usize) -> &[f32] {
        &self.own[i * OWNSHIP_FEATURES..(i + 1) * OWNSHIP_FEATURES]
    }

    /// Sample `i`'s intruder rows, flat.
    pub fn intruder_rows(&self, i: usize) -> &[f32] {
        let (a, b) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
        &self.intruders[a * INTRUDER_FEATURES..b * INTRUDER_FEATURES]
    }

    /// Sample `i`'s intruder labels.
    pub fn intruder_labels(&self, i: usize) -> &[u8] {
        &self.intruder_actions[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Appends observation rows: ownship rows, intruder rows and their
    /// offsets (relative to `intruders`, starting at 0).
    fn extend_rows(&mut self, own: &[f32], intruders: &[f32], offsets: &[u32]) {
        if self.offsets.is_empty() {
            self.offsets.push(0);
        }
        let base = *self.offsets.last().expect("starts with 0");
        self.offsets.extend(offsets.iter().skip(1).map(|o| o + base));
        self.own.extend_from_slice(own);
        self.intruders.extend_from_slice(intruders);
    }

    /// Appends another set of samples.
    pub fn append(&mut self, other: &Samples) {
        self.extend_rows(&other.own, &other.intruders, &other.offsets);
        self.intruder_actions.extend_from_slice(&other.intruder_actions);
        self.actions.extend_from_slice(&other.actions);
        self.logp.extend_from_slice(&other.logp);
        self.values.extend_from_slice(&other.values);
        self.rewards.extend_from_slice(&other.rewards);
        self.advantages.extend_from_slice(&other.advantages);
        self.returns.extend_from_slice(&other.returns);
    }
}

/// One played episode.
#[derive(Debug, Clone)]
pub struct EpisodeRollout {
    /// Episode seed.
    pub seed: u64,
    /// Per model.
    pub samples: Vec<Samples>,
    /// Goals.
    pub score: usize,
    /// Losses of separation (pairs).
    pub los_events: usize,
    /// Mean reward per agent-step, per model (`None` for a model with no agent).
    pub mean_reward: Vec<Option<f64>>,
}

/// Discounting settings for advantages.
#[derive(Debug, Clone, Copy)]
pub struct Gae {
    /// Discount γ.
    pub gamma: f32,
    /// GAE λ.
    pub lambda: f32,
}

/// Where a sample sits in its agent's trajectory.
#[derive(Debug, Clone, Copy)]
struct Link {
    model: u8,
    index: u32,
    agent: u32,
    outcome: Outcome,
}

/// Plays one episode with `nets[m]` acting for model `m`.
pub fn play(
    env: &mut Env,
    nets: &[CpuNet],
    framework: Framework,
    seed: u64,
    gae: Gae,
    rng: &mut impl Rng,
) -> EpisodeRollout {
    let dev = Cpu::default();
    let models = nets.len();
    env.reset(seed);
    let mut samples = vec![Samples { offsets: vec![0], ..Samples::default() }; models];
    let mut links: Vec<Link> = Vec::new();
    let mut decisions = Decisions::default();
    let (mut score, mut los) = (0, 0);
    let mut bootstrap: Vec<f32> = Vec::new();
    while !env.is_done() {
        let obs = env.observation();
        decisions.fit(obs);
        for (m, batch) in obs.groups.iter().enumerate() {
            if batch.is_empty() {
                continue;
            }
            let out = infer(&nets[m], framework, &input_of(&dev, batch));
            let s = &mut samples[m];
            for (k, p) in out.probs.iter().enumerate() {
                let a = sample(p, rng);
                decisions.actions[m][k] = SpeedAdvisory::ALL[a];
                s.actions.push(a as u8);
                s.logp.push(p[a].max(1e-12).ln());
                s.values.push(out.values[k]);
                links.push(Link {
                    model: m as u8,
                    index: s.len() as u32 - 1,
                    agent: batch.agents[k].0,
                    outcome: Outcome::Flying,
                });
            }
            decisions.probs[m] = out.probs;
            s.extend_rows(&batch.ownship, &batch.intruders, &batch.offsets);
        }
        let t = env.step(&decisions).expect("decisions fit the observation");
        for (m, rewards) in t.rewards.iter().enumerate() {
            let s = &mut samples[m];
            s.rewards.extend_from_slice(rewards);
            s.intruder_actions.extend(t.intruder_actions[m].iter().map(|a| a.index() as u8));
        }
        // Outcomes, in the order the links were pushed (model by model).
        let mut at = links.len() - t.outcomes.iter().map(Vec::len).sum::<usize>();
        for outcomes in &t.outcomes {
            for o in outcomes {
                links[at].outcome = *o;
                at += 1;
            }
        }
        let truncated = t.done && t.outcomes.iter().flatten().any(|o| *o == Outcome::Truncated);
        score += env.sim().events().goals.len();
        los += env.sim().events().losses.len();
        if truncated {
            // Cut episode: bootstrap from the value of each agent's next observation.
            let obs = env.observation();
            bootstrap.resize(env.sim().aircraft().last().map_or(0, |a| a.id.0 as usize + 1), 0.0);
            for (m, batch) in obs.groups.iter().enumerate() {
                if !batch.is_empty() {
                    let out = infer(&nets[m], framework, &input_of(&dev, batch));
                    for (k, id) in batch.agents.iter().enumerate() {
                        bootstrap[id.0 as usize] = out.values[k];
                    }
                }
            }
        }
    }
    advantages(&mut samples, &links, &bootstrap, gae);
    let mean_reward = samples
        .iter()
        .map(|s| (!s.is_empty()).then(|| s.rewards.iter().map(|&r| r as f64).sum::<f64>() / s.len() as f64))
        .collect();
    EpisodeRollout { seed, samples, score, los_events: los, mean_reward }
}

/// Draws an action index from a distribution.
pub(crate) fn sample<R: Rng + ?Sized>(p: &[f32; 3], rng: &mut R) -> usize {
    let u: f32 = rng.gen();
    if u < p[0] {
        0
    } else if u < p[0] + p[1] {
        1
    } else {
        2
    }
}

/// GAE(γ, λ) along each agent's trajectory, walking the episode backwards.
fn advantages(samples: &mut [Samples], links: &[Link], bootstrap: &[f32], gae: Gae) {
    for s in samples.iter_mut() {
        s.advantages = vec![0.0; s.len()];
        s.returns = vec![0.0; s.len()];
    }
    let agents = links.iter().map(|l| l.agent as usize + 1).max().unwrap_or(0);
    // Per agent: value and advantage of its later step, once seen.
    let mut next: Vec<Option<(f32, f32)>> = vec![None; agents];
    for l in links.iter().rev() {
        let s = &mut samples[l.model as usize];
        let i = l.index as usize;
        let (v, r) = (s.values[i], s.rewards[i]);
        let (next_value, next_adv) = match l.outcome {
            Outcome::Goal | Outcome::Los => (0.0, 0.0),
            Outcome::Truncated => (bootstrap.get(l.agent as usize).copied().unwrap_or(0.0), 0.0),
            Outcome::Flying => next[l.agent as usize].unwrap_or((0.0, 0.0)),
        };
        let delta = r + gae.gamma * next_value - v;
        let adv = delta + gae.gamma * gae.lambda * next_adv;
        s.advantages[i] = adv;
        s.returns[i] = adv + v;
        next[l.agent as usize] = Some((v, adv));
    }
}
