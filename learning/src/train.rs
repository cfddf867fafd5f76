//! Heterogeneous training: one network per reward function, all trained at
//! once in the same airspace. Each update plays `episodes_per_update`
//! episodes on `workers` threads with the current weights (every episode from
//! its own seed, so results do not depend on the number of workers), then
//! runs PPO on each model's transitions (agents of model m train model m
//! only).

use crate::arch::Framework;
use crate::checkpoint::{self, CheckpointError, Meta};
use crate::infer::InferenceNet;
use crate::kickstart::{Kickstart, Teaching};
use crate::net::Network;
use crate::ops::Attention;
use crate::params::{glorot_init, orthogonal_init, Adam, CpuGrads, CpuNet};
use crate::ppo::{update, Init, NonFiniteLoss, PpoConfig, UpdateStats};
use crate::rollout::{play_lockstep, EpisodeRollout, Gae, Samples};
use agents::{episode_seed, Env, EnvConfig, EnvError};
use dfdx::optim::AdamConfig;
use dfdx::prelude::*;
use kernels::PrecisionUnavailable;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use scenarios::Scenario;
use serde::{Deserialize, Serialize};
use std::path::Path;
use thiserror::Error;

/// The random stream of an episode's action sampling.
const ACTION_STREAM: u64 = 3;

/// Training settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// MAASA or D2MAV-A.
    pub framework: Framework,
    /// The form of the networks' attention (left out of files when the default).
    #[serde(default, skip_serializing_if = "Attention::is_default")]
    pub attention: Attention,
    /// Environment (its `models` are the reward functions, one network each).
    pub env: EnvConfig,
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// Training episodes in all (for learning-rate annealing).
    pub episodes: u64,
    /// Episodes played between two updates.
    pub episodes_per_update: usize,
    /// Threads playing episodes.
    pub workers: usize,
    /// Episodes a worker plays in lockstep, batching inference over all
    /// their agents. Episodes are grouped by index, not by worker, so results
    /// do not depend on `workers`.
    #[serde(default = "default_lockstep")]
    pub lockstep: usize,
    /// Seed of everything.
    pub seed: u64,
    /// Pull the policy towards a teacher's advisories early in the run
    /// ([`crate::kickstart`]); none by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kickstart: Option<Kickstart>,
}

impl TrainConfig {
    /// The tuned preset ([`Preset::Tuned`]) with 3 models for `framework`.
    pub fn new(framework: Framework, episodes: u64, seed: u64) -> Self {
        Self::preset(Preset::Tuned, framework, episodes, seed)
    }

    /// A named preset with 3 models for `framework`.
    pub fn preset(preset: Preset, framework: Framework, episodes: u64, seed: u64) -> Self {
        let (ppo, episodes_per_update) = preset.ppo();
        Self {
            framework,
            attention: preset.attention(),
            env: EnvConfig { los_reward: preset.los_reward(), ..EnvConfig::default() },
            ppo,
            episodes,
            episodes_per_update,
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            lockstep: default_lockstep(),
            seed,
            kickstart: None,
        }
    }
}

/// Named sets of the PPO settings where the paper is silent. Both keep the
/// paper's Table I (γ, λ, ε, β, the loss); they differ in batching,
/// optimisation and initialisation.
#[derive(strum::IntoStaticStr, strum::EnumString, strum::VariantArray)]
#[strum(serialize_all = "kebab-case")]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Tuned on 2 cores (`docs/convergence.md` measures it against its
    /// variants): 4 episodes per update, 2 epochs of minibatch 256,
    /// gradient-norm clip 0.5, orthogonal initialisation, learning rate 1e-3
    /// annealed to 0 over the budget, and a loss of separation paid
    /// [`agents::LOS_REWARD_TUNED`] = −5 in training (the paper: −1; tests
    /// count aircraft, whatever the training reward). Named `ours` before
    /// 2026-12-21, which `--preset` and files still read.
    #[default]
    #[strum(to_string = "tuned", serialize = "ours")]
    #[serde(alias = "ours")]
    Tuned,
    /// The paper's authors' code: one episode from each of 75 workers per
    /// update, 8 epochs of minibatch 512, no gradient clipping, Glorot
    /// initialisation, Table I's learning rate 1e-4, their attention
    /// ([`Attention::Authors`]) and the paper's LOS reward −1.
    Paper,
}

impl Preset {
    /// The name used in flags and reports.
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// The form of the networks' attention.
    pub fn attention(self) -> Attention {
        match self {
            Preset::Tuned => Attention::Scaled,
            Preset::Paper => Attention::Authors,
        }
    }

    /// The state reward of the step that ends in a loss of separation, in training.
    pub fn los_reward(self) -> f64 {
        match self {
            Preset::Tuned => agents::LOS_REWARD_TUNED,
            Preset::Paper => agents::LOS_REWARD_PAPER,
        }
    }

    /// The PPO settings and episodes per update.
    pub fn ppo(self) -> (PpoConfig, usize) {
        match self {
            // Minibatch 256 (was 1,024): the same compute an epoch in 4× the
            // gradient steps; on A it reached a rolling mean of 45 / 48 / 49.5
            // in 237 / 413 / 520 episodes against 644 / 697 / 833 (seed 1,
            // docs/convergence.md).
            Preset::Tuned => (
                PpoConfig {
                    learning_rate: 1e-3,
                    anneal_lr: true,
                    minibatch_size: 256,
                    ..PpoConfig::default()
                },
                4,
            ),
            Preset::Paper => (
                // Table I's learning rate, 1e-4, is `PpoConfig::default()`'s.
                PpoConfig {
                    update_epochs: 8,
                    minibatch_size: 512,
                    max_grad_norm: None,
                    init: Init::Glorot,
                    ..PpoConfig::default()
                },
                75,
            ),
        }
    }
}

fn default_lockstep() -> usize {
    2
}

/// Why training stopped.
#[derive(Debug, Error)]
pub enum TrainError {
    /// The environment settings are invalid.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A loss became NaN or infinite; the last checkpoint is kept.
    #[error("model {model}: {source}")]
    NonFinite {
        /// Model index.
        model: usize,
        /// Which loss.
        source: NonFiniteLoss,
    },
    /// Checkpoint trouble.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The configured precision does not run on this machine.
    #[error(transparent)]
    Precision(#[from] PrecisionUnavailable),
    /// [`Trainer::learn`] was given a batch the trainer did not just play.
    #[error("a batch played from episode {played_from} cannot update a trainer at episode {trainer_at}")]
    StaleBatch {
        /// The batch's first episode.
        played_from: u64,
        /// The trainer's episode count.
        trainer_at: u64,
    },
}

/// A batch of episodes played by [`Trainer::play`], waiting for
/// [`Trainer::learn`].
#[derive(Debug, Clone)]
pub struct Played {
    first: u64,
    episodes: Vec<(u64, EpisodeSummary)>,
    rollouts: Vec<EpisodeRollout>,
}

impl Played {
    /// The episodes played, in episode order: (index, outcome).
    pub fn episodes(&self) -> &[(u64, EpisodeSummary)] {
        &self.episodes
    }
}

/// One update's outcome: the episodes it learned from and its statistics.
#[derive(Debug, Clone)]
pub struct UpdateReport {
    /// The episodes played, in episode order: (index, rollout without its samples).
    pub episodes: Vec<(u64, EpisodeSummary)>,
    /// Per model.
    pub stats: Vec<UpdateStats>,
}

/// One training episode's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeSummary {
    /// Episode seed.
    pub seed: u64,
    /// Goals.
    pub score: usize,
    /// Losses of separation (pairs).
    pub los_events: usize,
    /// Agent-steps played.
    pub agent_steps: usize,
    /// Mean reward per agent-step, per model (`None`: no agent of that model).
    pub mean_reward: Vec<Option<f64>>,
}

/// The learner: networks, optimisers and counters.
pub struct Trainer {
    scenario: Scenario,
    config: TrainConfig,
    nets: Vec<CpuNet>,
    opts: Vec<Adam>,
    grads: Vec<Option<CpuGrads>>,
    rng: ChaCha8Rng,
    envs: Vec<Env>,
    episode: u64,
    updates: u64,
}

impl Trainer {
    /// A fresh run.
    pub fn new(scenario: Scenario, config: TrainConfig) -> Result<Self, TrainError> {
        config.ppo.precision.check()?;
        let env = Env::new(scenario.clone(), config.env.clone())?;
        let dev = Cpu::seed_from_u64(config.seed);
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let models = config.env.reward_functions.len();
        let mut nets: Vec<CpuNet> =
            (0..models).map(|_| Network::new(&dev).with_attention(config.attention)).collect();
        match config.ppo.init {
            Init::Orthogonal => nets.iter_mut().for_each(|n| orthogonal_init(n, &mut rng)),
            Init::Glorot => nets.iter_mut().for_each(|n| glorot_init(n, &mut rng)),
            Init::Dfdx => {}
        }
        let adam = AdamConfig { lr: config.ppo.learning_rate, ..AdamConfig::default() };
        let opts = (0..models).map(|_| Adam::new(adam, config.ppo.max_grad_norm)).collect();
        Ok(Self {
            envs: vec![env; config.workers.max(1) * config.lockstep.max(1)],
            grads: vec![None; models],
            scenario,
            config,
            nets,
            opts,
            rng,
            episode: 0,
            updates: 0,
        })
    }

    /// Continues the run saved at `path`; its framework, attention, reward
    /// functions and scenario must match (the first that differs is named).
    pub fn resume(scenario: Scenario, config: TrainConfig, path: &Path) -> Result<Self, TrainError> {
        let ckpt = checkpoint::load(path)?;
        let mismatch = |field: &'static str, expected: String, found: String| CheckpointError::Mismatch {
            path: path.to_owned(),
            field,
            expected,
            found,
        };
        let fields = [
            (
                "framework",
                ckpt.meta.framework != config.framework,
                config.framework.name().to_owned(),
                ckpt.meta.framework.name().to_owned(),
            ),
            (
                "attention",
                ckpt.meta.attention != config.attention,
                config.attention.name().to_owned(),
                ckpt.meta.attention.name().to_owned(),
            ),
            (
                "models",
                ckpt.meta.reward_functions != config.env.reward_functions,
                format!("{:?}", config.env.reward_functions),
                format!("{:?}", ckpt.meta.reward_functions),
            ),
            (
                "scenario",
                ckpt.meta.scenario != scenario.name,
                scenario.name.clone(),
                ckpt.meta.scenario.clone(),
            ),
        ];
        if let Some((field, _, expected, found)) = fields.into_iter().find(|f| f.1) {
            return Err(mismatch(field, expected, found).into());
        }
        let mut t = Self::new(scenario, config)?;
        for m in 0..t.nets.len() {
            ckpt.restore_net(m, &mut t.nets[m], path)?;
            ckpt.restore_adam(m, &mut t.nets[m], &mut t.opts[m], path)?;
        }
        t.rng = ckpt.meta.rng;
        t.episode = ckpt.meta.episode;
        t.updates = ckpt.meta.updates;
        Ok(t)
    }

    /// Episodes played so far.
    pub fn episode(&self) -> u64 {
        self.episode
    }

    /// The settings.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// The networks, one per model.
    pub fn nets(&self) -> &[CpuNet] {
        &self.nets
    }

    /// The checkpoint of this point of training, as file bytes
    /// ([`checkpoint::load`] and [`Trainer::resume`] read it back).
    pub fn checkpoint(&mut self) -> Result<Vec<u8>, CheckpointError> {
        let meta = Meta {
            format: checkpoint::FORMAT_VERSION,
            framework: self.config.framework,
            attention: self.config.attention,
            reward_functions: self.config.env.reward_functions.clone(),
            scenario: self.scenario.name.clone(),
            episode: self.episode,
            updates: self.updates,
            adam_steps: self.opts.iter().map(Adam::steps).collect(),
            rng: self.rng.clone(),
        };
        checkpoint::encode(&meta, &mut self.nets, &mut self.opts)
    }

    /// Plays the next batch of episodes and updates every model:
    /// [`play`](Self::play) then [`learn`](Self::learn).
    pub fn step(&mut self) -> Result<UpdateReport, TrainError> {
        let played = self.play()?;
        self.learn(played)
    }

    /// Plays the next batch of episodes with the current weights; weights,
    /// counters and the learner's generator are left as they were. Between this and [`learn`](Self::learn) the trainer's state
    /// (weights, counters, generator) is the one that played them: saved
    /// then, a checkpoint holds the weights of these episodes.
    pub fn play(&mut self) -> Result<Played, TrainError> {
        let left = self.config.episodes.saturating_sub(self.episode).max(1);
        let count = self.config.episodes_per_update.min(usize::try_from(left).unwrap_or(usize::MAX));
        let first = self.episode;
        let gae = Gae { gamma: self.config.ppo.gamma, lambda: self.config.ppo.gae_lambda };
        let (framework, base) = (self.config.framework, self.config.seed);
        let precision = self.config.ppo.precision;
        let frozen: Vec<InferenceNet> = self
            .nets
            .iter()
            .map(|n| InferenceNet::new(n, framework).with_precision(precision))
            .collect::<Result<_, _>>()?;
        let nets = &frozen;
        // Past its schedule's end the teacher is not consulted (nor, for the
        // planner, planned).
        let kickstart = self.config.kickstart.filter(|k| k.coef_at(first) > 0.0);
        // One maker for every environment's teacher: the scenario is copied once.
        let teacher = kickstart.map(|k| k.teacher.for_scenario(&self.scenario));
        let teacher = teacher.as_ref();
        let lockstep = self.config.lockstep.max(1);
        let groups: Vec<std::ops::Range<usize>> =
            (0..count).step_by(lockstep).map(|g| g..(g + lockstep).min(count)).collect();
        let workers = (self.envs.len() / lockstep).min(groups.len()).max(1);
        let mut results: Vec<Option<EpisodeRollout>> = vec![None; count];
        std::thread::scope(|scope| {
            let groups = &groups;
            let handles: Vec<_> = self
                .envs
                .chunks_mut(lockstep)
                .take(workers)
                .enumerate()
                .map(|(w, envs)| {
                    scope.spawn(move || {
                        let mut played = Vec::new();
                        let mut teachers: Vec<Teaching> = kickstart
                            .zip(teacher)
                            .map(|(k, t)| (0..lockstep).map(|_| Teaching::new(&k, t)).collect())
                            .unwrap_or_default();
                        for g in groups.iter().skip(w).step_by(workers) {
                            let seeds: Vec<u64> =
                                g.clone().map(|i| episode_seed(base, first + i as u64)).collect();
                            let mut rngs: Vec<ChaCha8Rng> = seeds
                                .iter()
                                .map(|&seed| {
                                    let mut rng = ChaCha8Rng::seed_from_u64(seed);
                                    rng.set_stream(ACTION_STREAM);
                                    rng
                                })
                                .collect();
                            let n = g.len();
                            let r = play_lockstep(
                                &mut envs[..n],
                                nets,
                                &seeds,
                                gae,
                                &mut rngs,
                                teachers.get_mut(..n).unwrap_or_default(),
                            );
                            played.extend(g.clone().zip(r));
                        }
                        played
                    })
                })
                .collect();
            for h in handles {
                for (i, r) in h.join().expect("a rollout worker panicked") {
                    results[i] = Some(r);
                }
            }
        });
        let rollouts: Vec<EpisodeRollout> =
            results.into_iter().map(|r| r.expect("every episode played")).collect();
        let episodes = rollouts
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let summary = EpisodeSummary {
                    seed: r.seed,
                    score: r.score,
                    los_events: r.los_events,
                    agent_steps: r.samples.iter().map(Samples::len).sum(),
                    mean_reward: r.mean_reward.clone(),
                };
                (first + i as u64, summary)
            })
            .collect();
        Ok(Played { first, episodes, rollouts })
    }

    /// Updates every model on the samples of `played` (the batch the last
    /// [`play`](Self::play) returned).
    pub fn learn(&mut self, played: Played) -> Result<UpdateReport, TrainError> {
        let Played { first, episodes, rollouts } = played;
        if first != self.episode {
            return Err(TrainError::StaleBatch { played_from: first, trainer_at: self.episode });
        }
        let framework = self.config.framework;

        if self.config.ppo.anneal_lr {
            let frac = 1.0 - self.episode as f64 / self.config.episodes.max(1) as f64;
            for o in &mut self.opts {
                o.cfg.lr = self.config.ppo.learning_rate * frac.max(0.0);
            }
        }
        // Models are independent: update them in parallel, each shuffling
        // with its own stream drawn from the learner's generator.
        let seeds: Vec<u64> = (0..self.nets.len()).map(|_| self.rng.gen()).collect();
        let ppo = &PpoConfig {
            teacher_coef: self.config.kickstart.map_or(0.0, |k| k.coef_at(self.episode)),
            ..self.config.ppo
        };
        let stats: Vec<Result<UpdateStats, NonFiniteLoss>> = self
            .nets
            .par_iter_mut()
            .zip(&mut self.opts)
            .zip(&mut self.grads)
            .zip(seeds)
            .enumerate()
            .map(|(m, (((net, opt), grads), seed))| {
                let mut all = Samples::default();
                for r in &rollouts {
                    all.append(&r.samples[m]);
                }
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                update(net, opt, grads, framework, &all, ppo, &mut rng)
            })
            .collect();
        let stats = stats
            .into_iter()
            .enumerate()
            .map(|(m, s)| s.map_err(|source| TrainError::NonFinite { model: m, source }))
            .collect::<Result<Vec<_>, _>>()?;
        self.episode += rollouts.len() as u64;
        self.updates += 1;
        Ok(UpdateReport { episodes, stats })
    }
}
