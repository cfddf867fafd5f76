//! `cargo xtask bench`: learning speed, ours and PyTorch's, measured in one
//! run on this machine and reported as ratios.
//!
//! Our figures: batched inference of the MAASA network (K intruders per
//! ownship) at B = 1, 32 and 256; one PPO step on 2,048 samples; end-to-end
//! training on case A (rollouts and learning, agent-steps per second).
//! PyTorch's: the same network and PPO step (`bench/torch_maasa.py`), when
//! `import torch` works with the given Python. Every figure is the median of
//! `--reps` timings after a warm-up.
//!
//! With `--converge N`, also the time to a trained policy: case A from
//! scratch to the paper's convergence (`train --until-converged`, seed 1),
//! wall seconds and episodes, at most `N` episodes.
//!
//! Each figure is taken in every precision asked for (`--precision`; by
//! default f32 and, where the CPU runs it, bf16), ours against PyTorch's
//! f32 and its `torch.autocast("cpu", dtype=torch.bfloat16)`.

use anyhow::{bail, Context, Result};
use clap::Args;
use learning::infer::{InferenceNet, Workspace};
use learning::params::Adam;
use learning::ppo::update;
use learning::rollout::Samples;
use learning::{Framework, Network, PpoConfig, Precision, TrainConfig, Trainer};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scenarios::Scenario;
use serde::Serialize;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

#[derive(Args)]
pub struct BenchArgs {
    /// Intruders per ownship.
    #[arg(long, default_value_t = 10)]
    slots: usize,
    /// Timings per figure (the median is reported).
    #[arg(long, default_value_t = 20)]
    reps: usize,
    /// Training updates timed end to end (the trainer's defaults: 4 episodes of case A each).
    #[arg(long, default_value_t = 3)]
    updates: usize,
    /// The Python to run the PyTorch side with.
    #[arg(long, default_value = "python3")]
    python: String,
    /// Skip PyTorch.
    #[arg(long)]
    no_torch: bool,
    /// Also write the figures as JSON here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Precisions to measure, comma-separated: f32, bf16, auto (default:
    /// f32, and bf16 where this machine runs it).
    #[arg(long, value_delimiter = ',', value_parser = crate::precision::parse)]
    precision: Vec<Precision>,
    /// Also time a trained policy: MAASA on case A from scratch until
    /// converged (`train --scenario a --until-converged --seed 1`, preset
    /// `ours`, all cores), at most this many episodes, in each precision.
    /// Minutes, not seconds: off unless asked.
    #[arg(long, value_name = "EPISODES")]
    converge: Option<u64>,
}

/// Time to a trained policy in one precision.
#[derive(Serialize)]
struct Converged {
    precision: Precision,
    /// Wall seconds of the training, process start included.
    seconds: f64,
    /// Episodes played.
    episodes: u64,
    /// Whether it converged within the cap.
    converged: bool,
}

/// `train --until-converged` on case A, run as a child of this binary (the
/// command a user runs, nothing else in its process).
fn time_to_converge(cap: u64, p: Precision) -> Result<Converged> {
    let dir = std::env::temp_dir().join(format!("xtask-bench-converge-{}-{}", std::process::id(), p.name()));
    let _ = std::fs::remove_dir_all(&dir);
    let exe = std::env::current_exe().context("cannot find this binary")?;
    let start = Instant::now();
    let out = Command::new(exe)
        .args(["train", "--scenario", "a", "--until-converged", "--seed", "1", "--quiet"])
        .args(["--episodes", &cap.to_string(), "--precision", p.name(), "--out"])
        .arg(&dir)
        .output()
        .context("cannot run train")?;
    let seconds = start.elapsed().as_secs_f64();
    if !out.status.success() {
        bail!("train --until-converged failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    let log = dir.join(learning::run_folder::LOG);
    let file = std::fs::File::open(&log).with_context(|| format!("cannot read {}", log.display()))?;
    let scores = crate::train::scores_in(file, &log)?;
    let episodes = scores.len() as u64;
    let converged =
        eval::curves::first_convergence(&scores, eval::curves::ROLLING_WINDOW, eval::curves::PERFECT_SCORE)
            .is_some();
    let _ = std::fs::remove_dir_all(&dir);
    Ok(Converged { precision: p, seconds, episodes, converged })
}

const BATCHES: [usize; 3] = [1, 32, 256];
const PPO_SAMPLES: usize = 2048;

#[derive(Serialize)]
struct Figures {
    /// Where they were measured (`machine::describe`): a figure names its CPU kind.
    machine: String,
    threads: usize,
    slots: usize,
    ours: Vec<Ours>,
    torch: Option<TorchFigures>,
    /// With `--converge`.
    converge: Vec<Converged>,
}

/// Our figures in one precision.
#[derive(Serialize)]
struct Ours {
    precision: Precision,
    /// Seconds per batched inference, per B.
    inference_s: Vec<(usize, f64)>,
    ppo_step_s: f64,
    /// Agent-steps per second, case A, learning included.
    case_a_agent_steps_per_s: f64,
}

/// PyTorch's figures in one precision (f32, or bf16 under autocast).
#[derive(Serialize, serde::Deserialize)]
struct TorchRun {
    inference_s: std::collections::BTreeMap<String, f64>,
    ppo_step_s: f64,
}

#[derive(Serialize, serde::Deserialize)]
struct TorchFigures {
    torch: String,
    threads: usize,
    /// By precision name: `f32`, and `bf16` (autocast) when it ran.
    runs: std::collections::BTreeMap<String, TorchRun>,
}

/// The median of at least `reps` timings of `f`, taken for at least half a
/// second after half a second of warm-up (threads spun up, buffers grown,
/// clocks settled).
fn median(mut f: impl FnMut(), reps: usize) -> f64 {
    let warm = Instant::now();
    while warm.elapsed().as_secs_f64() < 0.5 {
        f();
    }
    let (start, mut t) = (Instant::now(), Vec::new());
    while t.len() < reps.max(1) || start.elapsed().as_secs_f64() < 0.5 {
        let s = Instant::now();
        f();
        t.push(s.elapsed().as_secs_f64());
    }
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn torch(args: &BenchArgs, threads: usize, precisions: &[Precision]) -> Result<Option<TorchFigures>> {
    if args.no_torch {
        return Ok(None);
    }
    let probe = Command::new(&args.python).args(["-c", "import torch"]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        println!("PyTorch: not importable with `{}` (pass --python); our figures only", args.python);
        return Ok(None);
    }
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bench/torch_maasa.py");
    let out = Command::new(&args.python)
        .arg(&script)
        .args(["--threads", &threads.to_string(), "--slots", &args.slots.to_string()])
        .args(["--samples", &PPO_SAMPLES.to_string(), "--reps", &args.reps.to_string()])
        .args(["--precisions", &precisions.iter().map(|p| p.name()).collect::<Vec<_>>().join(",")])
        .output()
        .with_context(|| format!("cannot run {} {}", args.python, script.display()))?;
    if !out.status.success() {
        bail!("{} failed:\n{}", script.display(), String::from_utf8_lossy(&out.stderr));
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    let figures =
        serde_json::from_str(line).with_context(|| format!("{} printed {line:?}", script.display()))?;
    Ok(Some(figures))
}

/// Our figures in precision `p`.
fn ours(args: &BenchArgs, p: Precision) -> Result<Ours> {
    let dev = dfdx::prelude::Cpu::default();
    let net = Network::new(&dev);
    let frozen = InferenceNet::new(&net, Framework::Maasa).with_precision(p)?;
    let mut ws = Workspace::default();
    let inference_s: Vec<(usize, f64)> = BATCHES
        .iter()
        .map(|&b| {
            let rows = Samples::synthetic(b, args.slots, 0).rows;
            (b, median(|| _ = std::hint::black_box(frozen.infer(&rows, &mut ws).values[0]), args.reps))
        })
        .collect();

    let samples = Samples::synthetic(PPO_SAMPLES, args.slots, 0);
    let cfg =
        PpoConfig { update_epochs: 1, minibatch_size: PPO_SAMPLES, precision: p, ..PpoConfig::default() };
    let (mut n, mut opt, mut grads) = (net.clone(), Adam::new(Default::default(), Some(0.5)), None);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let ppo_step_s = median(
        || {
            update(&mut n, &mut opt, &mut grads, Framework::Maasa, &samples, &cfg, &mut rng)
                .expect("finite losses on synthetic samples");
        },
        args.reps,
    );

    // The trainer's defaults: 4 episodes an update, 2 in lockstep per worker.
    let mut config = TrainConfig::new(Framework::Maasa, 1_000_000, 3);
    config.ppo.precision = p;
    let mut trainer = Trainer::new(Scenario::builtin("a")?, config)?;
    trainer.step()?;
    let mut rates: Vec<f64> = (0..args.updates.max(1))
        .map(|_| {
            let start = Instant::now();
            let r = trainer.step()?;
            let steps: usize = r.episodes.iter().map(|e| e.1.agent_steps).sum();
            Ok(steps as f64 / start.elapsed().as_secs_f64())
        })
        .collect::<Result<_>>()?;
    rates.sort_by(f64::total_cmp);
    Ok(Ours { precision: p, inference_s, ppo_step_s, case_a_agent_steps_per_s: rates[rates.len() / 2] })
}

pub fn run(args: BenchArgs) -> Result<()> {
    let threads = rayon::current_num_threads();
    let mut precisions: Vec<Precision> = if args.precision.is_empty() {
        [Precision::F32, Precision::Bf16].into_iter().filter(|p| p.supported()).collect()
    } else {
        args.precision.clone()
    };
    precisions.dedup();
    let ours: Vec<Ours> = precisions.iter().map(|&p| self::ours(&args, p)).collect::<Result<_>>()?;
    let torch = torch(&args, threads, &precisions)?;
    println!("Learning speed on {}, K = {} intruders (medians)", crate::machine::describe(), args.slots);
    match &torch {
        Some(t) => {
            println!("PyTorch {} on {} threads, same run (bf16: torch.autocast)\n", t.torch, t.threads)
        }
        None => println!(),
    }
    println!("{:<40} {:>12} {:>12} {:>10}", "figure", "ours", "PyTorch", "speed-up");
    let theirs = |p: Precision| torch.as_ref().and_then(|t| t.runs.get(p.name()));
    for o in &ours {
        let tag = o.precision.name();
        for &(b, s) in &o.inference_s {
            let t = theirs(o.precision).and_then(|t| t.inference_s.get(&b.to_string()).copied());
            let per_s = |s: f64| format!("{:.1}k/s", b as f64 / s / 1e3);
            println!(
                "{:<40} {:>12} {:>12} {:>10}",
                format!("{tag} inference B={b} (decisions/s)"),
                per_s(s),
                t.map_or("-".into(), per_s),
                t.map_or("-".into(), |t| format!("{:.2}x", t / s)),
            );
        }
        let t = theirs(o.precision).map(|t| t.ppo_step_s);
        println!(
            "{:<40} {:>12} {:>12} {:>10}",
            format!("{tag} PPO step on {PPO_SAMPLES} samples (ms)"),
            format!("{:.1}", o.ppo_step_s * 1e3),
            t.map_or("-".into(), |t| format!("{:.1}", t * 1e3)),
            t.map_or("-".into(), |t| format!("{:.2}x", t / o.ppo_step_s)),
        );
        println!(
            "{:<40} {:>12}",
            format!("{tag} case A training (agent-steps/s)"),
            format!("{:.0}", o.case_a_agent_steps_per_s)
        );
    }
    if let [f, h] = &ours[..] {
        println!("\n{} over {} (ours, same run):", h.precision.name(), f.precision.name());
        for (&(b, sf), &(_, sh)) in f.inference_s.iter().zip(&h.inference_s) {
            println!("  inference B={b}: {:.2}x", sf / sh);
        }
        println!("  PPO step: {:.2}x", f.ppo_step_s / h.ppo_step_s);
        println!("  case A training: {:.2}x", h.case_a_agent_steps_per_s / f.case_a_agent_steps_per_s);
    }
    let converge: Vec<Converged> = match args.converge {
        Some(cap) => precisions.iter().map(|&p| time_to_converge(cap, p)).collect::<Result<_>>()?,
        None => Vec::new(),
    };
    for c in &converge {
        println!(
            "{} case A to convergence (train --until-converged, seed 1): {:.0} s, {} episodes{}",
            c.precision.name(),
            c.seconds,
            c.episodes,
            if c.converged { "" } else { ", not converged within the cap" }
        );
    }
    let figures =
        Figures { machine: crate::machine::describe(), threads, slots: args.slots, ours, torch, converge };
    if let Some(path) = &args.json {
        crate::write::atomic(path, serde_json::to_string_pretty(&figures)?.as_bytes())?;
    }
    Ok(())
}
