//! `cargo xtask train`: heterogeneous PPO training with progress, a CSV row
//! per episode and atomic checkpoints.

use agents::{EnvConfig, RewardParams};
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use learning::{Framework, TrainConfig, Trainer, UpdateReport};
use scenarios::Scenario;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

/// The checkpoint's file name inside a run folder.
pub const CHECKPOINT: &str = "checkpoint.safetensors";
/// The per-episode log's file name inside a run folder.
pub const LOG: &str = "episodes.csv";

#[derive(Args, Clone)]
pub struct TrainArgs {
    /// A built-in name (a, b, c, d) or a sector file.
    #[arg(long)]
    pub scenario: String,
    /// maasa or d2mav-a.
    #[arg(long, default_value = "maasa")]
    pub framework: String,
    /// Number of reward functions (R1..Rm of Table III), one network each.
    #[arg(long, default_value_t = 3)]
    pub models: usize,
    /// Training episodes.
    #[arg(long)]
    pub episodes: u64,
    /// Rollout threads (default: all cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Seed of the run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run folder: checkpoint, episode log.
    #[arg(long)]
    pub out: PathBuf,
    /// Continue the run in --out from its checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Checkpoint every this many episodes (and at the end).
    #[arg(long, default_value_t = 100)]
    pub checkpoint_every: u64,
    /// Longest inter-arrival gap, minutes (sensitivity runs: 8, 10).
    #[arg(long)]
    pub interarrival_max: Option<f64>,
    /// Aircraft per episode, instead of the sector file's.
    #[arg(long)]
    pub aircraft: Option<usize>,
    /// Adam learning rate (the paper's Table I: 1e-4).
    #[arg(long)]
    pub learning_rate: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

pub fn framework(name: &str) -> Result<Framework> {
    match name {
        "maasa" => Ok(Framework::Maasa),
        "d2mav-a" | "d2mava" => Ok(Framework::D2mavA),
        other => bail!("unknown framework `{other}`: expected maasa or d2mav-a"),
    }
}

/// The scenario with the run's traffic settings.
pub fn scenario(args: &TrainArgs) -> Result<Scenario> {
    let mut s = Scenario::load(&args.scenario)?;
    if let Some(max) = args.interarrival_max {
        s.traffic.interarrival_max = max * 60.0;
        s.traffic.validate().context("--interarrival-max")?;
    }
    if let Some(n) = args.aircraft {
        s.traffic.aircraft = n;
        s.traffic.validate().context("--aircraft")?;
    }
    Ok(s)
}

pub fn config(args: &TrainArgs) -> Result<TrainConfig> {
    if !(1..=5).contains(&args.models) {
        bail!("--models must be 1 to 5 (the reward functions of Table III), got {}", args.models);
    }
    let mut c = TrainConfig::new(framework(&args.framework)?, args.episodes, args.seed);
    c.env = EnvConfig { models: RewardParams::first(args.models), ..EnvConfig::default() };
    if let Some(w) = args.workers {
        c.workers = w.max(1);
    }
    if let Some(lr) = args.learning_rate {
        if !(lr.is_finite() && lr > 0.0) {
            bail!("--learning-rate must be a positive number, got {lr}");
        }
        c.ppo.learning_rate = lr;
    }
    Ok(c)
}

/// Trains as `args` says; calls `progress` after every update with the episodes done.
pub fn train(args: &TrainArgs, mut progress: impl FnMut(&UpdateReport, u64)) -> Result<()> {
    let scenario = scenario(args)?;
    let config = config(args)?;
    let ckpt = args.out.join(CHECKPOINT);
    let log = args.out.join(LOG);
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut trainer = if args.resume && ckpt.exists() {
        let t = Trainer::resume(scenario, config.clone(), &ckpt)?;
        keep_log_rows_before(&log, t.episode())?;
        t
    } else {
        Trainer::new(scenario, config.clone())?
    };
    let models = config.env.models.len();
    let new_log = !log.exists();
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log)
        .with_context(|| format!("cannot open {}", log.display()))?;
    let mut csv = csv::Writer::from_writer(file);
    if new_log {
        let mut header = vec![
            "episode".to_string(),
            "seed".into(),
            "score".into(),
            "los_events".into(),
            "agent_steps".into(),
        ];
        for m in 0..models {
            for col in [
                "mean_reward",
                "policy_loss",
                "value_loss",
                "intent_ce",
                "entropy",
                "approx_kl",
                "clip_frac",
                "explained_variance",
            ] {
                header.push(format!("{col}_m{m}"));
            }
        }
        csv.write_record(&header)?;
    }
    let mut last_saved = trainer.episode();
    while trainer.episode() < args.episodes {
        let report = match trainer.step() {
            Ok(r) => r,
            Err(e) => {
                csv.flush()?;
                return Err(e).with_context(|| {
                    format!("training stopped; the last good checkpoint is {}", ckpt.display())
                });
            }
        };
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
            }
            csv.write_record(&row)?;
        }
        csv.flush()?;
        progress(&report, trainer.episode());
        if trainer.episode() - last_saved >= args.checkpoint_every || trainer.episode() >= args.episodes {
            csv.flush()?;
            trainer.save(&ckpt)?;
            last_saved = trainer.episode();
        }
    }
    csv.flush()?;
    Ok(())
}

/// On resume, drops log rows of episodes after the checkpoint (they will be played again).
fn keep_log_rows_before(log: &Path, episode: u64) -> Result<()> {
    if !log.exists() {
        return Ok(());
    }
    let mut reader = csv::Reader::from_path(log).with_context(|| format!("cannot read {}", log.display()))?;
    let header = reader.headers()?.clone();
    let mut out = csv::Writer::from_writer(Vec::new());
    out.write_record(&header)?;
    for row in reader.records() {
        let row = row.with_context(|| format!("malformed row in {}", log.display()))?;
        let e: u64 = row
            .get(0)
            .and_then(|s| s.parse().ok())
            .with_context(|| format!("bad episode number in {}", log.display()))?;
        if e < episode {
            out.write_record(&row)?;
        }
    }
    crate::write::atomic(log, &out.into_inner()?)
}

pub fn run(args: TrainArgs) -> Result<()> {
    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(args.episodes) };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} episodes ({per_sec}, eta {eta}) {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let mut window: VecDeque<usize> = VecDeque::new();
    let mut los = 0usize;
    let started = std::time::Instant::now();
    let mut steps = 0usize;
    train(&args, |report, done| {
        for (_, e) in &report.episodes {
            window.push_back(e.score);
            if window.len() > 100 {
                window.pop_front();
            }
            los += e.los_events;
            steps += e.agent_steps;
        }
        let mean = window.iter().sum::<usize>() as f64 / window.len().max(1) as f64;
        let rate = steps as f64 / started.elapsed().as_secs_f64();
        bar.set_position(done);
        bar.set_message(format!("score(100) {mean:.2}, LOS so far {los}, {rate:.0} agent-steps/s"));
    })?;
    bar.finish();
    println!("checkpoint: {}", args.out.join(CHECKPOINT).display());
    Ok(())
}
