//! The multi-agent environment, in the spirit of PettingZoo's parallel API:
//! `reset(seed)` gives every agent's observation; `step(decisions)` takes one
//! advisory per agent and gives rewards, terminations and the next
//! observation. Agents are aircraft: they join as they enter and leave at
//! their goal or at a loss of separation.

use crate::obs::{to_f32, Encoder, IntruderRule, Normalisation, Observation, Visibility, INTRUDER_RADIUS};
use crate::reward::{schedule_lag, RewardParams};
use airspace::{Aircraft, AircraftId, Simulator, SpeedAdvisory};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scenarios::Scenario;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Environment settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvConfig {
    /// The reward functions, one per model (network); an entering aircraft
    /// gets one uniformly at random. Saved as `models` (the paper's word
    /// for their number, Table VI).
    #[serde(rename = "models")]
    pub reward_functions: Vec<RewardParams>,
    /// Sensing radius for intruders, m (the paper: 50 nmi).
    pub intruder_radius: f64,
    /// Most intruders in an observation, nearest first.
    pub max_intruders: usize,
    /// Decision steps after which an episode is cut (a truncation, not a termination).
    pub max_steps: u64,
    /// Which aircraft an agent observes (and is rewarded for) as intruders.
    #[serde(default)]
    pub intruders: IntruderRule,
    /// The state reward of the step that ends in a loss of separation.
    /// The paper's `R(s) = −1` is a per-step reward; with the aircraft
    /// ended at its loss, −1 is paid once, which is less than the buffer
    /// zone's −α + δ·d costs over a long flight in trail (so a loss can look
    /// cheaper than flying on). `−1 / (1 − γ)` pays the −1 of every step it
    /// would have stayed lost ([`LOS_REWARD_ABSORBING`]).
    #[serde(default = "paper_los_reward")]
    pub los_reward: f64,
    /// Reward per minute of delay an agent adds over a step (≤ 0; 0, the
    /// paper's, pays nothing and is left out of saved files): the
    /// step's [`schedule_lag`](crate::reward::schedule_lag) × this / 60 s,
    /// so a flight's sum is this × its delay in minutes. Not paid on the
    /// step of a loss (its reward is `los_reward`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub delay_reward: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The paper's state reward at a loss of separation.
pub const LOS_REWARD_PAPER: f64 = -1.0;
/// −1 every step for ever after, discounted at the paper's γ = 0.99: −1 / (1 − γ).
/// Measured: learning collapses (the value loss at that scale swamps the
/// clipped gradient; `docs/convergence.md`).
pub const LOS_REWARD_ABSORBING: f64 = -100.0;
/// The training preset `tuned`: large enough that a loss always costs more
/// than the buffer zone's −α + δ·d over any flight left (at most
/// 0.085 × 40 steps ≈ −3.4 discounted), small enough that the value loss
/// stays the policy loss's size. Measured on case A: the 150-episode
/// rolling mean reaches 50 (`docs/convergence.md`), where −1 plateaus
/// at 46–49 in 1,000 episodes.
pub const LOS_REWARD_TUNED: f64 = -5.0;

fn paper_los_reward() -> f64 {
    LOS_REWARD_PAPER
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            reward_functions: RewardParams::first(3),
            intruder_radius: INTRUDER_RADIUS,
            max_intruders: 32,
            max_steps: 3_000,
            intruders: IntruderRule::Reachable,
            los_reward: LOS_REWARD_PAPER,
            delay_reward: 0.0,
        }
    }
}

/// How an agent's step ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// Still flying.
    Flying,
    /// Reached its goal: terminal.
    Goal,
    /// Lost separation: terminal.
    Los,
    /// The episode was cut by `max_steps`: not terminal, bootstrap from the value.
    Truncated,
}

impl Outcome {
    /// Whether the agent's trajectory ended here (goal or loss of separation).
    pub fn is_terminal(self) -> bool {
        matches!(self, Outcome::Goal | Outcome::Los)
    }
}

/// Each agent's advisory (and, if the policy exposes it, its action
/// distribution), aligned with the observation's groups and rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Decisions {
    /// Per model group, one advisory per agent.
    pub actions: Vec<Vec<SpeedAdvisory>>,
    /// Per model group, the distribution each advisory was drawn from
    /// (decelerate, hold, accelerate), or empty when the policy does not expose it.
    pub probs: Vec<Vec<[f32; 3]>>,
}

impl Decisions {
    /// Sizes the buffers to an observation, keeping their allocations.
    pub fn resize_for(&mut self, obs: &Observation) {
        self.actions.resize_with(obs.groups.len(), Vec::new);
        self.probs.resize_with(obs.groups.len(), Vec::new);
        for (g, batch) in obs.groups.iter().enumerate() {
            self.actions[g].clear();
            self.actions[g].resize(batch.len(), SpeedAdvisory::Hold);
            self.probs[g].clear();
        }
    }
}

/// What one step did to the agents of the observation it was taken from,
/// aligned with that observation's groups and rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Transition {
    /// Per group, each agent's reward.
    pub rewards: Vec<Vec<f32>>,
    /// Per group, each agent's outcome.
    pub outcomes: Vec<Vec<Outcome>>,
    /// Per group, aligned with the intruder rows: the advisory each intruder took.
    pub intruder_actions: Vec<Vec<SpeedAdvisory>>,
    /// Per group, aligned with the intruder rows: each intruder's action
    /// distribution, where its policy exposed one (else empty for that group).
    pub intruder_probs: Vec<Vec<[f32; 3]>>,
    /// Aircraft that entered during the step.
    pub joined: Vec<AircraftId>,
    /// Aircraft that left during the step (goal or loss of separation).
    pub left: Vec<AircraftId>,
    /// Whether the episode is over (everyone done, or cut).
    pub done: bool,
}

/// A step that cannot be taken.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EnvError {
    /// The decisions do not match the observation.
    #[error("decisions for model {model} have {got} advisories, the observation has {expected} agents")]
    DecisionCount {
        /// Model group.
        model: usize,
        /// Advisories given.
        got: usize,
        /// Agents observed.
        expected: usize,
    },
    /// The environment has no models to assign.
    #[error("an environment needs at least one reward function")]
    NoModels,
    /// `step` after the episode ended.
    #[error("the episode is over: call reset")]
    Done,
}

/// The heterogeneous multi-agent environment over one scenario.
#[derive(Debug, Clone)]
pub struct Env {
    scenario: Scenario,
    config: EnvConfig,
    norm: Normalisation,
    sim: Simulator,
    /// Model of each aircraft, by id (ids run from 0 in an episode).
    model_of: Vec<u8>,
    rng: ChaCha8Rng,
    visibility: Visibility,
    encoder: Encoder,
    obs: Observation,
    prev: Observation,
    transition: Transition,
    /// Scratch: the advisory and distribution each aircraft took, by simulator index.
    taken: Vec<(SpeedAdvisory, Option<[f32; 3]>)>,
    /// Each aircraft's distance to its goal (m) and initial speed (m/s) at
    /// the last observation, by id: the delay reward's lag over a step.
    to_go: Vec<(f64, f64)>,
    /// Simulator time of the last observation, s.
    observed_at: f64,
    done: bool,
    /// The episode's seed.
    seed: u64,
}

/// The random stream for model assignment (arrivals use stream 0 via the scenario).
const MODEL_STREAM: u64 = 1;

impl Env {
    /// An environment over `scenario`.
    pub fn new(scenario: Scenario, config: EnvConfig) -> Result<Self, EnvError> {
        if config.reward_functions.is_empty() {
            return Err(EnvError::NoModels);
        }
        let norm = Normalisation::new(&scenario, config.intruder_radius, config.reward_functions.len());
        let sim = scenario.simulator();
        let visibility = Visibility::new(
            config.intruders,
            &scenario.sector,
            scenario.sim.separation,
            scenario.sim.decision_step,
            scenario.performance.speed_max,
        );
        Ok(Self {
            scenario,
            config,
            norm,
            visibility,
            sim,
            model_of: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
            encoder: Encoder::default(),
            obs: Observation::default(),
            prev: Observation::default(),
            transition: Transition::default(),
            taken: Vec::new(),
            to_go: Vec::new(),
            observed_at: 0.0,
            done: true,
            seed: 0,
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The settings.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Who sees whom (the intruder rule on this sector).
    pub fn visibility(&self) -> &Visibility {
        &self.visibility
    }

    /// The feature constants.
    pub fn normalisation(&self) -> &Normalisation {
        &self.norm
    }

    /// The simulator (read-only: act through `step`).
    pub fn sim(&self) -> &Simulator {
        &self.sim
    }

    /// The current observation.
    pub fn observation(&self) -> &Observation {
        &self.obs
    }

    /// The observation the last transition was taken from.
    pub fn previous_observation(&self) -> &Observation {
        &self.prev
    }

    /// The last step's transition.
    pub fn transition(&self) -> &Transition {
        &self.transition
    }

    /// The model of an aircraft of this episode.
    pub fn model_of(&self, id: AircraftId) -> usize {
        self.model_of[id.0 as usize] as usize
    }

    /// The simulator underneath (its aircraft and the last step's events).
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// Whether the episode is over.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Starts the episode with this seed: its traffic is `scenario.arrivals(seed)`.
    pub fn reset(&mut self, seed: u64) -> &Observation {
        self.seed = seed;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.rng.set_stream(MODEL_STREAM);
        self.model_of.clear();
        let arrivals = self.scenario.arrivals(seed);
        let entered = &self.sim.reset(arrivals).expect("arrivals of the scenario's own routes").entered;
        assign(&mut self.model_of, &mut self.rng, self.config.reward_functions.len(), entered);
        self.done = self.sim.is_done();
        self.encode();
        self.note_progress();
        &self.obs
    }

    /// Records each flying aircraft's distance to its goal, for the next
    /// step's delay reward (skipped when that reward is off).
    fn note_progress(&mut self) {
        if self.config.delay_reward == 0.0 {
            return;
        }
        self.observed_at = self.sim.time();
        for a in self.sim.aircraft() {
            let i = a.id.0 as usize;
            if self.to_go.len() <= i {
                self.to_go.resize(i + 1, (0.0, 1.0));
            }
            self.to_go[i] = (distance_to_goal(&self.sim, a), a.performance.speed_initial);
        }
    }

    fn encode(&mut self) {
        let model_of = &self.model_of;
        self.encoder.encode(
            &self.sim,
            &self.norm,
            self.config.max_intruders,
            &self.visibility,
            |id| model_of[id.0 as usize] as usize,
            &mut self.obs,
        );
        for g in &mut self.obs.groups {
            g.episode = self.seed;
        }
    }

    /// Applies one advisory per agent, flies the decision step, and returns
    /// what happened to the agents of the observation the decisions were for.
    pub fn step(&mut self, decisions: &Decisions) -> Result<&Transition, EnvError> {
        if self.done {
            return Err(EnvError::Done);
        }
        for (model, g) in self.obs.groups.iter().enumerate() {
            let got = decisions.actions.get(model).map_or(0, Vec::len);
            if got != g.len() {
                return Err(EnvError::DecisionCount { model, got, expected: g.len() });
            }
        }
        self.taken.clear();
        self.taken.resize(self.sim.aircraft().len(), (SpeedAdvisory::Hold, None));
        for (model, g) in self.obs.groups.iter().enumerate() {
            let probs = decisions.probs.get(model).filter(|p| p.len() == g.len());
            for (k, &i) in g.sim_index.iter().enumerate() {
                let action = decisions.actions[model][k];
                self.sim.advise(i as usize, action);
                self.taken[i as usize] = (action, probs.map(|p| p[k]));
            }
        }

        let events = self.sim.step();
        let t = &mut self.transition;
        t.joined.clear();
        t.joined.extend_from_slice(&events.entered);
        t.left.clear();
        t.left.extend(events.goals.iter().map(|g| g.id));
        t.left.extend(events.losses.iter().flat_map(|l| l.pair));
        assign(&mut self.model_of, &mut self.rng, self.config.reward_functions.len(), &events.entered);

        std::mem::swap(&mut self.obs, &mut self.prev);
        self.encode();
        let truncated = !self.sim.is_done() && self.sim.steps() >= self.config.max_steps;
        self.done = self.sim.is_done() || truncated;

        let (prev, obs, t) = (&self.prev, &self.obs, &mut self.transition);
        let events = self.sim.events();
        let groups = prev.groups.len();
        t.rewards.resize_with(groups, Vec::new);
        t.outcomes.resize_with(groups, Vec::new);
        t.intruder_actions.resize_with(groups, Vec::new);
        t.intruder_probs.resize_with(groups, Vec::new);
        let aircraft = self.sim.aircraft();
        for (model, g) in prev.groups.iter().enumerate() {
            let params = &self.config.reward_functions[model];
            let (rewards, outcomes) = (&mut t.rewards[model], &mut t.outcomes[model]);
            rewards.clear();
            outcomes.clear();
            for (k, &id) in g.agents.iter().enumerate() {
                let action = self.taken[g.sim_index[k] as usize].0;
                let lost = events.losses.iter().any(|l| l.pair.contains(&id));
                if lost {
                    rewards.push(to_f32(self.config.los_reward + params.action(action) - params.nu));
                    outcomes.push(Outcome::Los);
                    continue;
                }
                // Where the step left it: at its goal (when), or flying (its index).
                let (outcome, closest, (until, flying)) =
                    if let Some(gl) = events.goals.iter().find(|gl| gl.id == id) {
                        (Outcome::Goal, None, (gl.time, None))
                    } else {
                        let now = aircraft
                            .binary_search_by_key(&id, |a| a.id)
                            .expect("an aircraft that did not end flies on");
                        let outcome = if truncated { Outcome::Truncated } else { Outcome::Flying };
                        (outcome, obs.closest[now], (self.sim.time(), Some(now)))
                    };
                let mut reward = params.reward(closest, self.norm.separation, action);
                if self.config.delay_reward != 0.0 {
                    let (before, free_speed) = self.to_go[id.0 as usize];
                    let to_go = flying.map_or(0.0, |now| distance_to_goal(&self.sim, &aircraft[now]));
                    let lag = schedule_lag(until - self.observed_at, before - to_go, free_speed);
                    reward += self.config.delay_reward * lag / 60.0;
                }
                rewards.push(to_f32(reward));
                outcomes.push(outcome);
            }
            let (ia, ip) = (&mut t.intruder_actions[model], &mut t.intruder_probs[model]);
            ia.clear();
            ip.clear();
            let all_probs = g.intruder_sim_index.iter().all(|&j| self.taken[j as usize].1.is_some());
            for &j in &g.intruder_sim_index {
                let (action, probs) = self.taken[j as usize];
                ia.push(action);
                if all_probs {
                    ip.push(probs.expect("checked"));
                }
            }
        }
        t.done = self.done;
        self.note_progress();
        Ok(&self.transition)
    }
}

/// How far a flying aircraft is from its goal along its route, m.
fn distance_to_goal(sim: &Simulator, a: &Aircraft) -> f64 {
    sim.sector().route(a.route).length() - sim.config().goal_distance - a.along
}

/// Gives each entering aircraft a model, uniformly at random.
fn assign(model_of: &mut Vec<u8>, rng: &mut ChaCha8Rng, models: usize, entered: &[AircraftId]) {
    for id in entered {
        let i = id.0 as usize;
        if model_of.len() <= i {
            model_of.resize(i + 1, 0);
        }
        model_of[i] = u8::try_from(rng.gen_range(0..models)).expect("at most 5 reward functions");
    }
}

/// The seed of episode `i` of a run with base seed `base` (SplitMix64), so that
/// runs with nearby base seeds share no episodes.
pub fn episode_seed(base: u64, i: u64) -> u64 {
    let mut z = base.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(i.wrapping_add(1)));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
