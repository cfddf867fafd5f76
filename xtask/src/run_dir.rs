//! A training run's folder as `cargo xtask train` keeps it: opened under a
//! lock, started afresh or resumed (refused when the settings differ), its
//! episode log appended a row an episode, its checkpoints and best weights
//! written atomically (the format: `learning::run_folder`).
//!
//! Invariants: while a [`RunDir`] lives no other run writes the folder; a
//! resumed log holds exactly the episodes before the checkpoint's (later
//! rows are played again); a fresh run leaves no log, best weights or best
//! info of an earlier one.

use anyhow::{bail, Context, Result};
use eval::curves::{RollingBest, ROLLING_WINDOW};
use learning::{Attention, TrainConfig, UpdateReport};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub use learning::run_folder::{BEST, BEST_INFO, CHECKPOINT, CONFIG, LOG};
/// Held while a run writes its folder.
const LOCK: &str = ".lock";

/// Where the best weights came from.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BestInfo {
    /// 0-based index of the last episode of the best window.
    pub episode: usize,
    /// That window's mean training score.
    pub rolling_mean: f64,
    /// The window, episodes.
    pub window: usize,
}

/// What a run folder's `config.json` holds: enough to refuse a resume with other settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunFile {
    /// The scenario's name.
    pub scenario: String,
    /// Whether the run stops at the paper's convergence.
    pub until_converged: bool,
    /// The training settings.
    pub config: TrainConfig,
}

/// An open run folder (see the module docs).
pub struct RunDir {
    out: PathBuf,
    _lock: std::fs::File,
}

impl RunDir {
    /// Opens `out`: takes its lock and removes what killed writes left.
    /// With `resume` and a checkpoint there, checks `run` against its
    /// `config.json` and returns true (the caller resumes, then
    /// [`RunDir::keep_log_before`]); else clears an earlier run's log, best
    /// weights and best info and returns false. Then writes `run` as the
    /// folder's `config.json` (on a resume only what may change differs:
    /// the budget, the workers, the stopping rule).
    pub fn open(out: &Path, run: &RunFile, resume: bool) -> Result<(Self, bool)> {
        let lock = crate::write::lock_folder(out, LOCK, "another training run")?;
        let dir = Self { out: out.to_owned(), _lock: lock };
        let resuming = resume && dir.checkpoint().exists();
        if !resuming {
            // A fresh run (or one killed before its first checkpoint) starts its log anew.
            for stale in [dir.log(), out.join(BEST), out.join(BEST_INFO)] {
                crate::write::remove_if_exists(&stale)?;
            }
        } else {
            check_same_run(&out.join(CONFIG), run)?;
        }
        crate::write::atomic(&out.join(CONFIG), serde_json::to_string_pretty(run)?.as_bytes())?;
        Ok((dir, resuming))
    }

    /// On resume from the checkpoint of `episode`: cuts the log back to the
    /// episodes before it and returns the best window fed with their scores.
    pub fn keep_log_before(&self, episode: u64) -> Result<RollingBest> {
        let mut best = RollingBest::new(ROLLING_WINDOW);
        for score in keep_log_rows_before(&self.log(), episode)? {
            best.push(score);
        }
        Ok(best)
    }

    /// The latest checkpoint's path.
    pub fn checkpoint(&self) -> PathBuf {
        self.out.join(CHECKPOINT)
    }

    fn log(&self) -> PathBuf {
        self.out.join(LOG)
    }

    /// Writes the latest checkpoint.
    pub fn save_checkpoint(&self, bytes: &[u8]) -> Result<()> {
        crate::write::atomic(&self.checkpoint(), bytes)
    }

    /// Writes the best weights and where they came from.
    pub fn save_best(&self, weights: &[u8], info: &BestInfo) -> Result<()> {
        crate::write::atomic(&self.out.join(BEST), weights)?;
        crate::write::atomic(&self.out.join(BEST_INFO), serde_json::to_string_pretty(info)?.as_bytes())
    }

    /// The episode log, appended to (its header written if it is new), for
    /// `models` models, with the teacher's cross-entropy columns if `taught`.
    pub fn episode_log(&self, models: usize, taught: bool) -> Result<EpisodeLog> {
        let path = self.log();
        let new = !path.exists();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        let mut log = EpisodeLog { csv: csv::Writer::from_writer(file), taught };
        if new {
            let mut header: Vec<String> =
                ["episode", "seed", "score", "los_events", "agent_steps"].map(String::from).into();
            for m in 0..models {
                header.extend(STATS.iter().map(|col| format!("{col}_m{m}")));
                if taught {
                    header.push(format!("teacher_ce_m{m}"));
                }
            }
            log.csv.write_record(&header)?;
            log.flush()?;
        }
        Ok(log)
    }
}

/// Each model's columns after its mean reward, in the update's statistics' order.
const STATS: [&str; 8] = [
    "mean_reward",
    "policy_loss",
    "value_loss",
    "intent_ce",
    "entropy",
    "approx_kl",
    "clip_frac",
    "explained_variance",
];

/// A run's `episodes.csv`, a row an episode.
pub struct EpisodeLog {
    csv: csv::Writer<std::fs::File>,
    taught: bool,
}

impl EpisodeLog {
    /// Appends the rows of an update's episodes, then flushes.
    pub fn write(&mut self, report: &UpdateReport) -> Result<()> {
        for (episode, e) in &report.episodes {
            let mut row = vec![
                episode.to_string(),
                e.seed.to_string(),
                e.score.to_string(),
                e.los_events.to_string(),
                e.agent_steps.to_string(),
            ];
            for (m, s) in report.stats.iter().enumerate() {
                row.push(e.mean_reward[m].map_or(String::new(), |r| format!("{r:.6}")));
                for v in [
                    s.policy_loss,
                    s.value_loss,
                    s.intent_ce,
                    s.entropy,
                    s.approx_kl,
                    s.clip_frac,
                    s.explained_variance,
                ] {
                    row.push(format!("{v:.6}"));
                }
                if self.taught {
                    row.push(s.teacher_ce.map_or(String::new(), |v| format!("{v:.6}")));
                }
            }
            self.csv.write_record(&row)?;
        }
        self.flush()
    }

    /// Flushes what is written.
    pub fn flush(&mut self) -> Result<()> {
        Ok(self.csv.flush()?)
    }
}

/// Refuses to resume a run with other settings, naming every one that
/// differs. `--episodes` (and the learning-rate schedule it sets), the
/// workers and `--until-converged` may change on a resume.
fn check_same_run(path: &Path, now: &RunFile) -> Result<()> {
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(()) };
    let mut saved: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))?;
    // Through text, as the saved file was, so floats compare as written.
    let mut now: serde_json::Value = serde_json::from_str(&serde_json::to_string(now)?)?;
    // Files leave the default attention form out.
    for v in [&mut saved, &mut now] {
        if v["config"]["attention"].is_null() {
            v["config"]["attention"] = Attention::default().name().into();
        }
    }
    const MAY_CHANGE: [&str; 4] =
        ["until_converged", "config.episodes", "config.workers", "config.ppo.learning_rate"];
    let differ = crate::settings::differences(&saved, &now, &MAY_CHANGE)?;
    if !differ.is_empty() {
        bail!("--resume: {} was trained with other settings: {}", path.display(), differ.join("; "));
    }
    Ok(())
}

/// On resume, drops log rows of episodes after the checkpoint (they will be
/// played again) and returns the scores kept, in order.
fn keep_log_rows_before(log: &Path, episode: u64) -> Result<Vec<f64>> {
    if !log.exists() {
        bail!("{} is missing although its run has a checkpoint: start the run afresh", log.display());
    }
    let mut reader = csv::Reader::from_path(log).with_context(|| format!("cannot read {}", log.display()))?;
    let header = reader.headers()?.clone();
    let score = header.iter().position(|h| h == "score");
    let score = score.with_context(|| format!("{} has no score column", log.display()))?;
    let mut out = csv::Writer::from_writer(Vec::new());
    out.write_record(&header)?;
    let mut scores = Vec::new();
    for (i, row) in reader.records().enumerate() {
        let row = row.with_context(|| format!("{}: malformed row {}", log.display(), i + 2))?;
        let e: u64 = row
            .get(0)
            .and_then(|s| s.parse().ok())
            .with_context(|| format!("{}: bad episode number in row {}", log.display(), i + 2))?;
        if e < episode {
            let s = row.get(score).and_then(|s| s.parse().ok());
            scores.push(s.with_context(|| format!("{}: bad score in row {}", log.display(), i + 2))?);
            out.write_record(&row)?;
        }
    }
    crate::write::atomic(log, &out.into_inner()?)?;
    Ok(scores)
}
