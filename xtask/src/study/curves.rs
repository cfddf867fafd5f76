//! `cargo xtask study RUN...`: the convergence study's scoreboard from
//! training run folders — episodes to reach rolling means of 45, 48, 49.5
//! and 50, the best rolling mean, and the learning curves as a figure.

use anyhow::Result;
use clap::Args;
use eval::curves::{rolling_mean, ROLLING_WINDOW};
use eval::plots::{line_chart, Series};
use std::fmt::Write as _;
use std::path::PathBuf;

/// The rolling means the scoreboard counts episodes to.
const THRESHOLDS: [f64; 4] = [45.0, 48.0, 49.5, 50.0];

#[derive(Args)]
pub struct CurvesArgs {
    /// Training run folders (of `cargo xtask train`).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Where to write the figure (STEM.png and STEM.svg).
    #[arg(long)]
    figure: Option<PathBuf>,
    /// The figure's title.
    #[arg(long, default_value = "training score")]
    title: String,
}

pub fn run(args: CurvesArgs) -> Result<()> {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| run | episodes played | best {ROLLING_WINDOW}-ep. rolling mean (at episode) | to 45 | to 48 | to 49.5 | to 50 |\n|---|---|---|---|---|---|---|"
    );
    let mut curves = Vec::new();
    for dir in &args.runs {
        let scores = crate::train::read_scores(&dir.join(learning::run_folder::LOG))?;
        let mean = rolling_mean(&scores, ROLLING_WINDOW);
        // Full windows only, as the paper's criterion.
        let full = || mean.iter().enumerate().skip(ROLLING_WINDOW - 1);
        let best = full().max_by(|a, b| a.1.total_cmp(b.1));
        let reach = |t: f64| {
            full().find(|(_, &m)| m >= t - 1e-9).map_or("-".to_string(), |(i, _)| (i + 1).to_string())
        };
        let name =
            dir.file_name().map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned());
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} |",
            scores.len(),
            best.map_or("-".into(), |(i, m)| format!("{m:.2} ({})", i + 1)),
            THRESHOLDS.map(reach).join(" | ")
        );
        curves.push((name, mean));
    }
    println!("{md}");
    if let Some(stem) = &args.figure {
        let series: Vec<Series<'_>> = curves
            .iter()
            .map(|(n, m)| Series {
                name: n,
                points: m.iter().enumerate().map(|(i, &v)| (i as f64 + 1.0, v)).collect(),
            })
            .collect();
        let title = format!("{}, {ROLLING_WINDOW}-episode rolling mean", args.title);
        crate::write::figure(stem, &line_chart(&title, "training episode", "score", &series)?)?;
        println!("figure: {}.png, {}.svg", stem.display(), stem.display());
    }
    Ok(())
}
