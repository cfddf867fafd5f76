//! Decision latency: how long a policy takes to advise every aircraft of a
//! busy sector, the figure that says whether it can run in real time (one
//! decision every 12 s).
//!
//! The sector is flown by the rule policy to its busiest step (the most
//! aircraft airborne in that episode), then the policy under test advises
//! that one observation 21 times; the median wall time is the latency.
//!
//! ```
//! use agents::{HoldPolicy, Policy};
//! use scenarios::Scenario;
//!
//! let mut hold: Vec<Box<dyn Policy>> = (0..3).map(|_| Box::new(HoldPolicy) as Box<dyn Policy>).collect();
//! let l = eval::latency::at_peak(&Scenario::builtin("b")?, &mut hold, eval::TEST_SEED_BASE)?;
//! assert!(l.aircraft > 0 && l.ms_per_step >= 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::Stats;
use agents::{record_episode, Decisions, Env, EnvConfig, EnvError, Policy, RewardParams, RulePolicy};
use scenarios::Scenario;
use std::time::Instant;

/// Repeats of the timed decision (the median is kept).
pub const REPEATS: usize = 21;

/// One latency measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Latency {
    /// Aircraft advised at the peak step.
    pub aircraft: usize,
    /// Median wall time of one decision for all of them, ms.
    pub ms_per_step: f64,
}

impl Latency {
    /// Per aircraft, ms.
    pub fn ms_per_aircraft(&self) -> f64 {
        self.ms_per_step / self.aircraft.max(1) as f64
    }
}

/// `policies` (one per model) timed at the busiest step of episode `seed`
/// of `scenario` (module docs).
pub fn at_peak(
    scenario: &Scenario,
    policies: &mut [Box<dyn Policy>],
    seed: u64,
) -> Result<Latency, EnvError> {
    let models = policies.len();
    let config = EnvConfig { reward_functions: RewardParams::first(models), ..EnvConfig::default() };
    let mut env = Env::new(scenario.clone(), config)?;
    let nominal = env.scenario().performance.speed_initial;
    let mut rule: Vec<Box<dyn Policy>> =
        (0..models).map(|_| Box::new(RulePolicy::new(nominal)) as Box<dyn Policy>).collect();
    let record = record_episode(&mut env, &mut rule, seed);
    let peak_step =
        record.steps.iter().enumerate().max_by_key(|(_, s)| s.aircraft.len()).map_or(0, |(i, _)| i);
    env.reset(seed);
    let mut d = Decisions::default();
    // The rule and the timed policies draw nothing that matters here.
    let mut rng = rand::rngs::mock::StepRng::new(0, 1);
    for _ in 0..peak_step {
        d.resize_for(env.observation());
        let norm = *env.normalisation();
        for (g, b) in env.observation().groups.iter().enumerate() {
            rule[g].act(b, &norm, &mut rng, &mut d.actions[g], None);
        }
        env.step(&d)?;
    }
    let obs = env.observation().clone();
    let norm = *env.normalisation();
    let mut times = Vec::with_capacity(REPEATS);
    for _ in 0..REPEATS {
        d.resize_for(&obs);
        let t = Instant::now();
        for (g, b) in obs.groups.iter().enumerate() {
            policies[g].act(b, &norm, &mut rng, &mut d.actions[g], None);
        }
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(Latency { aircraft: obs.agents(), ms_per_step: Stats::of(times).median })
}
