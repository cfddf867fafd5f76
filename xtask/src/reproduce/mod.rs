//! `cargo xtask reproduce`: the paper's experiments end to end — training,
//! test episodes, tables beside the paper's numbers, figures — resumable
//! stage by stage.
//!
//! - [`plan`]: profiles, budgets, conditions, what each stage trains or tests;
//! - [`stages`]: running a stage once and caching its result;
//! - [`report`] and [`figures`]: the markdown report and its figures,
//!   [`files`] the files they are written to;
//! - [`paper`]: the paper's numbers, as data.

mod figures;
mod files;
mod paper;
mod plan;
mod report;
mod stages;

/// The one recipe the real-airspace study trains every sector with.
pub use plan::real_recipe;

use crate::progress::Progress;
use anyhow::Result;
use clap::Args;
use plan::{Budget, Profile};
use report::Results;
use stages::Stages;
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

/// The run, in named steps: plan the stages, run them (or one, or list
/// them), collect their outputs, measure the latency, write the report.
pub fn run(args: ReproduceArgs) -> Result<()> {
    let started = Instant::now();
    let budget = Budget { precision: args.precision.value, ..Budget::of(args.profile) };
    let all = plan::stages(&budget);
    if args.list_stages {
        return plan::list(&all, &budget, args.json);
    }
    let chosen = plan::chosen_stage((args.stage.as_deref(), args.stage_index), args.profile, &all)?;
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
    let finished = stages::run_waves(&stages, &all, jobs)?;
    let collected = report::collect(&all, finished, &args.out)?;
    stages.progress.finish();
    let realtime = stages::realtime(&stages, &plan::conditions(&budget))?;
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
    files::write_report(&args.out, &results)
}
