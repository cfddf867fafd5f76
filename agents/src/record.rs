//! Episode records: everything that happened in one episode, step by step —
//! the input of `eval` and of a replay. Serialisable (JSON) as a documented
//! format: see [`EpisodeRecord`].

use crate::env::{Decisions, Env, Outcome, Transition};
use crate::obs::Observation;
use crate::policy::Policy;
use airspace::{AircraftId, Goal, LossOfSeparation, SpeedAdvisory};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The random stream the policies draw from (arrivals use 0, model assignment 1).
const POLICY_STREAM: u64 = 2;

/// One aircraft at one decision step, in SI units and the planar frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AircraftState {
    /// Identity, stable for the aircraft's life.
    pub id: AircraftId,
    /// Route index.
    pub route: usize,
    /// Model (reward function) index.
    pub model: usize,
    /// Easting, m.
    pub x: f64,
    /// Northing, m.
    pub y: f64,
    /// Along-track distance from the entry, m.
    pub along: f64,
    /// True airspeed, m/s.
    pub speed: f64,
    /// Acceleration, m/s² (−a, 0 or +a).
    pub acceleration: f64,
    /// Grid heading, radians clockwise from north.
    pub heading: f64,
    /// The advisory given at this step.
    pub advisory: SpeedAdvisory,
    /// The reward received for this step.
    pub reward: f32,
    /// How this step ended for it.
    pub outcome: Outcome,
    /// Whether a shield flew its fallback's advisory in place of the policy's.
    #[serde(default)]
    pub overridden: bool,
}

/// One decision step: the aircraft as they were at its start, with the
/// advisory each got, and the events inside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Simulated time at the start of the step, s.
    pub time: f64,
    /// Every airborne aircraft.
    pub aircraft: Vec<AircraftState>,
    /// Losses of separation inside the step.
    pub losses: Vec<LossOfSeparation>,
    /// Goals inside the step.
    pub goals: Vec<Goal>,
}

/// One aircraft of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Flight {
    /// Identity.
    pub id: AircraftId,
    /// Route index.
    pub route: usize,
    /// Model (reward function) index.
    pub model: usize,
    /// Scheduled entry time, s.
    pub scheduled: f64,
    /// Actual entry time, s (later when the entry was held).
    pub entered: f64,
}

/// A whole episode.
///
/// As JSON (`serde_json`): `{ "scenario": "A", "seed": 7, "decision_step": 12.0,
/// "policies": ["random", ...], "aircraft": 50, "flights": [Flight...],
/// "steps": [StepRecord...] }`;
/// every number in SI units (m, s, m/s, radians), positions in the
/// scenario's UTM frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Scenario name.
    pub scenario: String,
    /// Episode seed.
    pub seed: u64,
    /// Decision step, s.
    pub decision_step: f64,
    /// Name of each model's policy.
    pub policies: Vec<String>,
    /// Aircraft in the episode.
    pub aircraft: usize,
    /// Every aircraft, in id order.
    pub flights: Vec<Flight>,
    /// Every step.
    pub steps: Vec<StepRecord>,
}

impl EpisodeRecord {
    /// Aircraft that reached their goal: the episode's score.
    pub fn score(&self) -> usize {
        self.steps.iter().map(|s| s.goals.len()).sum()
    }

    /// Losses of separation (pairs).
    pub fn los_events(&self) -> usize {
        self.steps.iter().map(|s| s.losses.len()).sum()
    }

    /// Aircraft that ended in a loss of separation.
    pub fn aircraft_lost(&self) -> usize {
        self.steps.iter().map(|s| airspace::LossOfSeparation::aircraft_in(&s.losses)).sum()
    }
}

/// What an [`EpisodeObserver`] sees of one step.
pub struct StepView<'a> {
    /// The observation the decisions were made on.
    pub observation: &'a Observation,
    /// The decisions (with each policy's distributions where exposed).
    pub decisions: &'a Decisions,
    /// Per model group, the policy's predicted intent per intruder row (empty
    /// for a policy without an intent model).
    pub intents: &'a [Vec<[f32; 3]>],
    /// Per model group, which agents' advisories a shield substituted
    /// (empty for an unshielded policy).
    pub overridden: &'a [Vec<bool>],
    /// What the step did.
    pub transition: &'a Transition,
    /// The environment after the step.
    pub env: &'a Env,
}

/// Watches an episode step by step.
pub trait EpisodeObserver {
    /// Called before each step, with the environment about to be stepped.
    fn before_step(&mut self, _env: &Env) {}
    /// Called after each step.
    fn after_step(&mut self, step: &StepView<'_>);
}

/// Plays one episode with one policy per model, showing every step to `observer`.
pub fn observe_episode(
    env: &mut Env,
    policies: &mut [Box<dyn Policy>],
    seed: u64,
    observer: &mut dyn EpisodeObserver,
) {
    assert_eq!(policies.len(), env.config().reward_functions.len(), "one policy per model");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(POLICY_STREAM);
    env.reset(seed);
    let mut decisions = Decisions::default();
    let mut intents: Vec<Vec<[f32; 3]>> = vec![Vec::new(); policies.len()];
    let mut overridden: Vec<Vec<bool>> = vec![Vec::new(); policies.len()];
    let mut probs: Vec<[f32; 3]> = Vec::new();
    while !env.is_done() {
        let obs = env.observation();
        decisions.resize_for(obs);
        let norm = *env.normalisation();
        for (g, batch) in obs.groups.iter().enumerate() {
            probs.clear();
            probs.resize(batch.len(), [0.0; 3]);
            if policies[g].act(batch, &norm, &mut rng, &mut decisions.actions[g], Some(&mut probs)) {
                decisions.probs[g].clone_from(&probs);
            }
            intents[g].clear();
            if !policies[g].predicted_intent(batch, &mut intents[g]) {
                intents[g].clear();
            }
            if !policies[g].overridden(&mut overridden[g]) {
                overridden[g].clear();
            }
        }
        observer.before_step(env);
        env.step(&decisions).expect("decisions fit the observation");
        // The environment keeps the observation the step was taken from and its transition:
        // borrow both instead of copying them every step.
        let env: &Env = env;
        observer.after_step(&StepView {
            observation: env.previous_observation(),
            decisions: &decisions,
            intents: &intents,
            overridden: &overridden,
            transition: env.transition(),
            env,
        });
    }
}

/// Shows each step to two observers.
impl<A: EpisodeObserver, B: EpisodeObserver> EpisodeObserver for (A, B) {
    fn before_step(&mut self, env: &Env) {
        self.0.before_step(env);
        self.1.before_step(env);
    }

    fn after_step(&mut self, step: &StepView<'_>) {
        self.0.after_step(step);
        self.1.after_step(step);
    }
}

/// Records every step of an episode into an [`EpisodeRecord`].
#[derive(Debug, Clone, Default)]
pub struct EpisodeRecorder {
    steps: Vec<StepRecord>,
    flights: Vec<Flight>,
    pending: Vec<AircraftState>,
    time: f64,
}

impl EpisodeObserver for EpisodeRecorder {
    fn before_step(&mut self, env: &Env) {
        self.time = env.sim().time();
        self.pending.clear();
        for (i, a) in env.sim().aircraft().iter().enumerate() {
            if self.flights.last().is_none_or(|f| f.id < a.id) {
                let (route, model) = (a.route, env.model_of(a.id));
                self.flights.push(Flight {
                    id: a.id,
                    route,
                    model,
                    scheduled: a.scheduled,
                    entered: a.entered,
                });
            }
            let p = env.sim().position(i);
            self.pending.push(AircraftState {
                id: a.id,
                route: a.route,
                model: env.model_of(a.id),
                x: p.x,
                y: p.y,
                along: a.along,
                speed: a.speed,
                acceleration: a.acceleration(),
                heading: env.sim().heading(i),
                advisory: SpeedAdvisory::Hold,
                reward: 0.0,
                outcome: Outcome::Flying,
                overridden: false,
            });
        }
    }

    fn after_step(&mut self, step: &StepView<'_>) {
        let mut aircraft = std::mem::take(&mut self.pending);
        for (g, batch) in step.observation.groups.iter().enumerate() {
            for (k, &i) in batch.sim_index.iter().enumerate() {
                let a = &mut aircraft[i as usize];
                a.advisory = step.decisions.actions[g][k];
                a.reward = step.transition.rewards[g][k];
                a.outcome = step.transition.outcomes[g][k];
                a.overridden = step.overridden.get(g).and_then(|o| o.get(k)).copied().unwrap_or(false);
            }
        }
        let events = step.env.sim().events();
        self.steps.push(StepRecord {
            time: self.time,
            aircraft,
            losses: events.losses.clone(),
            goals: events.goals.clone(),
        });
    }
}

impl EpisodeRecorder {
    /// The record of the episode just played, by the policies named (one a model).
    pub fn finish(self, env: &Env, policies: Vec<String>, seed: u64) -> EpisodeRecord {
        EpisodeRecord {
            scenario: env.scenario().name.clone(),
            seed,
            decision_step: env.scenario().sim.decision_step,
            policies,
            aircraft: env.scenario().traffic.aircraft,
            flights: self.flights,
            steps: self.steps,
        }
    }
}

/// Plays one episode with one policy per model and records it.
pub fn record_episode(env: &mut Env, policies: &mut [Box<dyn Policy>], seed: u64) -> EpisodeRecord {
    let mut rec = EpisodeRecorder::default();
    observe_episode(env, policies, seed, &mut rec);
    rec.finish(env, policies.iter().map(|p| p.name()).collect(), seed)
}
