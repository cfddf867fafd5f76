//! Policies by name: the baselines, or a training run folder; and what a
//! command that flies one (`eval`, `replay`, `safety`, `stress`) means by
//! its `--policy`, `--shield`, `--models` and sight flags together.

use crate::sight::SightFlags;
use agents::{EnvConfig, ShieldSpec};
use anyhow::{bail, Result};
use learning::Precision;
use scenarios::Scenario;
use std::path::Path;

/// The first `models` reward functions of Table III: the one check of `--models`.
pub fn reward_functions(models: usize) -> Result<Vec<agents::RewardParams>> {
    let all = agents::RewardParams::TABLE_III.len();
    if !(1..=all).contains(&models) {
        bail!("--models must be 1 to {all} (the reward functions of Table III), got {models}");
    }
    Ok(agents::RewardParams::first(models))
}

pub use learning::run_folder::{weights_file, Factory};

/// What `--policy` takes, for every command's help.
pub const POLICY_HELP: &str = "A non-learned controller (random, hold, rule, rule-shared, mvp, planner: the centralised \
     speed planner that knows the episode's traffic; shielded-NAME: one under the MVP shield), a run folder of \
     `cargo xtask train` (its best weights; its latest when none were kept) or a checkpoint file";

/// Whether `name` names a non-learned controller ([`agents::Controller`]), not a path.
pub fn is_controller(name: &str) -> bool {
    name.parse::<agents::Controller>().is_ok()
}

/// A non-learned controller ([`agents::Controller`]), a folder written by `cargo xtask train`
/// or a checkpoint file (`learning::run_folder::policies`).
pub fn factory(
    name: &str,
    scenario: &Scenario,
    models: usize,
    (greedy, precision): (bool, Precision),
) -> Result<Factory> {
    Ok(learning::run_folder::policies(name, scenario, models, greedy, precision)?)
}

/// `make`'s policies under the shield `spec` names ([`ShieldSpec`]: `mvp`, `mvp:always`, ...).
pub fn shielded(make: Factory, spec: &str, scenario: &Scenario) -> Result<Factory> {
    let spec: ShieldSpec = spec.parse().map_err(|e| anyhow::anyhow!("--shield: {e}"))?;
    let shields = spec.for_scenario(scenario);
    Ok(Box::new(move |m| Box::new(shields.wrap(make(m)))))
}

/// A command's choice of policy: `--policy`, `--shield`, `--models`,
/// `--greedy` and `--precision`.
pub struct Choice<'a> {
    /// A baseline's name, a run folder or a checkpoint file.
    pub policy: &'a str,
    /// The shield it flies under, `FALLBACK[:RULE[:HOLD]]`, if any.
    pub shield: Option<&'a str>,
    /// How many reward functions (models) of Table III.
    pub models: usize,
    /// The most likely advisory in place of a draw.
    pub greedy: bool,
    /// The learned network's precision.
    pub precision: Precision,
}

/// One policy per model, and the environment they fly in.
pub struct Flight {
    /// Makes model `m`'s policy.
    pub make: Factory,
    /// The environment: the models' reward functions and the sight.
    pub env: EnvConfig,
}

impl Choice<'_> {
    /// The policies this names on `scenario`, under its shield, in an
    /// environment whose sight is `sight`'s flags; a run folder flies with
    /// its own sight, and a flag that differs from it is refused (a policy
    /// tested under another sight than it learned is another policy).
    pub fn flight(&self, scenario: &Scenario, sight: &SightFlags) -> Result<Flight> {
        let make = factory(self.policy, scenario, self.models, (self.greedy, self.precision))?;
        let make = match self.shield {
            None => make,
            Some(spec) => shielded(make, spec, scenario)?,
        };
        let mut env = EnvConfig { reward_functions: reward_functions(self.models)?, ..EnvConfig::default() };
        if is_controller(self.policy) {
            sight.apply(&mut env)?;
        } else {
            sight.apply_for(&mut env, Path::new(self.policy))?;
        }
        Ok(Flight { make, env })
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_policy_help_names_every_baseline() {
        for &b in <agents::Baseline as strum::VariantArray>::VARIANTS {
            assert!(super::POLICY_HELP.contains(b.name()), "{}", b.name());
        }
    }
}
