//! The report's files: `report.md` with its figures, and its data files
//! `summary.json` (the budget, every stage's cost and machine, convergence,
//! every test cell) and `tests.csv` (one row a test cell).

use super::figures;
use super::plan::{Budget, Guard};
use super::report::{self, Results};
use super::stages;
use crate::write;
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// `report.md` with its figures, then the data files.
pub fn write_report(out: &Path, results: &Results<'_>) -> Result<()> {
    let mut md = report::markdown(results);
    let stems = figures::draw(&out.join("figures"), results)?;
    let _ = writeln!(md, "\n## Figures\n");
    for stem in &stems {
        let _ = writeln!(md, "![{stem}](figures/{stem}.png)");
    }
    let _ = writeln!(md, "\nTraining logs (one CSV row per episode): `runs/*/episodes.csv`; best weights and which episode they are from: `runs/*/best.safetensors`, `runs/*/best.json`; per-stage results: `stages/*.json`; everything: `summary.json`.");
    write::atomic(&out.join("report.md"), md.as_bytes())?;
    write_data(out, results)?;
    println!("report: {}", out.join("report.md").display());
    Ok(())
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

/// Writes `summary.json` and `tests.csv` into `out`.
fn write_data(out: &Path, r: &Results<'_>) -> Result<()> {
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
        realtime_ms_per_step: r.realtime.map(|l| (l.aircraft, l.ms_per_step, l.ms_per_aircraft())),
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
