//! Policies by name: the baselines, or a training run folder.

use agents::{HoldPolicy, Policy, RandomPolicy, RulePolicy};
use anyhow::{bail, Result};
use learning::LearnedPolicy;
use scenarios::Scenario;
use std::path::Path;

/// Makes one policy per model.
pub type Factory = Box<dyn Fn(usize) -> Box<dyn Policy> + Sync>;

/// `random`, `hold`, `rule`, or a folder written by `cargo xtask train`
/// (whose model count must be `models`).
pub fn factory(name: &str, scenario: &Scenario, models: usize) -> Result<Factory> {
    let nominal = scenario.performance.speed_initial;
    Ok(match name {
        "random" => Box::new(|_| Box::new(RandomPolicy)),
        "hold" => Box::new(|_| Box::new(HoldPolicy)),
        "rule" => Box::new(move |_| Box::new(RulePolicy::new(nominal))),
        dir if Path::new(dir).is_dir() => {
            let learned = LearnedPolicy::load_all(&Path::new(dir).join(crate::train::CHECKPOINT))?;
            if learned.len() != models {
                bail!("{dir} holds {} models; pass --models {}", learned.len(), learned.len());
            }
            Box::new(move |m| Box::new(learned[m].clone()))
        }
        other => bail!("unknown policy `{other}`: expected random, hold, rule or a training run folder"),
    })
}
