//! Playing training episodes with the current weights, several in lockstep:
//! one batched inference per model per step over all their agents, actions
//! sampled from the policy, and each agent's trajectory turned into
//! advantages (GAE) and returns.

use crate::infer::{InferenceNet, Workspace};
use crate::kickstart::Teaching;
use agents::{Decisions, Env, ObsRows, Outcome, INTRUDER_FEATURES, OWNSHIP_FEATURES};
use airspace::SpeedAdvisory;
use rand::Rng;

/// Transitions of one model, flat (the PPO learner's input).
#[derive(Debug, Clone, Default)]
pub struct Samples {
    /// Each sample's observation (row `i` is sample `i`).
    pub rows: ObsRows,
    /// The advisory each intruder row's aircraft actually took (intent labels).
    pub intruder_actions: Vec<u8>,
    /// The advisory taken.
    pub actions: Vec<u8>,
    /// The advisory a kickstarting teacher would have taken in each
    /// sample's state (empty without a teacher: [`crate::kickstart`]).
    pub teacher_actions: Vec<u8>,
    /// Each sample's weight in the teacher's cross-entropy (empty while
    /// every weight is 1: [`crate::kickstart::Kickstart::critical`]).
    pub teacher_weights: Vec<f32>,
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

    /// Sample `i`'s intruder labels.
    pub fn intruder_labels(&self, i: usize) -> &[u8] {
        &self.intruder_actions[self.rows.intruder_range(i)]
    }

    /// `n` synthetic samples, each with `k` intruders, every feature uniform
    /// in [-1, 1] (for benchmarks: the network's cost does not depend on
    /// the values).
    pub fn synthetic(n: usize, k: usize, seed: u64) -> Samples {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut uniform = |n: usize| (0..n).map(|_| rng.gen_range(-1.0f32..1.0)).collect::<Vec<_>>();
        let (own, intruders) = (uniform(n * OWNSHIP_FEATURES), uniform(n * k * INTRUDER_FEATURES));
        let (values, rewards, advantages, returns) = (uniform(n), uniform(n), uniform(n), uniform(n));
        Samples {
            rows: ObsRows { own, intruders, offsets: (0..=n).map(|i| row_index(i * k)).collect() },
            intruder_actions: (0..n * k).map(|i| SpeedAdvisory::ALL[i % 3].code()).collect(),
            actions: (0..n).map(|i| SpeedAdvisory::ALL[i % 3].code()).collect(),
            teacher_actions: Vec::new(),
            teacher_weights: Vec::new(),
            logp: vec![-(3f32.ln()); n],
            values,
            rewards,
            advantages,
            returns,
        }
    }

    /// Appends another set of samples.
    pub fn append(&mut self, other: &Samples) {
        self.rows.append(&other.rows);
        self.intruder_actions.extend_from_slice(&other.intruder_actions);
        self.actions.extend_from_slice(&other.actions);
        self.teacher_actions.extend_from_slice(&other.teacher_actions);
        self.teacher_weights.extend_from_slice(&other.teacher_weights);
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

/// One episode in progress.
struct Episode {
    seed: u64,
    samples: Vec<Samples>,
    links: Vec<Link>,
    decisions: Decisions,
    score: usize,
    los: usize,
    bootstrap: Vec<f32>,
}

/// Plays one episode per environment in lockstep, `nets[m]` acting for
/// model `m`: each step runs one batched inference per model over the agents
/// of every unfinished episode (batches several times larger than one
/// episode's, which run closer to the matrix kernels' peak). Episode `e` is
/// reset with `seeds[e]` and samples its actions from `rngs[e]`, in the same
/// order as if it were played alone. With `teachers` (none, or one per
/// environment), every sample also records the advisory its environment's
/// teacher would take in its state.
pub fn play_lockstep<R: Rng>(
    envs: &mut [Env],
    nets: &[InferenceNet],
    seeds: &[u64],
    gae: Gae,
    rngs: &mut [R],
    teachers: &mut [Teaching],
) -> Vec<EpisodeRollout> {
    assert!(envs.len() == seeds.len() && envs.len() == rngs.len(), "one seed and one rng per environment");
    assert!(teachers.is_empty() || teachers.len() == envs.len(), "no teacher, or one per environment");
    let models = nets.len();
    let (mut rows, mut ws) = (ObsRows::default(), Workspace::default());
    let mut eps: Vec<Episode> = envs
        .iter_mut()
        .zip(seeds)
        .map(|(env, &seed)| {
            env.reset(seed);
            Episode {
                seed,
                samples: vec![Samples::default(); models],
                links: Vec::new(),
                decisions: Decisions::default(),
                score: 0,
                los: 0,
                bootstrap: Vec::new(),
            }
        })
        .collect();
    let mut live: Vec<usize> = (0..envs.len()).collect();
    while !live.is_empty() {
        for &e in &live {
            eps[e].decisions.resize_for(envs[e].observation());
        }
        for (m, net) in nets.iter().enumerate() {
            let batches = || live.iter().map(|&e| &envs[e].observation().groups[m]);
            rows.clear();
            batches().for_each(|b| rows.append(&b.rows));
            if rows.is_empty() {
                continue;
            }
            let out = net.infer(&rows, &mut ws);
            let mut row = 0;
            for (&e, batch) in live.iter().zip(batches()) {
                let (ep, rng) = (&mut eps[e], &mut rngs[e]);
                let s = &mut ep.samples[m];
                let probs = &out.probs[row..row + batch.len()];
                for (k, p) in probs.iter().enumerate() {
                    let a = sample(p, rng);
                    ep.decisions.actions[m][k] = SpeedAdvisory::ALL[a];
                    s.actions.push(SpeedAdvisory::ALL[a].code());
                    s.logp.push(p[a].max(1e-12).ln());
                    s.values.push(out.values[row + k]);
                    ep.links.push(Link {
                        model: u8::try_from(m).expect("at most 5 reward functions"),
                        index: row_index(s.len() - 1),
                        agent: batch.agents[k].0,
                        outcome: Outcome::Flying,
                    });
                }
                ep.decisions.probs[m].clear();
                ep.decisions.probs[m].extend_from_slice(probs);
                if let Some(t) = teachers.get_mut(e) {
                    s.teacher_actions.extend(t.advise(&envs[e], m).iter().map(|a| a.code()));
                    s.teacher_weights.extend_from_slice(t.weights());
                }
                s.rows.append(&batch.rows);
                row += batch.len();
            }
        }
        for &e in &live {
            let (env, ep) = (&mut envs[e], &mut eps[e]);
            let t = env.step(&ep.decisions).expect("decisions fit the observation");
            for (m, rewards) in t.rewards.iter().enumerate() {
                let s = &mut ep.samples[m];
                s.rewards.extend_from_slice(rewards);
                s.intruder_actions.extend(t.intruder_actions[m].iter().map(|a| a.code()));
            }
            // Outcomes, in the order the links were pushed (model by model).
            let mut at = ep.links.len() - t.outcomes.iter().map(Vec::len).sum::<usize>();
            for outcomes in &t.outcomes {
                for o in outcomes {
                    ep.links[at].outcome = *o;
                    at += 1;
                }
            }
            let truncated = t.done && t.outcomes.iter().flatten().any(|o| *o == Outcome::Truncated);
            ep.score += env.sim().events().goals.len();
            ep.los += env.sim().events().losses.len();
            if truncated {
                // Cut episode: bootstrap from the value of each agent's next observation.
                let obs = env.observation();
                ep.bootstrap.resize(env.sim().aircraft().last().map_or(0, |a| a.id.0 as usize + 1), 0.0);
                for (m, batch) in obs.groups.iter().enumerate() {
                    if !batch.is_empty() {
                        let out = nets[m].infer(&batch.rows, &mut ws);
                        for (k, id) in batch.agents.iter().enumerate() {
                            ep.bootstrap[id.0 as usize] = out.values[k];
                        }
                    }
                }
            }
        }
        live.retain(|&e| !envs[e].is_done());
    }
    eps.into_iter()
        .map(|mut ep| {
            advantages(&mut ep.samples, &ep.links, &ep.bootstrap, gae);
            let mean_reward = ep
                .samples
                .iter()
                .map(|s| {
                    (!s.is_empty()).then(|| s.rewards.iter().map(|&r| r as f64).sum::<f64>() / s.len() as f64)
                })
                .collect();
            EpisodeRollout {
                seed: ep.seed,
                samples: ep.samples,
                score: ep.score,
                los_events: ep.los,
                mean_reward,
            }
        })
        .collect()
}

/// Draws an action index from a distribution (one uniform draw: the
/// cumulative probabilities are walked in action order).
pub fn sample<R: Rng + ?Sized>(p: &[f32; 3], rng: &mut R) -> usize {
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

/// A sample's row index as stored: an update's samples number far below 2³².
fn row_index(i: usize) -> u32 {
    u32::try_from(i).expect("fewer than 2³² samples an update")
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// GAE by hand, γ = 0.9, λ = 0.5, two agents interleaved in one model's
    /// samples: agent 0 flies, flies, reaches its goal (terminal); agent 1
    /// flies, then the episode is truncated (bootstrap from its value 2).
    #[test]
    fn gae_known_answer_with_termination_and_truncation() {
        // Sample order (as played): a0 s0, a1 s0, a0 s1, a1 s1, a0 s2.
        let s = Samples {
            values: vec![1.0, 0.5, 2.0, 1.5, 3.0],
            rewards: vec![0.1, -0.2, 0.3, 0.4, -1.0],
            actions: vec![1; 5],
            ..Samples::default()
        };
        let link = |index, agent, outcome| Link { model: 0, index, agent, outcome };
        let links = [
            link(0, 0, Outcome::Flying),
            link(1, 1, Outcome::Flying),
            link(2, 0, Outcome::Flying),
            link(3, 1, Outcome::Truncated),
            link(4, 0, Outcome::Goal),
        ];
        let mut samples = vec![s];
        advantages(&mut samples, &links, &[0.0, 2.0], Gae { gamma: 0.9, lambda: 0.5 });
        let a = &samples[0].advantages;
        // Agent 0: δ2 = −1 − 3 = −4 (terminal); δ1 = 0.3 + 0.9·3 − 2 = 1.0;
        // δ0 = 0.1 + 0.9·2 − 1 = 0.9. A2 = −4, A1 = 1 + 0.45·(−4) = −0.8,
        // A0 = 0.9 + 0.45·(−0.8) = 0.54.
        assert_relative_eq!(a[4], -4.0, epsilon = 1e-6);
        assert_relative_eq!(a[2], -0.8, epsilon = 1e-6);
        assert_relative_eq!(a[0], 0.54, epsilon = 1e-6);
        // Agent 1: truncated, bootstraps 2: δ1 = 0.4 + 0.9·2 − 1.5 = 0.7 = A1;
        // δ0 = −0.2 + 0.9·1.5 − 0.5 = 0.65, A0 = 0.65 + 0.45·0.7 = 0.965.
        assert_relative_eq!(a[3], 0.7, epsilon = 1e-6);
        assert_relative_eq!(a[1], 0.965, epsilon = 1e-6);
        // Returns are advantages plus the acting values.
        for ((r, a), v) in samples[0].returns.iter().zip(a).zip(&samples[0].values) {
            assert_relative_eq!(*r, a + v, epsilon = 1e-6);
        }
    }
}
