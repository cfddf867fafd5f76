//! The flags of what an agent sees, shared by `train` and `eval` (a learned
//! policy is tested as it was trained): the intruder rule, the radius and
//! the cap. Each is a named setting of `agents::EnvConfig`, saved in a run's
//! `config.json`.

use agents::{EnvConfig, IntruderRule};
use anyhow::{bail, Context, Result};
use clap::Args;

/// The most intruders an observation may hold (the encoding stores indices in u32 rows).
const MAX_INTRUDERS_LIMIT: usize = 256;

#[derive(Args, Clone, Debug)]
pub struct SightFlags {
    /// Intruders an agent sees: reachable (ours), zones (conflict zones, for
    /// real route networks) or paper.
    #[arg(long, default_value = "reachable")]
    pub intruders: String,
    /// Most intruders an agent sees, nearest first (default 32).
    #[arg(long)]
    pub max_intruders: Option<usize>,
    /// Radius within which an agent sees intruders, nmi (the paper: 50).
    #[arg(long)]
    pub intruder_radius_nmi: Option<f64>,
}

impl SightFlags {
    /// Sets the environment's sight settings from the flags, checked.
    pub fn apply(&self, env: &mut EnvConfig) -> Result<()> {
        env.intruders = IntruderRule::from_name(&self.intruders).with_context(|| {
            format!("unknown --intruders `{}`: expected reachable, zones or paper", self.intruders)
        })?;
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
