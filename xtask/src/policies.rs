//! Policies by name: the baselines, or a training run folder.

use agents::ShieldSpec;
use anyhow::{bail, Result};
use learning::Precision;
use scenarios::Scenario;

/// The first `models` reward functions of Table III: the one check of `--models`.
pub fn reward_functions(models: usize) -> Result<Vec<agents::RewardParams>> {
    let all = agents::RewardParams::TABLE_III.len();
    if !(1..=all).contains(&models) {
        bail!("--models must be 1 to {all} (the reward functions of Table III), got {models}");
    }
    Ok(agents::RewardParams::first(models))
}

pub use learning::run_folder::{weights_file, Factory, BASELINES};

/// `random`, `hold`, `rule`, `mvp`, a folder written by `cargo xtask train`
/// or a checkpoint file (`learning::run_folder::policies`).
pub fn factory(
    name: &str,
    scenario: &Scenario,
    models: usize,
    (greedy, precision): (bool, Precision),
) -> Result<Factory> {
    let make = learning::run_folder::policies(name, scenario, models, greedy, precision);
    make.map_err(|e| match e {
        learning::run_folder::PolicyError::Unknown(_) => {
            anyhow::anyhow!("{e} (eval also takes planner)")
        }
        e => e.into(),
    })
}

/// `make`'s policies under the shield `spec` names ([`ShieldSpec`]: `mvp`, `mvp:always`, ...).
pub fn shielded(make: Factory, spec: &str, scenario: &Scenario) -> Result<Factory> {
    let nominal = scenario.performance.speed_initial;
    let spec: ShieldSpec = spec.parse().map_err(|e| anyhow::anyhow!("--shield: {e}"))?;
    Ok(Box::new(move |m| Box::new(spec.wrap(make(m), nominal))))
}
