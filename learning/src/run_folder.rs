//! The folder a training run writes (`cargo xtask train --out RUN`) as a
//! format, and policies by name: what `eval`, `replay`, `safety`, the
//! reproduce stages and the Python binding all mean by `--policy NAME`.
//!
//! A run folder holds `checkpoint.safetensors` (the latest, to resume),
//! `best.safetensors` (the weights that played the best 150-episode window:
//! the ones tested), `best.json` (which episode), `config.json` (the run's
//! settings: `{"scenario", "until_converged", "config": TrainConfig}`) and
//! `episodes.csv` (one row per episode).
//!
//! ```
//! use learning::run_folder::policies;
//! let a = scenarios::Scenario::builtin("a")?;
//! let make = policies("mvp", &a, 3, false, learning::Precision::F32)?;
//! assert_eq!(make(0).name(), "mvp");
//! assert!(policies("nowhere/run", &a, 3, false, learning::Precision::F32).is_err());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::checkpoint::CheckpointError;
use crate::policy::LearnedPolicy;
use agents::{Controller, EnvConfig, Policy};
use kernels::{Precision, PrecisionUnavailable};
use scenarios::Scenario;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The checkpoint's file name inside a run folder.
pub const CHECKPOINT: &str = "checkpoint.safetensors";
/// The best weights' file name inside a run folder.
pub const BEST: &str = "best.safetensors";
/// Which episode the best weights are from.
pub const BEST_INFO: &str = "best.json";
/// The run's settings.
pub const CONFIG: &str = "config.json";
/// The per-episode log's file name inside a run folder.
pub const LOG: &str = "episodes.csv";

/// Makes one policy per model.
pub type Factory = Box<dyn Fn(usize) -> Box<dyn Policy> + Sync>;

/// A policy name that names no policy, or weights that cannot fly.
#[derive(Debug, Error)]
pub enum PolicyError {
    /// Neither a baseline nor an existing file or folder.
    #[error(
        "unknown policy `{0}`: expected {names} (or shielded-NAME), a training run folder or a checkpoint file",
        names = agents::Baseline::names()
    )]
    Unknown(String),
    /// The checkpoint cannot be read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The checkpoint's model count is not the one asked for.
    #[error("{file} holds {found} models; pass models = {found}")]
    Models {
        /// The weights file.
        file: PathBuf,
        /// Its models.
        found: usize,
    },
    /// The precision cannot run here.
    #[error(transparent)]
    Precision(#[from] PrecisionUnavailable),
    /// A run folder's `config.json` cannot be read.
    #[error("{file}: {reason}")]
    Config {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
}

/// The weights a path names: a file itself, or a run folder's best weights
/// (its latest checkpoint when no best was kept).
pub fn weights_file(path: &Path) -> PathBuf {
    if path.is_dir() {
        let best = path.join(BEST);
        if best.exists() {
            best
        } else {
            path.join(CHECKPOINT)
        }
    } else {
        path.to_owned()
    }
}

/// The policies `name` names: a [`Controller`] (a baseline, or
/// `shielded-NAME`: one under the MVP shield; by that name even where a
/// file or folder of that name exists), a run folder (its best weights,
/// as the paper tests, or its latest when it has no best yet) or a
/// checkpoint file. A learned policy's model count must be `models`; it
/// samples its advisories unless `greedy` (the most likely one), its
/// network run in `precision`.
pub fn policies(
    name: &str,
    scenario: &Scenario,
    models: usize,
    greedy: bool,
    precision: Precision,
) -> Result<Factory, PolicyError> {
    if let Ok(controller) = name.parse::<Controller>() {
        let made = controller.for_scenario(scenario);
        return Ok(Box::new(move |_| made.make()));
    }
    Ok(match name {
        path if Path::new(path).exists() => {
            let file = weights_file(Path::new(path));
            let mut learned = LearnedPolicy::load_all(&file)?
                .into_iter()
                .map(|p| p.with_precision(precision))
                .collect::<Result<Vec<_>, _>>()?;
            learned.iter_mut().for_each(|p| p.greedy = greedy);
            if learned.len() != models {
                return Err(PolicyError::Models { file, found: learned.len() });
            }
            Box::new(move |m| Box::new(learned[m].clone()))
        }
        other => return Err(PolicyError::Unknown(other.to_owned())),
    })
}

/// The environment settings a run folder was trained with (its
/// `config.json`'s `config.env`); `None` for a path that is not a run folder.
pub fn trained_env(path: &Path) -> Result<Option<EnvConfig>, PolicyError> {
    // Only the environment is read: a folder of an older run still names its sight.
    #[derive(Deserialize)]
    struct RunConfig {
        config: Trained,
    }
    #[derive(Deserialize)]
    struct Trained {
        env: EnvConfig,
    }
    let file = path.join(CONFIG);
    if !path.is_dir() || !file.exists() {
        return Ok(None);
    }
    let config = |reason: String| PolicyError::Config { file: file.clone(), reason };
    let text = std::fs::read_to_string(&file).map_err(|e| config(format!("cannot read it: {e}")))?;
    let run: RunConfig =
        serde_json::from_str(&text).map_err(|e| config(format!("not a training run's config: {e}")))?;
    Ok(Some(run.config.env))
}
