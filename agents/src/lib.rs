//! The multi-agent reinforcement-learning view of the airspace: a parallel
//! environment (every aircraft an agent), the paper's observations and
//! rewards R1–R5, heterogeneous model assignment, the [`Policy`] trait that
//! learned and classical controllers share, the Random, Hold, rule-based and
//! MVP baselines, a runtime-assurance [`Shield`] for any policy, and episode
//! records.
//!
//! ```
//! use agents::{record_episode, Env, EnvConfig, HoldPolicy, Policy};
//! use scenarios::Scenario;
//!
//! let mut env = Env::new(Scenario::builtin("a")?, EnvConfig::default())?;
//! let mut policies: Vec<Box<dyn Policy>> = (0..3).map(|_| Box::new(HoldPolicy) as Box<dyn Policy>).collect();
//! let record = record_episode(&mut env, &mut policies, 1);
//! assert_eq!(record.score() + record.aircraft_lost(), 50);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod baseline;
mod controller;
mod env;
mod mvp;
pub mod obs;
pub mod planner;
mod policy;
mod record;
pub mod reward;
pub mod rows;
mod shield;

pub use baseline::{Baseline, Baselines};
pub use controller::{Controller, Controllers, ShieldSpec, Shields};
pub use env::{
    episode_seed, Decisions, Env, EnvConfig, EnvError, Outcome, Transition, LOS_REWARD_ABSORBING,
    LOS_REWARD_PAPER, LOS_REWARD_TUNED,
};
pub use mvp::MvpPolicy;
pub use obs::{feature, IntruderRule, Kinematics, ModelBatch, Normalisation, Observation, Visibility};
pub use planner::{PlanCache, PlannerPolicy};
pub use policy::{HoldPolicy, Policy, RandomPolicy, Resolver, RulePolicy, Sequencing};
pub use record::{
    observe_episode, record_episode, AircraftState, EpisodeObserver, EpisodeRecord, EpisodeRecorder, Flight,
    StepRecord, StepView,
};
pub use reward::RewardParams;
pub use rows::{ObsRows, INTRUDER_FEATURES, OWNSHIP_FEATURES};
pub use shield::{Override, Shield, Substitution};
