//! `cargo xtask reproduce`: the paper's experiments end to end — training,
//! test episodes, tables beside the paper's numbers, figures — resumable
//! stage by stage.
//!
//! - [`plan`]: profiles, budgets, conditions, what each stage trains or tests;
//! - [`stages`]: running a stage once and caching its result;
//! - [`report`] and [`figures`]: the markdown report and its figures;
//! - [`paper`]: the paper's numbers, as data.

mod figures;
mod paper;
mod plan;
mod report;
mod stages;

use crate::progress::Progress;
use crate::write;
use agents::{EnvConfig, Policy, RewardParams, RulePolicy};
use anyhow::{bail, Context, Result};
use clap::Args;
use eval::{Stats, TEST_SEED_BASE};
use learning::{Framework, LearnedPolicy};
use plan::{Budget, Case, Condition, Guard, Profile, Stage};
use report::{Cell, Curve, RealCell, Results};
use serde::Serialize;
use stages::Stages;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct ReproduceArgs {
    /// Budget profile.
    #[arg(long, value_enum, default_value = "quick")]
    profile: Profile,
    /// Output folder (report.md, figures, CSVs, runs); a rerun continues it.
    #[arg(long, default_value = "out/reproduce")]
    out: PathBuf,
    /// Rollout threads of each stage (default: the cores divided among the
    /// jobs).
    #[arg(long)]
    workers: Option<usize>,
    /// Stages of one wave run at once (default: one per core, each with
    /// one rollout thread, the matrix products sharing the cores): two
    /// trainings side by side beat one on both cores (1 thread: 26.5 s for
    /// what 2 threads do in 18.4 s). Results do not depend on it.
    #[arg(long)]
    jobs: Option<usize>,
    /// No progress display.
    #[arg(long)]
    quiet: bool,
    /// Print the profile's stages (index, name, wave, what each needs) and stop.
    #[arg(long)]
    list_stages: bool,
    /// With --list-stages: as JSON.
    #[arg(long, requires = "list_stages")]
    json: bool,
    /// Run only this stage (a name from --list-stages) into --out.
    #[arg(long, conflicts_with_all = ["stage_index", "collect", "list_stages"])]
    stage: Option<String>,
    /// Run only the stage at this index of --list-stages (a job array's task index).
    #[arg(long, conflicts_with_all = ["collect", "list_stages"])]
    stage_index: Option<usize>,
    /// Build the report from the finished stages only; fail naming the missing ones.
    #[arg(long, conflicts_with = "list_stages")]
    collect: bool,
    #[command(flatten)]
    precision: crate::precision::Flag,
}

#[derive(Serialize)]
struct StageInfo {
    index: usize,
    name: String,
    wave: usize,
    needs: Vec<String>,
    /// A training stage's episode budget (absent for a test stage).
    #[serde(skip_serializing_if = "Option::is_none")]
    episodes: Option<u64>,
}

#[derive(Serialize)]
struct Summary<'a> {
    budget: &'a Budget,
    /// Wall time of a single-process run; null when collected from stages run apart.
    seconds: Option<f64>,
    /// (stage, seconds of the process that finished it; null if not kept).
    stage_seconds: Vec<(String, Option<f64>)>,
    /// (stage, the machine it computed on; null if not kept).
    stage_machines: Vec<(String, Option<String>)>,
    /// (condition, framework, first convergence episode, training episodes played).
    convergence: Vec<(String, &'static str, Option<usize>, usize)>,
    /// (condition, policy, detection, shielded, result).
    tests: Vec<(String, &'static str, &'static str, bool, &'a stages::TestResult)>,
    /// (real sector, policy, result): exact detection, the recipe's intruder rule.
    real_tests: Vec<(&'static str, &'static str, &'a stages::RealResult)>,
    realtime_ms_per_step: Option<(usize, f64, f64)>,
}

pub fn run(args: ReproduceArgs) -> Result<()> {
    let started = Instant::now();
    let budget = Budget { precision: args.precision.value, ..Budget::of(args.profile) };
    let conditions = plan::conditions(&budget);
    let all = plan::stages(&budget);
    if args.list_stages {
        return list(&all, &budget, args.json);
    }
    let chosen = match (&args.stage, args.stage_index) {
        (Some(name), _) => Some(*all.iter().find(|s| s.name() == *name).with_context(|| {
            format!("no stage `{name}` in profile {:?} (see --list-stages)", args.profile)
        })?),
        (None, Some(i)) => Some(*all.get(i).with_context(|| {
            format!("--stage-index {i}: profile {:?} has stages 0 to {}", args.profile, all.len() - 1)
        })?),
        (None, None) => None,
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = args.jobs.unwrap_or(cores);
    anyhow::ensure!((1..=1024).contains(&jobs), "--jobs must be 1 to 1024, got {jobs}");
    let stages = Stages {
        out: &args.out,
        budget: &budget,
        workers: args.workers.or((jobs > 1 && chosen.is_none()).then(|| (cores / jobs).max(1))),
        progress: Progress::new(chosen.map_or(all.len(), |_| 1) as u64, "stages", args.quiet),
        collect: args.collect,
    };
    if let Some(stage) = chosen {
        stages.run(&stage)?;
        stages.progress.finish();
        println!("stage {} done: {}", stage.name(), stages.result_file(&stage).display());
        return Ok(());
    }

    let (mut curves, mut cells, mut missing, mut timings) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut real_curves, mut real_cells) = (Vec::new(), Vec::new());
    for (stage, finished) in all.iter().zip(run_waves(&stages, &all, jobs)?) {
        let finished = match finished {
            Ok(f) => f,
            Err(e) if e.is::<stages::UnfinishedStage>() => {
                missing.push(stage.name());
                continue;
            }
            Err(e) => return Err(e),
        };
        timings.push((*stage, finished.cost));
        match (finished.output, *stage) {
            (stages::StageOutput::Scores(scores), Stage::Train(condition, framework)) => {
                curves.push(Curve { condition, framework, scores })
            }
            (stages::StageOutput::Test(result), Stage::Test(condition, tested, detection, guard)) => {
                cells.push(Cell { condition, tested, detection, guard, result })
            }
            (stages::StageOutput::Scores(scores), Stage::TrainReal(sector)) => {
                real_curves.push((sector, scores))
            }
            (stages::StageOutput::Real(result), Stage::TestReal(sector, tested)) => {
                real_cells.push(RealCell { sector, tested, result })
            }
            _ => unreachable!("a stage gives the output of its kind"),
        }
    }
    if !missing.is_empty() {
        bail!(
            "{} of {} stages are not finished in {}: {} (run each with --stage NAME)",
            missing.len(),
            all.len(),
            args.out.display(),
            missing.join(", ")
        );
    }
    stages.progress.finish();
    let realtime = realtime(&stages, &conditions)?;
    let seconds = (!args.collect).then(|| started.elapsed().as_secs_f64());
    let results =
        Results { budget: &budget, curves, cells, real_curves, real_cells, realtime, seconds, timings };

    let mut md = report::markdown(&results);
    let stems = figures::draw(&args.out.join("figures"), &results)?;
    let _ = writeln!(md, "\n## Figures\n");
    for stem in &stems {
        let _ = writeln!(md, "![{stem}](figures/{stem}.png)");
    }
    let _ = writeln!(md, "\nTraining logs (one CSV row per episode): `runs/*/episodes.csv`; best weights and which episode they are from: `runs/*/best.safetensors`, `runs/*/best.json`; per-stage results: `stages/*.json`; everything: `summary.json`.");
    write::atomic(&args.out.join("report.md"), md.as_bytes())?;
    write_data(&args.out, &results)?;
    println!("report: {}", args.out.join("report.md").display());
    Ok(())
}

/// Runs every stage, wave after wave, `jobs` stages of a wave at a time
/// (its trainings first: they are the long ones); the outputs in `all`'s
/// order, each an output or [`stages::UnfinishedStage`]. A wave with a failed stage
/// ends the run with the first failure (in `all`'s order) once its other
/// stages are done.
fn run_waves(stages: &Stages<'_>, all: &[Stage], jobs: usize) -> Result<Vec<Result<stages::FinishedStage>>> {
    let mut outputs: Vec<Option<Result<stages::FinishedStage>>> = all.iter().map(|_| None).collect();
    let waves = all.iter().map(Stage::wave).max().map_or(0, |w| w + 1);
    for wave in 0..waves {
        let mut order: Vec<usize> = (0..all.len()).filter(|&i| all[i].wave() == wave).collect();
        order.sort_by_key(|&i| !matches!(all[i], Stage::Train(..) | Stage::TrainReal(_)));
        let next = std::sync::atomic::AtomicUsize::new(0);
        let done = std::sync::Mutex::new(Vec::new());
        std::thread::scope(|scope| {
            for _ in 0..jobs.min(order.len()) {
                scope.spawn(|| loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&i) = order.get(k) else { break };
                    let output = stages.run(&all[i]);
                    done.lock().unwrap_or_else(|e| e.into_inner()).push((i, output));
                });
            }
        });
        let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
        done.sort_by_key(|(i, _)| *i);
        for (i, output) in done {
            match output {
                Err(e) if !e.is::<stages::UnfinishedStage>() => return Err(e),
                output => outputs[i] = Some(output),
            }
        }
    }
    Ok(outputs.into_iter().map(|o| o.expect("every stage is in one wave")).collect())
}

fn list(all: &[Stage], budget: &Budget, json: bool) -> Result<()> {
    let infos: Vec<StageInfo> = all
        .iter()
        .enumerate()
        .map(|(index, s)| StageInfo {
            index,
            name: s.name(),
            wave: s.wave(),
            needs: s.needs().iter().map(Stage::name).collect(),
            episodes: match s {
                Stage::Train(c, _) => Some(budget.episodes(c)),
                Stage::TrainReal(_) => Some(budget.real_episodes),
                Stage::Test(..) | Stage::TestReal(..) => None,
            },
        })
        .collect();
    if json {
        println!("{}", serde_json::to_string_pretty(&infos)?);
    } else {
        for i in &infos {
            let needs =
                if i.needs.is_empty() { String::new() } else { format!("  needs {}", i.needs.join(", ")) };
            let budget = i.episodes.map_or(String::new(), |e| format!("  ({e} episodes)"));
            println!("{:>4}  wave {}  {}{budget}{needs}", i.index, i.wave, i.name);
        }
    }
    Ok(())
}

fn write_data(out: &std::path::Path, r: &Results<'_>) -> Result<()> {
    use eval::curves::{first_convergence, PERFECT_SCORE, ROLLING_WINDOW};
    let summary = Summary {
        budget: r.budget,
        seconds: r.seconds,
        stage_seconds: r.timings.iter().map(|(s, c)| (s.name(), c.as_ref().map(|c| c.seconds))).collect(),
        stage_machines: r
            .timings
            .iter()
            .map(|(s, c)| (s.name(), c.as_ref().and_then(|c| c.machine.clone())))
            .collect(),
        convergence: r
            .curves
            .iter()
            .map(|c| {
                let conv = first_convergence(&c.scores, ROLLING_WINDOW, PERFECT_SCORE);
                (c.condition.key(), c.framework.name(), conv.map(|e| e + 1), c.scores.len())
            })
            .collect(),
        tests: r
            .cells
            .iter()
            .map(|c| {
                (c.condition.key(), c.tested.key(), c.detection.name(), c.guard == Guard::Shielded, &c.result)
            })
            .collect(),
        real_tests: r.real_cells.iter().map(|c| (c.sector.0, c.tested.key(), &c.result)).collect(),
        realtime_ms_per_step: r.realtime,
    };
    write::atomic(&out.join("summary.json"), serde_json::to_string_pretty(&summary)?.as_bytes())?;
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "condition",
        "policy",
        "los_detection",
        "shield",
        "mean",
        "std",
        "median",
        "aircraft_lost",
        "los_pairs",
        "episodes",
        "intent_accuracy",
        "delay_s",
        "override_rate",
        "weights",
    ])?;
    for c in &r.cells {
        let t = &c.result;
        w.write_record([
            c.condition.key(),
            c.tested.key().to_owned(),
            c.detection.name().to_owned(),
            c.guard.shield().unwrap_or_default(),
            t.mean.to_string(),
            t.std.to_string(),
            t.median.to_string(),
            t.aircraft_lost.to_string(),
            t.los_pairs.to_string(),
            t.episodes.to_string(),
            t.intent_accuracy.map_or(String::new(), |a| a.to_string()),
            t.delay_s.map_or(String::new(), |a| a.to_string()),
            t.override_rate.map_or(String::new(), |a| a.to_string()),
            t.weights.clone().unwrap_or_default(),
        ])?;
    }
    write::atomic(&out.join("tests.csv"), &w.into_inner()?)
}

/// Decision latency for every aircraft of case D at its peak, with trained
/// MAASA models (of case D when trained, else of the first condition):
/// (aircraft, ms per step, ms per aircraft).
fn realtime(stages: &Stages<'_>, conditions: &[Condition]) -> Result<Option<(usize, f64, f64)>> {
    let c = conditions.iter().find(|c| c.case == Case::D).or(conditions.first()).copied();
    let Some(c) = c else { return Ok(None) };
    let file = crate::policies::weights_file(&stages.run_dir(&c, Framework::Maasa));
    let mut policies: Vec<Box<dyn Policy>> =
        LearnedPolicy::load_all(&file)?.into_iter().map(|p| Box::new(p) as Box<dyn Policy>).collect();
    let models = policies.len();
    let config = EnvConfig { reward_functions: RewardParams::first(models), ..EnvConfig::default() };
    let mut env = agents::Env::new(scenarios::Scenario::builtin("d")?, config)?;
    // Fly case D with the rule controller to its peak, then time the learned models there.
    let nominal = env.scenario().performance.speed_initial;
    let mut rule: Vec<Box<dyn Policy>> =
        (0..models).map(|_| Box::new(RulePolicy::new(nominal)) as Box<dyn Policy>).collect();
    let record = agents::record_episode(&mut env, &mut rule, TEST_SEED_BASE);
    let peak_step =
        record.steps.iter().enumerate().max_by_key(|(_, s)| s.aircraft.len()).map_or(0, |(i, _)| i);
    env.reset(TEST_SEED_BASE);
    let mut d = agents::Decisions::default();
    let mut rng = rand::rngs::mock::StepRng::new(0, 1);
    for _ in 0..peak_step {
        d.resize_for(env.observation());
        let norm = *env.normalisation();
        for (g, b) in env.observation().groups.iter().enumerate() {
            rule[g].act(b, &norm, &mut rng, &mut d.actions[g], None);
        }
        env.step(&d)?;
    }
    let obs = env.observation().clone();
    let norm = *env.normalisation();
    let mut times = Vec::new();
    for _ in 0..21 {
        d.resize_for(&obs);
        let t = Instant::now();
        for (g, b) in obs.groups.iter().enumerate() {
            policies[g].act(b, &norm, &mut rng, &mut d.actions[g], None);
        }
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let ms = Stats::of(times).median;
    let n = obs.agents();
    Ok(Some((n, ms, ms / n.max(1) as f64)))
}
