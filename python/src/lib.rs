//! `maasa_env._core`: the Rust side of the Python binding.
//!
//! `evaluate` flies test episodes of a baseline or a trained policy as
//! `cargo xtask eval --json` does (the same code: `learning::run_folder`
//! and `eval::Summary`). `policy::TrainedPolicy` (`maasa_env.Policy`) is a
//! trained policy acting on batches of these arrays. [`VecEnv`] steps `E` copies of the environment in one call
//! with the GIL released (the copies in parallel on rayon's threads). Its
//! arrays are laid out by *slot*: slot `i` of an environment is the
//! aircraft with id `i` of the current episode, so every array has a fixed
//! shape, `(E, N, …)` with `N` the scenario's aircraft per episode and `K`
//! the most intruders an agent observes:
//!
//! | key | shape, dtype | meaning |
//! |---|---|---|
//! | `own` | `(E, N, 8)` f32 | ownship features (`agents::obs`) |
//! | `intruders` | `(E, N, K, 10)` f32 | intruder features, nearest first, zero-padded |
//! | `mask` | `(E, N, K)` bool | which intruder rows are real |
//! | `active` | `(E, N)` bool | the aircraft is flying and must be given an action |
//! | `model` | `(E, N)` i64 | its reward function, 0-based (R1 = 0); −1 before it entered |
//! | `reward` | `(E, N)` f32 | the reward of the step just taken (0 for those that did not act) |
//! | `terminated` | `(E, N)` bool | reached its goal or lost separation in that step |
//! | `truncated` | `(E, N)` bool | the episode was cut by `max_steps` in that step |
//! | `intent` | `(E, N, K)` i8 | the action each intruder of the observation it acted on took (0–2; −1 padding) |
//! | `done`, `seed`, `score`, `los_pairs`, `steps` | `(E,)` | per environment: over, its episode seed, goals and LOS pairs so far, decision steps |
//! | `overrides` | `(E,)` u64 | with `shield=`: the advisories the shield substituted so far this episode |
//!
//! With `shield="mvp"` (or any non-learned controller as the fallback,
//! `"rule-shared"`, `"shielded-rule-shared"`, with a substitution rule:
//! `"mvp:always"`, [`agents::ShieldSpec`]) the actions given are flown under
//! [`agents::Shield`]: where the shield predicts a loss of separation under
//! an action, it flies its fallback's instead (the replay draws each
//! override).
//!
//! Observations of aircraft that ended in the step are zero (they are no
//! longer encoded); a truncated aircraft is still flying and keeps its real
//! observation, for bootstrapping. Actions are `(E, N)` integers, 0
//! decelerate, 1 hold, 2 accelerate, read at the active slots only.
//!
//! A finished environment restarts at the next `step` with `autoreset=True`
//! (gymnasium's next-step mode: that call's actions for it are ignored);
//! without, it waits, done, while the others play on, and `step` raises
//! once every episode is over.
//!
//! The same seed gives the same episode as `cargo xtask eval` (both call
//! [`agents::Env::reset`]), whatever the number of threads.

use agents::{
    episode_seed as seed_of, Decisions, Env, EnvConfig, EpisodeObserver, EpisodeRecord, EpisodeRecorder,
};
use agents::{
    IntruderRule, ModelBatch, Normalisation, Outcome, Policy, RewardParams, Shield, ShieldSpec, StepView,
    INTRUDER_FEATURES, OWNSHIP_FEATURES,
};
use airspace::{LosDetection, SpeedAdvisory};
use ndarray::{Array1, Array2, Array3, Array4};
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use scenarios::Scenario;

mod policy;

/// The arrays of one call, every environment's slots (see the module
/// docs). Made zeroed each call (the allocator hands back zeroed pages), so
/// an environment writes only its active rows: a call costs the agents
/// flying, not `E · N · K`.
struct Arrays {
    own: Array3<f32>,
    intruders: Array4<f32>,
    mask: Array3<bool>,
    active: Array2<bool>,
    model: Array2<i64>,
    reward: Array2<f32>,
    terminated: Array2<bool>,
    truncated: Array2<bool>,
    intent: Array3<i8>,
}

impl Arrays {
    fn new(e: usize, n: usize, k: usize) -> Self {
        Self {
            own: Array3::zeros((e, n, OWNSHIP_FEATURES)),
            intruders: Array4::zeros((e, n, k, INTRUDER_FEATURES)),
            mask: Array3::from_elem((e, n, k), false),
            active: Array2::from_elem((e, n), false),
            model: Array2::from_elem((e, n), -1),
            reward: Array2::zeros((e, n)),
            terminated: Array2::from_elem((e, n), false),
            truncated: Array2::from_elem((e, n), false),
            intent: Array3::from_elem((e, n, k), -1),
        }
    }

    /// Every environment's rows, as disjoint slices (for writing them in parallel).
    fn lanes(&mut self) -> Vec<LaneRows<'_>> {
        let (e, n, k) = (self.intent.dim().0, self.intent.dim().1, self.intent.dim().2);
        fn chunks<T>(a: &mut [T], e: usize) -> std::slice::ChunksMut<'_, T> {
            let size = a.len() / e.max(1);
            a.chunks_mut(size.max(1))
        }
        let slice = "a fresh array is contiguous";
        let own = chunks(self.own.as_slice_mut().expect(slice), e);
        let intruders = chunks(self.intruders.as_slice_mut().expect(slice), e);
        let mask = chunks(self.mask.as_slice_mut().expect(slice), e);
        let active = chunks(self.active.as_slice_mut().expect(slice), e);
        let model = chunks(self.model.as_slice_mut().expect(slice), e);
        let reward = chunks(self.reward.as_slice_mut().expect(slice), e);
        let terminated = chunks(self.terminated.as_slice_mut().expect(slice), e);
        let truncated = chunks(self.truncated.as_slice_mut().expect(slice), e);
        let intent = chunks(self.intent.as_slice_mut().expect(slice), e);
        own.zip(intruders)
            .zip(mask)
            .zip(active)
            .zip(model)
            .zip(reward)
            .zip(terminated)
            .zip(truncated)
            .zip(intent)
            .map(
                |(
                    (((((((own, intruders), mask), active), model), reward), terminated), truncated),
                    intent,
                )| {
                    LaneRows { k, own, intruders, mask, active, model, reward, terminated, truncated, intent }
                },
            )
            .take(if n == 0 { 0 } else { e })
            .collect()
    }
}

/// One environment's part of [`Arrays`], flat, slot-major.
struct LaneRows<'a> {
    k: usize,
    own: &'a mut [f32],
    intruders: &'a mut [f32],
    mask: &'a mut [bool],
    active: &'a mut [bool],
    model: &'a mut [i64],
    reward: &'a mut [f32],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    intent: &'a mut [i8],
}

impl LaneRows<'_> {
    /// Writes the environment's observation (and the outcome of the step
    /// that led to it, when `outcome`); nobody is active once it is done.
    fn write(self, lane: &Lane, outcome: bool) {
        let (env, k) = (&lane.env, self.k);
        self.model.copy_from_slice(&lane.model);
        let done = env.is_done();
        for g in &env.observation().groups {
            for (a, id) in g.agents.iter().enumerate() {
                let slot = id.0 as usize;
                self.active[slot] = !done;
                self.own[slot * OWNSHIP_FEATURES..(slot + 1) * OWNSHIP_FEATURES]
                    .copy_from_slice(g.rows.own_row(a));
                for (j, r) in g.rows.intruder_range(a).enumerate() {
                    let row = (slot * k + j) * INTRUDER_FEATURES;
                    self.mask[slot * k + j] = true;
                    self.intruders[row..row + INTRUDER_FEATURES].copy_from_slice(g.rows.intruder_row(r));
                }
            }
        }
        if !outcome {
            return;
        }
        let (prev, t) = (env.previous_observation(), env.transition());
        for (g, batch) in prev.groups.iter().enumerate() {
            for (a, id) in batch.agents.iter().enumerate() {
                let slot = id.0 as usize;
                self.reward[slot] = t.rewards[g][a];
                match t.outcomes[g][a] {
                    Outcome::Goal | Outcome::Los => self.terminated[slot] = true,
                    Outcome::Truncated => self.truncated[slot] = true,
                    Outcome::Flying => {}
                }
                for (j, r) in batch.rows.intruder_range(a).enumerate() {
                    self.intent[slot * k + j] = t.intruder_actions[g][r] as i8;
                }
            }
        }
    }
}

/// What the last call did to an environment.
#[derive(Clone, Copy, PartialEq)]
enum LastCall {
    /// Reset: nobody acted.
    Reset,
    /// Stepped: the transition is the step's.
    Stepped,
    /// Done and left alone (no autoreset): nothing happened.
    Waited,
}

/// One environment of the batch and its episode's running counts.
struct Lane {
    env: Env,
    decisions: Decisions,
    /// Each slot's model, −1 before the aircraft entered.
    model: Vec<i64>,
    last: LastCall,
    /// Episodes started, for the next seed.
    episodes: u64,
    seed: u64,
    score: u64,
    los_pairs: u64,
    recorder: Option<EpisodeRecorder>,
    last_record: Option<EpisodeRecord>,
    /// One shield per model group (none without `shield=`), and what they
    /// did. In a mutex only to make the lane shareable (the arrays are read
    /// from lanes in parallel); stepping has it exclusively, without locking.
    shields: std::sync::Mutex<Vec<Shield>>,
    overridden: Vec<Vec<bool>>,
    overrides: u64,
}

/// The actions Python gave, left as they are: the policy a shield watches.
struct PythonActions;

impl Policy for PythonActions {
    fn name(&self) -> String {
        "python".into()
    }

    fn act(
        &mut self,
        _: &ModelBatch,
        _: &Normalisation,
        _: &mut dyn rand::RngCore,
        _: &mut [SpeedAdvisory],
        _: Option<&mut [[f32; 3]]>,
    ) -> bool {
        false
    }
}

/// A Python callable as a policy: `policy(model, own, intruders, mask)` on
/// one model's agents at one decision step — `own` `(B, 8)` f32,
/// `intruders` `(B, K, 10)` f32 (nearest first, zero-padded), `mask`
/// `(B, K)` bool, as [`VecEnv`] lays them out — returning `B` actions 0–2.
/// A failure is kept (the agents hold meanwhile) and raised once the
/// evaluation is over.
struct Callable {
    callable: Py<PyAny>,
    model: usize,
    max_intruders: usize,
    failure: std::sync::Arc<std::sync::Mutex<Option<String>>>,
}

impl Callable {
    fn call(&self, batch: &ModelBatch, actions: &mut [SpeedAdvisory]) -> Result<(), String> {
        let (b, k) = (batch.len(), self.max_intruders);
        let mut own = Array2::<f32>::zeros((b, OWNSHIP_FEATURES));
        let mut intruders = Array3::<f32>::zeros((b, k, INTRUDER_FEATURES));
        let mut mask = Array2::<bool>::from_elem((b, k), false);
        for i in 0..b {
            own.row_mut(i).iter_mut().zip(batch.rows.own_row(i)).for_each(|(o, &x)| *o = x);
            for (j, r) in batch.rows.intruder_range(i).take(k).enumerate() {
                mask[(i, j)] = true;
                let row = batch.rows.intruder_row(r);
                intruders.slice_mut(ndarray::s![i, j, ..]).iter_mut().zip(row).for_each(|(o, &x)| *o = x);
            }
        }
        Python::attach(|py| {
            let out = self
                .callable
                .call1(
                    py,
                    (self.model, own.into_pyarray(py), intruders.into_pyarray(py), mask.into_pyarray(py)),
                )
                .map_err(|e| format!("the policy raised: {e}"))?;
            let given: Vec<i64> =
                out.extract(py).map_err(|e| format!("the policy returned no list of actions: {e}"))?;
            if given.len() != b {
                return Err(format!("the policy returned {} actions for {b} agents", given.len()));
            }
            for (a, &g) in actions.iter_mut().zip(&given) {
                *a = match g {
                    0 => SpeedAdvisory::Decelerate,
                    1 => SpeedAdvisory::Hold,
                    2 => SpeedAdvisory::Accelerate,
                    other => return Err(format!("the policy returned action {other}: expected 0, 1 or 2")),
                };
            }
            Ok(())
        })
    }
}

impl Policy for Callable {
    fn name(&self) -> String {
        "python".into()
    }

    fn act(
        &mut self,
        batch: &ModelBatch,
        _: &Normalisation,
        _: &mut dyn rand::RngCore,
        actions: &mut [SpeedAdvisory],
        _: Option<&mut [[f32; 3]]>,
    ) -> bool {
        let mut failure = self.failure.lock().unwrap_or_else(|e| e.into_inner());
        if failure.is_some() {
            actions.fill(SpeedAdvisory::Hold);
        } else if let Err(e) = self.call(batch, actions) {
            actions.fill(SpeedAdvisory::Hold);
            *failure = Some(e);
        }
        false
    }
}

impl Lane {
    fn reset(&mut self, seed: u64, record: bool) {
        self.episodes += 1;
        self.seed = seed;
        self.score = 0;
        self.los_pairs = 0;
        self.overrides = 0;
        self.recorder = record.then(EpisodeRecorder::default);
        self.env.reset(seed);
        self.model.fill(-1);
        self.note_models();
        self.last = LastCall::Reset;
    }

    fn note_models(&mut self) {
        for g in &self.env.observation().groups {
            for id in &g.agents {
                self.model[id.0 as usize] = g.model as i64;
            }
        }
    }

    /// Checks the actions of the active slots, before any environment moves.
    fn check(&self, lane: usize, actions: ndarray::ArrayView1<'_, i64>) -> Result<(), String> {
        if self.env.is_done() {
            return Ok(());
        }
        for g in &self.env.observation().groups {
            for id in &g.agents {
                let slot = id.0 as usize;
                let a = actions[slot];
                if !(0..=2).contains(&a) {
                    return Err(format!(
                        "environment {lane}, agent aircraft_{slot}: action {a} is not 0 (decelerate), 1 (hold) or 2 (accelerate)"
                    ));
                }
            }
        }
        Ok(())
    }

    fn step(&mut self, actions: &[i64]) {
        let obs = self.env.observation();
        self.decisions.resize_for(obs);
        for (g, batch) in obs.groups.iter().enumerate() {
            for (k, id) in batch.agents.iter().enumerate() {
                // Checked to be 0, 1 or 2 by the caller.
                let a = usize::try_from(actions[id.0 as usize]).ok().and_then(SpeedAdvisory::from_index);
                self.decisions.actions[g][k] = a.expect("actions are checked before a step");
            }
        }
        let shields = self.shields.get_mut().unwrap_or_else(|e| e.into_inner());
        if !shields.is_empty() {
            let norm = *self.env.normalisation();
            // The fallbacks (MVP, the rule) draw no random numbers.
            let mut rng = rand::rngs::mock::StepRng::new(0, 0);
            self.overridden.resize(obs.groups.len(), Vec::new());
            for (g, batch) in obs.groups.iter().enumerate() {
                let shield = &mut shields[g];
                shield.act(batch, &norm, &mut rng, &mut self.decisions.actions[g], None);
                shield.overridden(&mut self.overridden[g]);
                self.overrides += shield.take_shield_counts().map_or(0, |c| c.1);
            }
        }
        if let Some(r) = &mut self.recorder {
            r.before_step(&self.env);
        }
        self.env.step(&self.decisions).expect("the decisions were fitted to the observation");
        let events = self.env.simulator().events();
        self.score += events.goals.len() as u64;
        self.los_pairs += events.losses.len() as u64;
        self.note_models();
        self.last = LastCall::Stepped;
        if let Some(r) = &mut self.recorder {
            let env = &self.env;
            r.after_step(&StepView {
                observation: env.previous_observation(),
                decisions: &self.decisions,
                intents: &[],
                overridden: &self.overridden,
                transition: env.transition(),
                env,
            });
        }
        if self.env.is_done() {
            if let Some(r) = self.recorder.take() {
                let names = vec!["python".to_string(); self.env.config().reward_functions.len()];
                self.last_record = Some(r.finish(&self.env, names, self.seed));
            }
        }
    }
}

/// `E` environments over one scenario, stepped together (see the module docs).
#[pyclass(module = "maasa_env._core")]
pub struct VecEnv {
    lanes: Vec<Lane>,
    scenario: Scenario,
    base_seed: u64,
    autoreset: bool,
    record: bool,
    max_intruders: usize,
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

#[pymethods]
impl VecEnv {
    /// `num_envs` environments over `scenario` (a built-in name or a sector file).
    #[new]
    #[pyo3(signature = (scenario, num_envs=1, models=3, max_intruders=None, seed=0, intruders="reachable", los_detection=None, los_reward=None, max_steps=None, autoreset=false, record=false, shield=None, delay_reward=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: &str,
        num_envs: usize,
        models: usize,
        max_intruders: Option<usize>,
        seed: u64,
        intruders: &str,
        los_detection: Option<&str>,
        los_reward: Option<f64>,
        max_steps: Option<u64>,
        autoreset: bool,
        record: bool,
        shield: Option<&str>,
        delay_reward: Option<f64>,
    ) -> PyResult<Self> {
        let scenario = load_scenario(scenario, los_detection)?;
        let reward_functions = reward_functions(models)?;
        const MAX_ENVS: usize = 4096;
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(value_error(format!("num_envs must be 1 to {MAX_ENVS}, got {num_envs}")));
        }
        let defaults = EnvConfig::default();
        let config = EnvConfig {
            reward_functions,
            max_intruders: max_intruders.unwrap_or(defaults.max_intruders),
            intruders: intruder_rule(intruders)?,
            los_reward: los_reward.unwrap_or(defaults.los_reward),
            delay_reward: delay_reward.unwrap_or(defaults.delay_reward),
            max_steps: max_steps.unwrap_or(defaults.max_steps),
            ..defaults
        };
        checked_max_intruders(config.max_intruders)?;
        if !config.los_reward.is_finite() {
            return Err(value_error(format!("los_reward must be finite, got {}", config.los_reward)));
        }
        if !(config.delay_reward.is_finite() && config.delay_reward <= 0.0) {
            return Err(value_error(format!(
                "delay_reward must be a number <= 0, got {}",
                config.delay_reward
            )));
        }
        let (n, k) = (scenario.traffic.aircraft, config.max_intruders);
        let spec = shield.map(str::parse::<ShieldSpec>).transpose().map_err(value_error)?;
        let shields = |models: usize| -> Vec<Shield> {
            spec.map_or(Vec::new(), |s| {
                let shields = s.for_scenario(&scenario);
                (0..models).map(|_| shields.wrap(Box::new(PythonActions))).collect()
            })
        };
        let lanes = (0..num_envs)
            .map(|_| {
                Ok(Lane {
                    env: Env::new(scenario.clone(), config.clone()).map_err(value_error)?,
                    decisions: Decisions::default(),
                    model: vec![-1; n],
                    last: LastCall::Waited,
                    episodes: 0,
                    seed: 0,
                    score: 0,
                    los_pairs: 0,
                    recorder: None,
                    last_record: None,
                    shields: std::sync::Mutex::new(shields(config.reward_functions.len())),
                    overridden: Vec::new(),
                    overrides: 0,
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        Ok(Self { lanes, scenario, base_seed: seed, autoreset, record, max_intruders: k })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.lanes.len()
    }

    /// Aircraft per episode: the number of slots.
    #[getter]
    fn num_agents(&self) -> usize {
        self.scenario.traffic.aircraft
    }

    /// Most intruder rows per agent.
    #[getter]
    fn max_intruders(&self) -> usize {
        self.max_intruders
    }

    /// Number of reward functions.
    #[getter]
    fn models(&self) -> usize {
        self.lanes[0].env.config().reward_functions.len()
    }

    /// The scenario's name.
    #[getter]
    fn scenario(&self) -> String {
        self.scenario.name.clone()
    }

    /// Starts a new episode in every environment: with `seed`, environment
    /// `e` plays `episode_seed(seed, e)` and the run's later episodes follow
    /// from it; without, each continues the run's own sequence.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyDict>> {
        if let Some(s) = seed {
            self.base_seed = s;
            for l in &mut self.lanes {
                l.episodes = 0;
            }
        }
        let (base, record, e) = (self.base_seed, self.record, self.lanes.len() as u64);
        py.detach(|| {
            self.lanes.par_iter_mut().enumerate().for_each(|(i, l)| {
                let seed = seed_of(base, l.episodes * e + i as u64);
                l.reset(seed, record);
            })
        });
        self.arrays(py)
    }

    /// Steps every environment with `actions` (`(E, N)` integers). An
    /// environment whose episode ended restarts when `autoreset` is set
    /// (its actions are then ignored), else waits; raises once all are over.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, i64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let actions = actions.as_array();
        let want = (self.lanes.len(), self.num_agents());
        if actions.dim() != want {
            return Err(value_error(format!(
                "actions have shape {:?}, expected {want:?} (environments, agents)",
                actions.dim()
            )));
        }
        if !self.autoreset && self.lanes.iter().all(|l| l.env.is_done()) {
            return Err(value_error("every episode is over: call reset"));
        }
        for (i, l) in self.lanes.iter().enumerate() {
            l.check(i, actions.row(i)).map_err(value_error)?;
        }
        let actions: Vec<i64> = actions.iter().copied().collect();
        let (base, record, autoreset, e) =
            (self.base_seed, self.record, self.autoreset, self.lanes.len() as u64);
        py.detach(|| {
            self.lanes.par_iter_mut().zip(actions.par_chunks(want.1)).enumerate().for_each(|(i, (l, a))| {
                if l.env.is_done() && autoreset {
                    let seed = seed_of(base, l.episodes * e + i as u64);
                    l.reset(seed, record);
                } else if l.env.is_done() {
                    l.last = LastCall::Waited;
                } else {
                    l.step(a);
                }
            })
        });
        self.arrays(py)
    }

    /// The replay page (HTML) of environment `env`'s last finished episode
    /// (or the current one so far), when made with `record=True`.
    #[pyo3(signature = (env=0))]
    fn replay_html(&self, env: usize) -> PyResult<String> {
        let lane = self.lanes.get(env).ok_or_else(|| value_error(format!("no environment {env}")))?;
        let record = match (&lane.recorder, &lane.last_record) {
            (Some(r), _) => r.clone().finish(&lane.env, vec!["python".to_string(); self.models()], lane.seed),
            (None, Some(r)) => r.clone(),
            (None, None) => {
                return Err(value_error(
                    "nothing recorded: make the environment with record=True and reset it",
                ))
            }
        };
        Ok(eval::replay::replay_html(&self.scenario, &record))
    }
}

impl VecEnv {
    /// The batch's arrays (one allocation an array a call, none an agent).
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = &self.lanes;
        let mut a = Arrays::new(l.len(), self.num_agents(), self.max_intruders);
        py.detach(|| {
            a.lanes()
                .into_par_iter()
                .zip(l.par_iter())
                .for_each(|(rows, lane)| rows.write(lane, lane.last == LastCall::Stepped))
        });
        let d = PyDict::new(py);
        d.set_item("own", a.own.into_pyarray(py))?;
        d.set_item("intruders", a.intruders.into_pyarray(py))?;
        d.set_item("mask", a.mask.into_pyarray(py))?;
        d.set_item("active", a.active.into_pyarray(py))?;
        d.set_item("model", a.model.into_pyarray(py))?;
        d.set_item("reward", a.reward.into_pyarray(py))?;
        d.set_item("terminated", a.terminated.into_pyarray(py))?;
        d.set_item("truncated", a.truncated.into_pyarray(py))?;
        d.set_item("intent", a.intent.into_pyarray(py))?;
        let per = |f: fn(&Lane) -> u64| l.iter().map(f).collect::<Array1<u64>>().into_pyarray(py);
        d.set_item("done", l.iter().map(|l| l.env.is_done()).collect::<Array1<bool>>().into_pyarray(py))?;
        d.set_item("seed", per(|l| l.seed))?;
        d.set_item("score", per(|l| l.score))?;
        d.set_item("los_pairs", per(|l| l.los_pairs))?;
        d.set_item("steps", per(|l| l.env.simulator().steps()))?;
        d.set_item("overrides", per(|l| l.overrides))?;
        Ok(d)
    }
}

/// Test episodes of a policy, as `cargo xtask eval --json` flies and
/// reports them (the same episodes, figures and JSON): `policy` is a
/// non-learned controller's name (random, hold, rule, rule-shared, mvp, planner, shielded-NAME), a run folder of `cargo xtask
/// train` (its best weights, tested with the sight it was trained with), a
/// checkpoint file, or a Python callable ([`Callable`]). Returns the JSON
/// text; the GIL is released but while a callable runs.
#[pyfunction]
#[pyo3(signature = (scenario, policy, episodes=200, seed=eval::TEST_SEED_BASE, models=3, shield=None, los_detection=None, greedy=false, intruders=None, max_intruders=None))]
#[allow(clippy::too_many_arguments)]
fn evaluate(
    py: Python<'_>,
    scenario: &str,
    policy: &Bound<'_, PyAny>,
    episodes: usize,
    seed: u64,
    models: usize,
    shield: Option<&str>,
    los_detection: Option<&str>,
    greedy: bool,
    intruders: Option<&str>,
    max_intruders: Option<usize>,
) -> PyResult<String> {
    if !(1..=eval::MAX_TEST_EPISODES).contains(&episodes) {
        return Err(value_error(format!(
            "episodes must be 1 to {}, got {episodes}",
            eval::MAX_TEST_EPISODES
        )));
    }
    let scenario = load_scenario(scenario, los_detection)?;
    let reward_functions = reward_functions(models)?;
    let failure = std::sync::Arc::new(std::sync::Mutex::new(None));
    let mut config = EnvConfig { reward_functions, ..EnvConfig::default() };
    if let Some(rule) = intruders {
        config.intruders = intruder_rule(rule)?;
    }
    if let Some(k) = max_intruders {
        config.max_intruders = checked_max_intruders(k)?;
    }
    let (name, make): (String, learning::run_folder::Factory) = if let Ok(name) = policy.extract::<String>() {
        let make = learning::run_folder::policies(&name, &scenario, models, greedy, learning::Precision::F32)
            .map_err(value_error)?;
        (name, make)
    } else if let Ok(trained) = policy.extract::<PyRef<'_, policy::TrainedPolicy>>() {
        (trained.weights_path().to_owned(), trained.greedy_factory(models)?)
    } else if policy.is_callable() {
        let (callable, failure) = (policy.clone().unbind(), failure.clone());
        let max_intruders = config.max_intruders;
        let make: learning::run_folder::Factory = Box::new(move |model| {
            let callable = Python::attach(|py| callable.clone_ref(py));
            Box::new(Callable { callable, model, max_intruders, failure: failure.clone() })
        });
        ("python".to_owned(), make)
    } else {
        return Err(value_error("policy must be a name, a path or a callable"));
    };
    let policy = name.as_str();
    let make: learning::run_folder::Factory = match shield.map(str::parse::<ShieldSpec>).transpose() {
        Err(e) => return Err(value_error(e)),
        Ok(None) => make,
        Ok(Some(spec)) => {
            let shields = spec.for_scenario(&scenario);
            Box::new(move |m| Box::new(shields.wrap(make(m))))
        }
    };
    let baseline = policy.parse::<agents::Controller>().is_ok() || policy == "python";
    let path = std::path::Path::new(policy);
    if !baseline {
        if let Some(trained) = learning::run_folder::trained_env(path).map_err(value_error)? {
            if intruders.is_some() || max_intruders.is_some() {
                return Err(value_error(format!(
                    "{policy} is tested with the sight it was trained with: drop intruders and max_intruders"
                )));
            }
            config.intruders = trained.intruders;
            config.max_intruders = trained.max_intruders;
            config.intruder_radius = trained.intruder_radius;
        }
    }
    let e = py.detach(|| eval::evaluate(&scenario, &config, &*make, episodes, seed));
    if let Some(why) = failure.lock().unwrap_or_else(|e| e.into_inner()).take() {
        return Err(value_error(why));
    }
    let weights = (!baseline).then(|| learning::run_folder::weights_file(path).display().to_string());
    serde_json::to_string(&eval::Summary::of(&e, &scenario, (policy, shield), weights, &config))
        .map_err(value_error)
}

/// A built-in scenario or sector file, under `los_detection` when given.
fn load_scenario(name: &str, los_detection: Option<&str>) -> PyResult<Scenario> {
    let mut scenario = Scenario::load(name).map_err(value_error)?;
    if let Some(d) = los_detection {
        scenario.sim.los_detection = d.parse::<LosDetection>().ok().ok_or_else(|| {
            value_error(format!("unknown los_detection `{d}`: expected exact or intruders-at-steps"))
        })?;
    }
    Ok(scenario)
}

/// The intruder rule a name names.
fn intruder_rule(name: &str) -> PyResult<IntruderRule> {
    name.parse::<IntruderRule>()
        .ok()
        .ok_or_else(|| value_error(format!("unknown intruders `{name}`: expected reachable, zones or paper")))
}

/// An intruder cap, checked.
fn checked_max_intruders(k: usize) -> PyResult<usize> {
    if (1..=256).contains(&k) {
        Ok(k)
    } else {
        Err(value_error(format!("max_intruders must be 1 to 256, got {k}")))
    }
}

/// The first `models` reward functions of Table III, checked.
fn reward_functions(models: usize) -> PyResult<Vec<RewardParams>> {
    let all = RewardParams::TABLE_III.len();
    if !(1..=all).contains(&models) {
        return Err(value_error(format!(
            "models must be 1 to {all} (the reward functions of Table III), got {models}"
        )));
    }
    Ok(RewardParams::first(models))
}

/// The seed of episode `i` of a run with base seed `base`, as `cargo xtask eval` uses.
#[pyfunction]
fn episode_seed(base: u64, i: u64) -> u64 {
    seed_of(base, i)
}

/// A network's framework and attention by name, checked.
fn network_form(framework: &str, attention: &str) -> PyResult<(learning::Framework, learning::Attention)> {
    let f = framework
        .parse::<learning::Framework>()
        .map_err(|_| value_error(format!("unknown framework `{framework}`: expected maasa or d2mav-a")))?;
    let a = attention
        .parse::<learning::Attention>()
        .map_err(|_| value_error(format!("unknown attention `{attention}`: expected scaled or authors")))?;
    Ok((f, a))
}

/// The network of `framework` (`"maasa"` or `"d2mav-a"`) with `attention`
/// (`"scaled"` or `"authors"`) as data, JSON ([`learning::program`]): its
/// layers and its forward pass recorded from the Rust pass, for
/// `maasa_env.network` to run.
#[pyfunction]
#[pyo3(signature = (framework="maasa", attention="scaled"))]
fn network_program(framework: &str, attention: &str) -> PyResult<String> {
    let (f, a) = network_form(framework, attention)?;
    Ok(serde_json::to_string(&learning::program::program(f, a)).expect("a program serialises"))
}

/// The bytes of a checkpoint of networks trained elsewhere
/// (`learning::checkpoint::encode_weights`): `weights` one dict a model,
/// `NAME.weight` / `NAME.bias` to float32 arrays, as `load_checkpoint`
/// gives them; refused, naming the tensor, where one is missing, extra,
/// mis-shaped or not finite.
#[pyfunction]
#[pyo3(signature = (weights, framework="maasa", attention="scaled", scenario="elsewhere"))]
fn encode_checkpoint<'py>(
    py: Python<'py>,
    weights: Vec<std::collections::HashMap<String, numpy::PyReadonlyArrayDyn<'py, f32>>>,
    framework: &str,
    attention: &str,
    scenario: &str,
) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    let (f, a) = network_form(framework, attention)?;
    let named: Vec<learning::params::NamedValues> = weights
        .iter()
        .map(|model| {
            model
                .iter()
                .map(|(name, array)| {
                    let array = array.as_array();
                    (name.clone(), (array.shape().to_vec(), array.iter().copied().collect()))
                })
                .collect()
        })
        .collect();
    let bytes = learning::checkpoint::encode_weights(f, a, scenario, &named).map_err(value_error)?;
    Ok(pyo3::types::PyBytes::new(py, &bytes))
}

/// The Rust side of `maasa_env`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<VecEnv>()?;
    m.add_class::<policy::TrainedPolicy>()?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(network_program, m)?)?;
    m.add_function(wrap_pyfunction!(encode_checkpoint, m)?)?;
    m.add("TEST_SEED_BASE", eval::TEST_SEED_BASE)?;
    m.add("OWNSHIP_FEATURES", OWNSHIP_FEATURES)?;
    m.add("INTRUDER_FEATURES", INTRUDER_FEATURES)?;
    Ok(())
}
