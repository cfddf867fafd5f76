//! Every training run's curve and test, and plain PPO against kickstarted
//! runs.

use super::cells::test_cell;
use super::records::{get, Baselines, Run};
use anyhow::Result;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Training episodes per block of the learning table's curve column.
pub(super) const BLOCK: usize = 100;

/// Every training run: its training score a block, its best window, its test.
pub(super) fn runs_table(runs: &[Run]) -> Result<String> {
    let mut md = String::from(
        "| run | training score per 100 episodes | best 150-ep. rolling mean (episode) | test: score, aircraft lost, delay s |\n\
         |---|---|---|---|\n",
    );
    for run in runs {
        let blocks: Vec<String> = run
            .scores
            .chunks(BLOCK)
            .map(|b| format!("{:.1}", b.iter().sum::<f64>() / b.len() as f64))
            .collect();
        let test = run.test.as_ref().map_or(Ok("—".to_string()), test_cell)?;
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} ({}) | {test} |",
            run.name,
            blocks.join(" "),
            run.best.num("/rolling_mean")?,
            run.best.count("/episode")? + 1
        );
    }
    Ok(md)
}

/// Plain PPO against kickstarted runs, on the sectors with a kickstarted run.
pub(super) fn kickstart_table(runs: &[Run], b: &Baselines<'_>) -> Result<String> {
    let ((base, base_dir), (warn, warn_dir), (plan, plan_dir)) = (b.base, b.warn, b.plan);
    let mut md = String::from(
        "| sector | rule | MVP | planner | plain PPO, test (seed) | kickstarted, test: score, lost, delay s (run) |\n\
         |---|---|---|---|---|---|\n",
    );
    let mut by_sector: BTreeMap<&str, (Vec<&Run>, Vec<&Run>)> = BTreeMap::new();
    for run in runs.iter().filter(|r| r.test.is_some()) {
        let entry = by_sector.entry(run.sector.as_str()).or_default();
        if run.kickstarted {
            entry.1.push(run);
        } else if run.intruders == "reachable" {
            entry.0.push(run);
        }
    }
    for (s, (plain, kicked)) in by_sector.iter().filter(|(_, (_, k))| !k.is_empty()) {
        let tested =
            |r: &Run| -> Result<f64> { r.test.as_ref().map_or(Ok(f64::NAN), |t| t.num("/mean_score")) };
        let plain = plain
            .iter()
            .map(|r| Ok(format!("{:.2} (s{})", tested(r)?, r.seed)))
            .collect::<Result<Vec<_>>>()?;
        let kicked = kicked
            .iter()
            .map(|r| Ok(format!("{} ({})", test_cell(r.test.as_ref().expect("tested runs only"))?, r.name)))
            .collect::<Result<Vec<_>>>()?;
        let _ = writeln!(
            md,
            "| {s} | {:.2} | {:.2} | {:.2} | {} | {} |",
            get(base, base_dir, &format!("{s}-rule"))?.num("/mean_score")?,
            get(warn, warn_dir, &format!("{s}-mvp-reachable"))?.num("/mean_score")?,
            get(plan, plan_dir, &format!("{s}-planner"))?.num("/mean_score")?,
            if plain.is_empty() { "—".to_string() } else { plain.join(", ") },
            kicked.join("; ")
        );
    }
    Ok(md)
}
