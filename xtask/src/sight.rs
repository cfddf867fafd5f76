//! The flags of what an agent sees, shared by `train` and `eval` (a learned
//! policy is tested as it was trained): the intruder rule, the radius and
//! the cap. Each is a named setting of `agents::EnvConfig`, saved in a run's
//! `config.json`.

use agents::{EnvConfig, IntruderRule};
use anyhow::{bail, Context, Result};
use clap::Args;

/// The most intruders an observation may hold (the encoding stores indices in u32 rows).
const MAX_INTRUDERS_LIMIT: usize = 256;

#[derive(Args, Clone, Debug, Default)]
pub struct SightFlags {
    /// Intruders an agent sees: reachable (ours, the default), zones
    /// (conflict zones, for real route networks) or paper. `eval` of a run
    /// folder takes the run's own.
    #[arg(long)]
    pub intruders: Option<String>,
    /// Most intruders an agent sees, nearest first (default 32; `eval` of a
    /// run folder: the run's own).
    #[arg(long)]
    pub max_intruders: Option<usize>,
    /// Radius within which an agent sees intruders, nmi (default, and the
    /// paper's, 50; `eval` of a run folder: the run's own).
    #[arg(long)]
    pub intruder_radius_nmi: Option<f64>,
}

impl SightFlags {
    /// Sets the environment's sight settings from the flags, checked.
    pub fn apply(&self, env: &mut EnvConfig) -> Result<()> {
        if let Some(name) = &self.intruders {
            env.intruders = name.parse::<IntruderRule>().ok().with_context(|| {
                format!("unknown --intruders `{name}`: expected reachable, zones or paper")
            })?;
        }
        if let Some(k) = self.max_intruders {
            if k == 0 || k > MAX_INTRUDERS_LIMIT {
                bail!("--max-intruders must be 1 to {MAX_INTRUDERS_LIMIT}, got {k}");
            }
            env.max_intruders = k;
        }
        if let Some(r) = self.intruder_radius_nmi {
            if !(r.is_finite() && r > 0.0 && r <= 1_000.0) {
                bail!("--intruder-radius-nmi must be above 0 and at most 1,000, got {r}");
            }
            env.intruder_radius = airspace::units::nmi(r);
        }
        Ok(())
    }
}

impl SightFlags {
    /// The sight settings to test `policy` under: a run folder's own (its
    /// `config.json`) where the flags leave them out; a flag that differs
    /// from the run's is refused, naming the file and the field, since a
    /// policy tested under another sight than it learned is another policy.
    pub fn apply_for(&self, env: &mut EnvConfig, policy: &std::path::Path) -> Result<()> {
        self.apply(env)?;
        let Some(trained) = learning::run_folder::trained_env(policy)? else { return Ok(()) };
        let file = policy.join(learning::run_folder::CONFIG);
        let given = [
            ("intruders", self.intruders.is_some(), env.intruders != trained.intruders),
            ("max_intruders", self.max_intruders.is_some(), env.max_intruders != trained.max_intruders),
            (
                "intruder_radius",
                self.intruder_radius_nmi.is_some(),
                env.intruder_radius != trained.intruder_radius,
            ),
        ];
        if let Some((field, _, _)) = given.iter().find(|(_, flag, differs)| *flag && *differs) {
            bail!(
                "{}: the run was trained with config.env.{field} = {}; test it as it was trained (leave the flag out)",
                file.display(),
                match *field {
                    "intruders" => trained.intruders.name().to_string(),
                    "max_intruders" => trained.max_intruders.to_string(),
                    _ => format!("{} m", trained.intruder_radius),
                }
            );
        }
        env.intruders = trained.intruders;
        env.max_intruders = trained.max_intruders;
        env.intruder_radius = trained.intruder_radius;
        Ok(())
    }
}
