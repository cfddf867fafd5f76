//! Metrics and experiments over any [`agents::Policy`]: test episodes on
//! seeds disjoint from training, scores, losses of separation, minimum
//! separation, advisories, delay, and their mean ± std and median (the
//! paper's Tables V–VII).
//!
//! ```
//! use agents::{EnvConfig, HoldPolicy, Policy};
//! use eval::{evaluate, TEST_SEED_BASE};
//! use scenarios::Scenario;
//!
//! let scenario = Scenario::builtin("b")?;
//! let report = evaluate(&scenario, &EnvConfig::default(), &|_model| Box::new(HoldPolicy) as Box<dyn Policy>, 4, TEST_SEED_BASE);
//! assert_eq!(report.episodes.len(), 4);
//! assert!(report.score.mean <= 50.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod curves;
mod episode;
pub mod intent;
pub mod latency;
pub mod plots;
pub mod replay;
pub mod safety;
mod stats;
pub mod stress;
pub mod warning;

pub use episode::{in_conflict, measure, EpisodeMetrics, CONFLICT_LOOK_AHEAD_S};
pub use intent::IntentStats;
pub use stats::Stats;

use agents::{episode_seed, observe_episode, Env, EnvConfig, EpisodeRecorder, Policy};
use intent::IntentObserver;
use rayon::prelude::*;
use scenarios::Scenario;
use serde::Serialize;
use warning::{WarningObserver, WarningSummary};

/// The base seed of test episodes. Training draws episode seeds from its own
/// base through [`agents::episode_seed`]; test seeds come from this one, so the
/// two sets are disjoint in practice (64-bit SplitMix64 outputs).
pub const TEST_SEED_BASE: u64 = 0x7E57_7E57_7E57_7E57;

/// Aggregates over the test episodes.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// Policy names, one per model.
    pub policies: Vec<String>,
    /// Every episode.
    pub episodes: Vec<EpisodeMetrics>,
    /// Score statistics.
    pub score: Stats,
    /// Losses of separation over all episodes (pairs).
    pub los_events: usize,
    /// Aircraft that did not reach their goal, over all episodes (the
    /// paper's unit for LOS figures).
    pub aircraft_lost: usize,
    /// Each episode's closest distance between two aircraft, nmi, over the
    /// episodes (its mean is the mean of per-episode minima).
    pub episode_min_separation_nmi: Stats,
    /// The closest distance over all episodes, nmi.
    pub min_separation_nmi: f64,
    /// Non-hold advisories per episode.
    pub advisories: Stats,
    /// Mean delay per episode, s.
    pub delay_s: Stats,
    /// Intent prediction quality, where the policies predict intent.
    pub intent: Option<IntentStats>,
    /// For shielded policies: decisions and overrides over all episodes.
    pub shield: Option<(u64, u64)>,
    /// Warning times of the losses of separation ([`warning`]), over all episodes.
    pub warnings: WarningSummary,
}

/// The most test episodes one evaluation flies: their per-episode metrics
/// are kept in memory (about 100 bytes each).
pub const MAX_TEST_EPISODES: usize = 10_000_000;

/// What `cargo xtask eval --json` prints (and the Python binding's
/// `evaluate` returns): a test's figures with the conventions they use.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The scenario's name.
    pub scenario: String,
    /// The policy as named (a baseline or a path).
    pub policy: String,
    /// The weights file tested, for a learned policy.
    pub weights: Option<String>,
    /// The shield it flew under, as given (`FALLBACK[:RULE[:HOLD]]`); left out
    /// when it flew alone.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shield: Option<String>,
    /// Test episodes.
    pub episodes: usize,
    /// Score: mean, std and median over the episodes.
    pub mean_score: f64,
    /// See `mean_score`.
    pub std_score: f64,
    /// See `mean_score`.
    pub median_score: f64,
    /// The detection convention the losses were counted under.
    pub los_detection: &'static str,
    /// Aircraft lost to a loss of separation.
    pub aircraft_lost: usize,
    /// Losses of separation (pairs).
    pub los_pairs: usize,
    /// Mean of each episode's closest approach, nmi.
    pub mean_episode_min_separation_nmi: f64,
    /// Closest approach over the test, nmi.
    pub min_separation_nmi: f64,
    /// Non-hold advisories per episode.
    pub mean_advisories: f64,
    /// Mean delay per episode, s.
    pub mean_delay_s: f64,
    /// Under a shield: the share of decisions it overrode.
    pub override_rate: Option<f64>,
    /// The intruder rule the agents (and the warning times) used.
    pub intruders: &'static str,
    /// Warning times of the losses ([`warning`]): losses, those whose
    /// aircraft had both flown ≥ 3 min, and of those the ones seen < 3 min.
    pub warnings: WarningSummary,
}

impl Summary {
    /// The summary of `e`, a test of `policy` (under `shield`, as given) on
    /// `scenario` under `config`.
    pub fn of(
        e: &Evaluation,
        scenario: &Scenario,
        (policy, shield): (&str, Option<&str>),
        weights: Option<String>,
        config: &EnvConfig,
    ) -> Self {
        Self {
            scenario: scenario.name.clone(),
            policy: policy.to_owned(),
            weights,
            shield: shield.map(str::to_owned),
            episodes: e.episodes.len(),
            mean_score: e.score.mean,
            std_score: e.score.std,
            median_score: e.score.median,
            los_detection: scenario.sim.los_detection.name(),
            aircraft_lost: e.aircraft_lost,
            los_pairs: e.los_events,
            mean_episode_min_separation_nmi: e.episode_min_separation_nmi.mean,
            min_separation_nmi: e.min_separation_nmi,
            mean_advisories: e.advisories.mean,
            mean_delay_s: e.delay_s.mean,
            override_rate: e.shield.map(|(decisions, overrides)| overrides as f64 / decisions.max(1) as f64),
            intruders: config.intruders.name(),
            warnings: e.warnings,
        }
    }
}

/// Runs `episodes` test episodes (in parallel; results do not depend on the
/// thread count) with `make_policy(model)` controlling each model's aircraft.
pub fn evaluate(
    scenario: &Scenario,
    config: &EnvConfig,
    make_policy: &(dyn Fn(usize) -> Box<dyn Policy> + Sync),
    episodes: usize,
    seed: u64,
) -> Evaluation {
    evaluate_range(scenario, config, make_policy, 0..episodes as u64, seed)
}

/// [`evaluate`] over the test episodes of indices `episodes` (episode `i`
/// has seed `episode_seed(seed, i)`): a long test run in parts flies the
/// same episodes as one run.
pub fn evaluate_range(
    scenario: &Scenario,
    config: &EnvConfig,
    make_policy: &(dyn Fn(usize) -> Box<dyn Policy> + Sync),
    episodes: std::ops::Range<u64>,
    seed: u64,
) -> Evaluation {
    let env = Env::new(scenario.clone(), config.clone()).expect("a valid environment config");
    let mut names = Vec::new();
    let results: Vec<(EpisodeMetrics, IntentObserver, WarningObserver)> = episodes
        .into_par_iter()
        .map_init(
            || {
                let policies: Vec<Box<dyn Policy>> =
                    (0..config.reward_functions.len()).map(make_policy).collect();
                (env.clone(), policies)
            },
            |(env, policies), i| {
                let seed = episode_seed(seed, i);
                let mut observers =
                    (EpisodeRecorder::default(), (IntentObserver::default(), WarningObserver::default()));
                observe_episode(env, policies, seed, &mut observers);
                let (recorder, (intent, warnings)) = observers;
                let record = recorder.finish(env, policies.iter().map(|p| p.name()).collect(), seed);
                let mut metrics = measure(&record, scenario);
                metrics.shield = policies
                    .iter_mut()
                    .filter_map(|p| p.take_shield_counts())
                    .reduce(|a, b| (a.0 + b.0, a.1 + b.1));
                (metrics, intent, warnings)
            },
        )
        .collect();
    let mut intent = IntentObserver::default();
    let mut metrics = Vec::with_capacity(results.len());
    let mut warnings = Vec::new();
    for (m, i, w) in results {
        metrics.push(m);
        intent.merge(i);
        warnings.extend(w.warnings);
    }
    names.extend((0..config.reward_functions.len()).map(|m| make_policy(m).name()));
    Evaluation {
        policies: names,
        score: Stats::of(metrics.iter().map(|m| m.score as f64)),
        los_events: metrics.iter().map(|m| m.los_events).sum(),
        aircraft_lost: metrics.iter().map(|m| m.aircraft_lost).sum(),
        episode_min_separation_nmi: Stats::of(metrics.iter().map(|m| m.min_separation_nmi)),
        min_separation_nmi: metrics.iter().map(|m| m.min_separation_nmi).fold(f64::INFINITY, f64::min),
        advisories: Stats::of(metrics.iter().map(|m| m.advisories as f64)),
        delay_s: Stats::of(metrics.iter().map(|m| m.mean_delay_s).filter(|d| d.is_finite())),
        intent: intent.stats(),
        shield: metrics.iter().filter_map(|m| m.shield).reduce(|a, b| (a.0 + b.0, a.1 + b.1)),
        warnings: WarningSummary::of(&warnings),
        episodes: metrics,
    }
}
