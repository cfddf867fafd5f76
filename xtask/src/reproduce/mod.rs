//! `cargo xtask reproduce`: the paper's experiments end to end — training,
//! test episodes, tables beside the paper's numbers, figures — resumable
//! stage by stage.
//!
//! - [`plan`]: profiles, budgets, conditions, what each stage trains or tests;
//! - [`stages`]: running a stage once and caching its result;
//! - [`report`] and [`figures`]: the markdown report and its figures,
//!   [`data`] its data files;
//! - [`paper`]: the paper's numbers, as data.

mod data;
mod figures;
mod paper;
mod plan;
mod report;
mod stages;

use crate::progress::Progress;
use crate::write;
use agents::Policy;
use anyhow::{bail, Context, Result};
use clap::Args;
use eval::TEST_SEED_BASE;
use learning::{Framework, LearnedPolicy};
use plan::{Budget, Case, Condition, Profile, Stage};
use report::{Cell, Curve, RealCell, Results};
use serde::Serialize;
use stages::{StageOutput, Stages};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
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

/// The run, in named steps: plan the stages, run them (or one, or list
/// them), collect their outputs, measure the latency, write the report.
pub fn run(args: ReproduceArgs) -> Result<()> {
    let started = Instant::now();
    let budget = Budget { precision: args.precision.value, ..Budget::of(args.profile) };
    let all = plan::stages(&budget);
    if args.list_stages {
        return list(&all, &budget, args.json);
    }
    let chosen = chosen_stage(&args, &all)?;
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
    let finished = run_waves(&stages, &all, jobs)?;
    let collected = collect(&all, finished, &args.out)?;
    stages.progress.finish();
    let realtime = realtime(&stages, &plan::conditions(&budget))?;
    let results = Results {
        budget: &budget,
        curves: collected.curves,
        cells: collected.cells,
        real_curves: collected.real_curves,
        real_cells: collected.real_cells,
        realtime,
        seconds: (!args.collect).then(|| started.elapsed().as_secs_f64()),
        timings: collected.timings,
    };
    write_report(&args.out, &results)
}

/// The stage `--stage` or `--stage-index` names, if either does.
fn chosen_stage(args: &ReproduceArgs, all: &[Stage]) -> Result<Option<Stage>> {
    Ok(match (&args.stage, args.stage_index) {
        (Some(name), _) => Some(*all.iter().find(|s| s.name() == *name).with_context(|| {
            format!("no stage `{name}` in profile {:?} (see --list-stages)", args.profile)
        })?),
        (None, Some(i)) => Some(*all.get(i).with_context(|| {
            format!("--stage-index {i}: profile {:?} has stages 0 to {}", args.profile, all.len() - 1)
        })?),
        (None, None) => None,
    })
}

/// The stages' outputs, sorted by kind for the report.
#[derive(Default)]
struct Collected {
    curves: Vec<Curve>,
    cells: Vec<Cell>,
    real_curves: Vec<(plan::Sector, Vec<f64>)>,
    real_cells: Vec<RealCell>,
    timings: Vec<(Stage, Option<stages::StageCost>)>,
}

/// Sorts the finished stages' outputs by kind; fails naming every stage
/// that is not finished (with `--collect`).
fn collect(all: &[Stage], finished: Vec<Result<stages::FinishedStage>>, out: &Path) -> Result<Collected> {
    let mut c = Collected::default();
    let mut missing = Vec::new();
    for (stage, finished) in all.iter().zip(finished) {
        let finished = match finished {
            Ok(f) => f,
            Err(e) if e.is::<stages::UnfinishedStage>() => {
                missing.push(stage.name());
                continue;
            }
            Err(e) => return Err(e),
        };
        c.timings.push((*stage, finished.cost));
        match (finished.output, *stage) {
            (StageOutput::Scores(scores), Stage::Train(condition, framework)) => {
                c.curves.push(Curve { condition, framework, scores })
            }
            (StageOutput::Test(result), Stage::Test(condition, tested, detection, guard)) => {
                c.cells.push(Cell { condition, tested, detection, guard, result })
            }
            (StageOutput::Scores(scores), Stage::TrainReal(sector)) => c.real_curves.push((sector, scores)),
            (StageOutput::Real(result), Stage::TestReal(sector, tested)) => {
                c.real_cells.push(RealCell { sector, tested, result })
            }
            _ => unreachable!("a stage gives the output of its kind"),
        }
    }
    if !missing.is_empty() {
        bail!(
            "{} of {} stages are not finished in {}: {} (run each with --stage NAME)",
            missing.len(),
            all.len(),
            out.display(),
            missing.join(", ")
        );
    }
    Ok(c)
}

/// `report.md` with its figures, then the data files ([`data`]).
fn write_report(out: &Path, results: &Results<'_>) -> Result<()> {
    let mut md = report::markdown(results);
    let stems = figures::draw(&out.join("figures"), results)?;
    let _ = writeln!(md, "\n## Figures\n");
    for stem in &stems {
        let _ = writeln!(md, "![{stem}](figures/{stem}.png)");
    }
    let _ = writeln!(md, "\nTraining logs (one CSV row per episode): `runs/*/episodes.csv`; best weights and which episode they are from: `runs/*/best.safetensors`, `runs/*/best.json`; per-stage results: `stages/*.json`; everything: `summary.json`.");
    write::atomic(&out.join("report.md"), md.as_bytes())?;
    data::write(out, results)?;
    println!("report: {}", out.join("report.md").display());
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

/// The decision latency at case D's peak ([`eval::latency`]) of the trained
/// MAASA models (of case D when trained, else of the first condition).
fn realtime(stages: &Stages<'_>, conditions: &[Condition]) -> Result<Option<eval::latency::Latency>> {
    let c = conditions.iter().find(|c| c.case == Case::D).or(conditions.first()).copied();
    let Some(c) = c else { return Ok(None) };
    let file = crate::policies::weights_file(&stages.run_dir(&c, Framework::Maasa));
    let mut policies: Vec<Box<dyn Policy>> =
        LearnedPolicy::load_all(&file)?.into_iter().map(|p| Box::new(p) as Box<dyn Policy>).collect();
    Ok(Some(eval::latency::at_peak(&scenarios::Scenario::builtin("d")?, &mut policies, TEST_SEED_BASE)?))
}
