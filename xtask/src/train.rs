//! `cargo xtask train`: heterogeneous PPO training with progress, a CSV row
//! per episode and atomic checkpoints: the latest (`checkpoint.safetensors`,
//! to resume) and the best weights (`best.safetensors`: the best
//! 150-episode rolling mean of the training score, the weights the paper
//! tests; `best.json` says which episode).

use agents::Controller;
use anyhow::{bail, Context, Result};
use clap::Args;
use eval::curves::{RollingBest, ROLLING_WINDOW};
use learning::kickstart::Kickstart;
use learning::{Attention, Framework, Preset, TrainConfig, Trainer, UpdateReport};
use scenarios::Scenario;
use std::path::{Path, PathBuf};

use crate::run_dir::{BestInfo, RunDir, RunFile};
use crate::run_dir::{BEST, CHECKPOINT};
#[derive(Args, Clone)]
pub struct TrainArgs {
    #[command(flatten)]
    pub precision: crate::precision::Flag,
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
    /// Threads of the run, for its rollouts and its matrix products
    /// (default: all cores). Two runs side by side on 2 cores: 1 each, or
    /// their products contend for both cores.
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
    /// PPO preset: tuned (measured best on 2 cores; `ours` is its old name) or paper (the authors' code).
    #[arg(long, default_value = "tuned")]
    pub preset: String,
    /// Adam learning rate, instead of the preset's.
    #[arg(long)]
    pub learning_rate: Option<f64>,
    /// Anneal the learning rate linearly to 0 over --episodes (true/false), instead of the preset's.
    #[arg(long)]
    pub anneal_lr: Option<bool>,
    /// Episodes played between two updates, instead of the preset's.
    #[arg(long)]
    pub episodes_per_update: Option<usize>,
    /// PPO epochs per update, instead of the preset's.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// PPO minibatch size, instead of the preset's.
    #[arg(long)]
    pub minibatch: Option<usize>,
    /// Entropy coefficient, instead of the preset's (Table I: 1e-4).
    #[arg(long)]
    pub ent_coef: Option<f32>,
    /// State reward of a step that ends in a loss of separation, instead of
    /// the preset's (tuned: −5; the paper: −1; −100 = −1 for every step it
    /// would have stayed lost, at γ = 0.99).
    #[arg(long, allow_hyphen_values = true)]
    pub los_reward: Option<f64>,
    /// Reward per minute of delay (≤ 0; not in the paper, whose rewards
    /// have no delay term; default 0): each step pays this × the time it
    /// took beyond flying its distance at the initial speed, / 60 s.
    #[arg(long, allow_hyphen_values = true)]
    pub delay_reward: Option<f64>,
    /// Attention form, instead of the preset's: scaled (tuned: masked scaled
    /// dot-product) or authors (the authors' code: unscaled, no query
    /// projection, tanh output).
    #[arg(long)]
    pub attention: Option<String>,
    #[command(flatten)]
    pub sight: crate::sight::SightFlags,
    /// Kickstart from a teacher: a baseline (rule, rule-shared: the rule
    /// where the earlier aircraft also speeds up, mvp, planner: privileged,
    /// it knows the episode's traffic, hold, random), alone or under the
    /// MVP shield as shielded-NAME (shielded-rule-shared, ...):
    /// the loss gains a
    /// cross-entropy towards its advisories, weighted --kickstart-coef at the
    /// start and falling linearly to --kickstart-floor at --kickstart-episodes.
    #[arg(long)]
    pub kickstart: Option<String>,
    /// The teacher cross-entropy's weight at the first update.
    #[arg(long, default_value_t = 1.0, requires = "kickstart")]
    pub kickstart_coef: f32,
    /// Training episodes over which the teacher's weight falls to the floor.
    #[arg(long, default_value_t = 500, requires = "kickstart")]
    pub kickstart_episodes: u64,
    /// The teacher's weight kept after --kickstart-episodes (0: plain PPO then).
    #[arg(long, default_value_t = 0.0, requires = "kickstart")]
    pub kickstart_floor: f32,
    /// The weight, inside the teacher's cross-entropy, of a state where the
    /// teacher's shield overrode its policy (shielded-rule: its last-moment
    /// resolutions); 1: every state alike.
    #[arg(long, default_value_t = 1.0, requires = "kickstart")]
    pub kickstart_critical: f32,
    /// Stop once the 150-episode rolling mean of the score is 50 (the paper's convergence).
    #[arg(long)]
    pub until_converged: bool,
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

/// The scenario (with the run's traffic settings) and the training settings
/// these arguments ask for, every flag checked.
pub fn settings(args: &TrainArgs) -> Result<(Scenario, TrainConfig)> {
    if args.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let preset = args
        .preset
        .parse::<Preset>()
        .ok()
        .with_context(|| format!("unknown --preset `{}`: expected tuned or paper", args.preset))?;
    let mut c = TrainConfig::preset(preset, framework(&args.framework)?, args.episodes, args.seed);
    c.env.reward_functions = crate::policies::reward_functions(args.models)?;
    args.sight.apply(&mut c.env)?;
    c.ppo.precision = args.precision.value;
    if let Some(name) = &args.attention {
        c.attention = name
            .parse::<Attention>()
            .ok()
            .with_context(|| format!("unknown --attention `{name}`: expected scaled or authors"))?;
    }
    if let Some(r) = args.los_reward {
        if !(r.is_finite() && r <= 0.0) {
            bail!("--los-reward must be a number <= 0, got {r}");
        }
        c.env.los_reward = r;
    }
    if let Some(w) = args.delay_reward {
        if !(w.is_finite() && w <= 0.0) {
            bail!("--delay-reward must be a number <= 0, got {w}");
        }
        c.env.delay_reward = w;
    }
    if let Some(w) = args.workers {
        if w == 0 || w > 1024 {
            bail!("--workers must be 1 to 1024, got {w}");
        }
        c.workers = w;
    }
    if let Some(lr) = args.learning_rate {
        if !(lr.is_finite() && lr > 0.0) {
            bail!("--learning-rate must be a positive number, got {lr}");
        }
        c.ppo.learning_rate = lr;
    }
    if let Some(a) = args.anneal_lr {
        c.ppo.anneal_lr = a;
    }
    for (flag, v, max) in [
        ("--episodes-per-update", args.episodes_per_update, 10_000),
        ("--epochs", args.epochs, 1_000),
        ("--minibatch", args.minibatch, 1 << 24),
    ] {
        if v.is_some_and(|v| v == 0 || v > max) {
            bail!("{flag} must be 1 to {max}, got {}", v.unwrap_or(0));
        }
    }
    if let Some(n) = args.episodes_per_update {
        c.episodes_per_update = n;
    }
    if let Some(n) = args.epochs {
        c.ppo.update_epochs = n;
    }
    if let Some(n) = args.minibatch {
        c.ppo.minibatch_size = n;
    }
    if let Some(name) = &args.kickstart {
        let teacher = name.parse::<Controller>().map_err(|e| anyhow::anyhow!("--kickstart: {e}"))?;
        let (coef, episodes) = (args.kickstart_coef, args.kickstart_episodes);
        if !(coef.is_finite() && coef > 0.0) {
            bail!("--kickstart-coef must be a positive number, got {coef}");
        }
        if episodes == 0 {
            bail!("--kickstart-episodes must be at least 1");
        }
        let floor = args.kickstart_floor;
        if !(floor.is_finite() && (0.0..=coef).contains(&floor)) {
            bail!("--kickstart-floor must be a number from 0 to --kickstart-coef ({coef}), got {floor}");
        }
        let critical = args.kickstart_critical;
        if !(critical.is_finite() && critical > 0.0) {
            bail!("--kickstart-critical must be a positive number, got {critical}");
        }
        c.kickstart = Some(Kickstart { teacher, coef, episodes, floor, critical });
    }
    if let Some(e) = args.ent_coef {
        if !(e.is_finite() && e >= 0.0) {
            bail!("--ent-coef must be a number >= 0, got {e}");
        }
        c.ppo.ent_coef = e;
    }
    let mut s = Scenario::load(&args.scenario)?;
    if let Some(max) = args.interarrival_max {
        s.traffic.interarrival_max = max * 60.0;
        s.traffic.validate().context("--interarrival-max")?;
    }
    if let Some(n) = args.aircraft {
        s.traffic.aircraft = n;
        s.traffic.validate().context("--aircraft")?;
    }
    Ok((s, c))
}

/// How a run uses its folder.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Run folder: checkpoints, episode log, settings.
    pub out: PathBuf,
    /// Continue from the folder's checkpoint, if it has one.
    pub resume: bool,
    /// Checkpoint every this many episodes (and at the end).
    pub checkpoint_every: u64,
    /// Stop at the paper's convergence (a full window's mean at 50).
    pub until_converged: bool,
}

impl TrainArgs {
    /// The folder options of these arguments.
    pub fn run_options(&self) -> RunOptions {
        RunOptions {
            out: self.out.clone(),
            resume: self.resume,
            checkpoint_every: self.checkpoint_every,
            until_converged: self.until_converged,
        }
    }
}

/// Trains `config` on `scenario` into `run.out`; calls `progress` after
/// every update with the episodes done and the rolling mean of the score
/// (over the whole log, so a resumed run shows it at once).
pub fn train(
    scenario: Scenario,
    config: TrainConfig,
    run: &RunOptions,
    mut progress: impl FnMut(&UpdateReport, u64, Option<f64>),
) -> Result<()> {
    let episodes = config.episodes;
    let run_file = RunFile {
        scenario: scenario.name.clone(),
        until_converged: run.until_converged,
        config: config.clone(),
    };
    let (dir, resuming) = RunDir::open(&run.out, &run_file, run.resume)?;
    let (mut trainer, mut best) = if resuming {
        let t = Trainer::resume(scenario, config.clone(), &dir.checkpoint())?;
        let best = dir.keep_log_before(t.episode())?;
        (t, best)
    } else {
        (Trainer::new(scenario, config.clone())?, RollingBest::new(ROLLING_WINDOW))
    };
    let mut log = dir.episode_log(config.env.reward_functions.len(), config.kickstart.is_some())?;
    let mut last_saved = trainer.episode();
    while trainer.episode() < episodes && !(run.until_converged && best.converged()) {
        let stopped =
            || format!("training stopped; the last good checkpoint is {}", dir.checkpoint().display());
        let played = trainer.play().with_context(stopped)?;
        let mut new_best = None;
        for (episode, e) in played.episodes() {
            if let Some(mean) = best.push(e.score as f64) {
                new_best = Some(BestInfo {
                    episode: usize::try_from(*episode)?,
                    rolling_mean: mean,
                    window: ROLLING_WINDOW,
                });
            }
        }
        // The best window ends in this batch: save the weights that played
        // it, before the update changes them (the paper tests "the best model
        // weights from training").
        if let Some(info) = new_best {
            dir.save_best(&trainer.checkpoint()?, &info)?;
        }
        let report = match trainer.learn(played) {
            Ok(r) => r,
            Err(e) => {
                log.flush()?;
                return Err(e).with_context(stopped);
            }
        };
        log.write(&report)?;
        progress(&report, trainer.episode(), best.current());
        let done = trainer.episode() >= episodes || (run.until_converged && best.converged());
        if trainer.episode() - last_saved >= run.checkpoint_every || done {
            dir.save_checkpoint(&trainer.checkpoint()?)?;
            last_saved = trainer.episode();
        }
    }
    log.flush()
}

/// The training scores of a run's episode log, in episode order.
pub fn read_scores(log: &Path) -> Result<Vec<f64>> {
    let file = std::fs::File::open(log).with_context(|| format!("cannot read {}", log.display()))?;
    scores_in(file, log)
}

/// The score column of an episode log read from `reader`; `name` is the
/// file it came from, for the messages.
pub fn scores_in(reader: impl std::io::Read, name: &Path) -> Result<Vec<f64>> {
    let mut r = csv::Reader::from_reader(reader);
    let col = r
        .headers()
        .with_context(|| format!("cannot read {}", name.display()))?
        .iter()
        .position(|h| h == "score");
    let col = col.with_context(|| format!("{} has no score column", name.display()))?;
    r.records()
        .enumerate()
        .map(|(i, row)| {
            let row = row.with_context(|| format!("{}: bad row {}", name.display(), i + 2))?;
            let s = row.get(col).and_then(|s| s.parse().ok());
            s.with_context(|| format!("{}: bad score in row {}", name.display(), i + 2))
        })
        .collect()
}

pub fn run(args: TrainArgs) -> Result<()> {
    // `settings` checks --workers before any thread starts.
    let (scenario, config) = settings(&args)?;
    on_threads(args.workers, || run_with(&args, scenario, config))
}

/// Runs `f` on a pool of `threads` threads (every rayon task it starts
/// stays there), or on the global pool when `None`.
fn on_threads<R: Send>(threads: Option<usize>, f: impl FnOnce() -> Result<R> + Send) -> Result<R> {
    let Some(n) = threads else { return f() };
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .context("cannot start the run's compute threads")?
        .install(f)
}

fn run_with(args: &TrainArgs, scenario: Scenario, config: TrainConfig) -> Result<()> {
    let progress = crate::progress::Progress::new(args.episodes, "episodes", args.quiet);
    let mut los = 0usize;
    let started = std::time::Instant::now();
    let mut steps = 0usize;
    train(scenario, config, &args.run_options(), |report, done, rolling| {
        for (_, e) in &report.episodes {
            los += e.los_events;
            steps += e.agent_steps;
        }
        let rate = steps as f64 / started.elapsed().as_secs_f64();
        let mean = rolling.map_or("-".into(), |m| format!("{m:.2}"));
        progress.update(
            done,
            &format!("score({ROLLING_WINDOW}) {mean}, LOS pairs this session {los}, {rate:.0} agent-steps/s"),
        );
    })?;
    progress.finish();
    let best = args.out.join(BEST);
    if best.exists() {
        println!("checkpoints: {} (latest), {} (best)", args.out.join(CHECKPOINT).display(), best.display());
    } else {
        println!(
            "checkpoint: {} (latest; no best weights: fewer than {ROLLING_WINDOW} episodes played)",
            args.out.join(CHECKPOINT).display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::on_threads;

    #[test]
    fn a_run_computes_on_the_threads_it_was_given() {
        for n in [1, 3] {
            let inside = on_threads(Some(n), || Ok(rayon::current_num_threads())).unwrap();
            assert_eq!(inside, n);
        }
        let global = on_threads(None, || Ok(rayon::current_num_threads())).unwrap();
        assert_eq!(global, rayon::current_num_threads());
    }
}
