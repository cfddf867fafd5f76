//! Policies by name: the baselines, or a training run folder.

use agents::{HoldPolicy, MvpPolicy, Policy, RandomPolicy, RulePolicy, ShieldSpec};
use anyhow::{bail, Result};
use learning::{LearnedPolicy, Precision};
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

/// The baselines' names: a name here is the baseline, even where a file or
/// folder of that name exists.
pub const BASELINES: [&str; 4] = ["random", "hold", "rule", "mvp"];

/// Makes one policy per model.
pub type Factory = Box<dyn Fn(usize) -> Box<dyn Policy> + Sync>;

/// `random`, `hold`, `rule`, `mvp`, a folder written by `cargo xtask train` (its
/// best weights, as the paper tests, or its latest when it has no best yet),
/// or a checkpoint file; a learned policy's model count must be `models`,
/// and it samples its advisories unless `greedy` (the most likely one), its
/// network run in `precision`.
pub fn factory(
    name: &str,
    scenario: &Scenario,
    models: usize,
    (greedy, precision): (bool, Precision),
) -> Result<Factory> {
    let nominal = scenario.performance.speed_initial;
    Ok(match name {
        "random" => Box::new(|_| Box::new(RandomPolicy)),
        "hold" => Box::new(|_| Box::new(HoldPolicy)),
        "rule" => Box::new(move |_| Box::new(RulePolicy::new(nominal))),
        "mvp" => Box::new(move |_| Box::new(MvpPolicy::new(nominal))),
        path if Path::new(path).exists() => {
            let file = weights_file(Path::new(path));
            let mut learned = LearnedPolicy::load_all(&file)?
                .into_iter()
                .map(|p| p.with_precision(precision))
                .collect::<Result<Vec<_>, _>>()?;
            learned.iter_mut().for_each(|p| p.greedy = greedy);
            let dir = file.display();
            if learned.len() != models {
                bail!("{dir} holds {} models; pass --models {}", learned.len(), learned.len());
            }
            Box::new(move |m| Box::new(learned[m].clone()))
        }
        other => bail!("unknown policy `{other}`: expected random, hold, rule, mvp, planner (eval), a training run folder or a checkpoint file"),
    })
}

/// `make`'s policies under the shield `spec` names ([`ShieldSpec`]: `mvp`, `mvp:always`, ...).
pub fn shielded(make: Factory, spec: &str, scenario: &Scenario) -> Result<Factory> {
    let nominal = scenario.performance.speed_initial;
    let spec: ShieldSpec = spec.parse().map_err(|e| anyhow::anyhow!("--shield: {e}"))?;
    Ok(Box::new(move |m| Box::new(spec.wrap(make(m), nominal))))
}

/// The weights a path names: a file itself, or a run folder's best weights
/// (its latest checkpoint when no best was kept).
pub fn weights_file(path: &Path) -> std::path::PathBuf {
    if path.is_dir() {
        let best = path.join(crate::train::BEST);
        if best.exists() {
            best
        } else {
            path.join(crate::train::CHECKPOINT)
        }
    } else {
        path.to_owned()
    }
}
