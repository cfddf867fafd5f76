//! `cargo xtask stress`: where each policy breaks down as traffic densifies.
//!
//! One sector, several levels of density — the inter-arrival window on each
//! route and the aircraft per episode — from the paper's (3–6 min, 50
//! aircraft) to 1–2 min and 200. Every policy is tested on the same episode
//! seeds at every level (and, with `--shield`, also under the shield). A
//! level's figures: the share of aircraft that reach their exit without a
//! loss of separation (the paper's score over the aircraft flown), aircraft
//! lost per 100 flown, and for shielded policies the share of decisions
//! overridden. Written as `stress-<sector>.csv`, `.md` and two figures.

use anyhow::{bail, Context, Result};
use clap::Args;
use eval::plots::{line_chart, Series};
use scenarios::Scenario;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The default densities: (inter-arrival window in minutes, aircraft per episode).
const LEVELS: &str = "3-6x50,2-5x75,2-4x100,1.5-3x150,1-2x200";

#[derive(Args)]
pub struct StressArgs {
    /// A built-in name (a, b, c, d) or a sector file.
    #[arg(long, default_value = "c")]
    scenario: String,
    /// Policies, comma-separated: random, hold, rule, mvp, or a training run folder.
    #[arg(long, value_delimiter = ',', default_value = "random,hold,rule,mvp")]
    policy: Vec<String>,
    /// Also test each policy under this shield (`FALLBACK[:RULE]`, as `eval --shield`).
    #[arg(long)]
    shield: Option<String>,
    /// Densities, comma-separated, each `MIN-MAXxAIRCRAFT` (inter-arrival window in minutes, aircraft per episode).
    #[arg(long, default_value = LEVELS)]
    levels: String,
    /// Test episodes per policy and level.
    #[arg(long, default_value_t = 20)]
    episodes: usize,
    /// Reward functions (models) the aircraft are spread over.
    #[arg(long, default_value_t = 3)]
    models: usize,
    /// Seed base of the test episodes.
    #[arg(long, default_value_t = eval::TEST_SEED_BASE)]
    seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/stress")]
    out: PathBuf,
    #[command(flatten)]
    precision: crate::precision::Flag,
}

/// One density.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Level {
    interarrival_min: f64,
    interarrival_max: f64,
    aircraft: usize,
}

impl Level {
    fn label(&self) -> String {
        format!("{}–{} min, {} aircraft", self.interarrival_min, self.interarrival_max, self.aircraft)
    }
}

/// `MIN-MAXxAIRCRAFT,…`.
fn levels(text: &str) -> Result<Vec<Level>> {
    text.split(',')
        .map(|l| {
            let bad = || format!("--levels: `{l}` is not MIN-MAXxAIRCRAFT (e.g. 1-2x200)");
            let (window, aircraft) = l.trim().split_once('x').with_context(bad)?;
            let (lo, hi) = window.split_once('-').with_context(bad)?;
            let (lo, hi): (f64, f64) = (lo.parse().with_context(bad)?, hi.parse().with_context(bad)?);
            let aircraft: usize = aircraft.parse().with_context(bad)?;
            if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi && (1..=10_000).contains(&aircraft))
            {
                bail!("--levels: `{l}` needs 0 < MIN <= MAX and 1 to 10,000 aircraft");
            }
            Ok(Level { interarrival_min: lo, interarrival_max: hi, aircraft })
        })
        .collect()
}

#[derive(Serialize)]
struct Row {
    policy: String,
    interarrival_min: f64,
    interarrival_max: f64,
    aircraft: usize,
    episodes: usize,
    /// Percent of the aircraft flown that reached their exit without a LOS.
    reached_pct: f64,
    /// Aircraft lost to LOS per 100 flown.
    lost_per_100: f64,
    /// Percent of decisions overridden, for a shielded policy.
    override_pct: Option<f64>,
}

pub fn run(args: StressArgs) -> Result<()> {
    let base = Scenario::load(&args.scenario)?;
    let levels = levels(&args.levels)?;
    if !(1..=eval::MAX_TEST_EPISODES).contains(&args.episodes) {
        bail!("--episodes must be 1 to {}, got {}", eval::MAX_TEST_EPISODES, args.episodes);
    }
    let config = agents::EnvConfig {
        reward_functions: crate::policies::reward_functions(args.models)?,
        ..Default::default()
    };
    let mut names: Vec<(String, Option<&str>)> = args.policy.iter().map(|p| (p.clone(), None)).collect();
    if let Some(s) = &args.shield {
        names.extend(args.policy.iter().map(|p| (p.clone(), Some(s.as_str()))));
    }
    let mut rows = Vec::new();
    for level in &levels {
        let mut scenario = base.clone();
        scenario.traffic.interarrival_min = level.interarrival_min * 60.0;
        scenario.traffic.interarrival_max = level.interarrival_max * 60.0;
        scenario.traffic.aircraft = level.aircraft;
        scenario.traffic.validate().with_context(|| format!("--levels {}", level.label()))?;
        for (name, shield) in &names {
            let make = crate::policies::factory(name, &scenario, args.models, (false, args.precision.value))?;
            let make = match shield {
                Some(s) => crate::policies::shielded(make, s, &scenario)?,
                None => make,
            };
            let e = eval::evaluate(&scenario, &config, &*make, args.episodes, args.seed);
            let flown = (args.episodes * level.aircraft) as f64;
            let policy = match shield {
                Some(s) => format!("{name} + shield({s})"),
                None => name.clone(),
            };
            println!(
                "{}: {policy}: score {:.2}, {} aircraft lost",
                level.label(),
                e.score.mean,
                e.aircraft_lost
            );
            rows.push(Row {
                policy,
                interarrival_min: level.interarrival_min,
                interarrival_max: level.interarrival_max,
                aircraft: level.aircraft,
                episodes: args.episodes,
                reached_pct: 100.0 * e.score.mean * args.episodes as f64 / flown,
                lost_per_100: 100.0 * e.aircraft_lost as f64 / flown,
                override_pct: e.shield.map(|(d, o)| 100.0 * o as f64 / d.max(1) as f64),
            });
        }
    }
    write(&args, &base, &levels, &rows)
}

fn write(args: &StressArgs, base: &Scenario, levels: &[Level], rows: &[Row]) -> Result<()> {
    let stem = args.out.join(format!("stress-{}", base.name.to_lowercase()));
    let mut csv = csv::Writer::from_writer(Vec::new());
    rows.iter().try_for_each(|r| csv.serialize(r))?;
    crate::write::atomic(&stem.with_extension("csv"), &csv.into_inner()?)?;

    let mut md = format!(
        "# Stress on {}\n\n{} test episodes per policy and level (seed base {:#x}), exact LOS detection; \
         reached = aircraft at their exit without a LOS, % of those flown.\n\n| policy |",
        base.name, args.episodes, args.seed
    );
    levels.iter().for_each(|l| _ = write!(md, " {} |", l.label()));
    md.push_str("\n|---|");
    levels.iter().for_each(|_| md.push_str("---|"));
    let mut policies: Vec<&str> = Vec::new();
    for r in rows {
        if !policies.contains(&r.policy.as_str()) {
            policies.push(&r.policy);
        }
    }
    for p in &policies {
        _ = write!(md, "\n| {p} |");
        for r in rows.iter().filter(|r| r.policy == *p) {
            _ = write!(md, " {:.1}% reached, {:.2} lost/100", r.reached_pct, r.lost_per_100);
            if let Some(o) = r.override_pct {
                _ = write!(md, ", {o:.1}% overridden");
            }
            md.push_str(" |");
        }
    }
    md.push('\n');
    crate::write::atomic(&stem.with_extension("md"), md.as_bytes())?;

    // x: the level's index (its window and aircraft are in the axis label and the table).
    let series = |f: &dyn Fn(&Row) -> f64| -> Vec<(String, Vec<(f64, f64)>)> {
        policies
            .iter()
            .map(|p| {
                let pts = rows.iter().filter(|r| r.policy == *p).enumerate().map(|(i, r)| (i as f64, f(r)));
                (p.to_string(), pts.collect())
            })
            .collect()
    };
    let x_label = format!(
        "density level (0 = {}, {} = {})",
        levels[0].label(),
        levels.len() - 1,
        levels[levels.len() - 1].label()
    );
    for (suffix, y, f) in [
        ("reached", "aircraft reached, % of flown", &(|r: &Row| r.reached_pct) as &dyn Fn(&Row) -> f64),
        ("lost", "aircraft lost to LOS per 100 flown", &|r: &Row| r.lost_per_100),
    ] {
        let data = series(f);
        let s: Vec<Series<'_>> = data.iter().map(|(n, p)| Series { name: n, points: p.clone() }).collect();
        let path = PathBuf::from(format!("{}-{suffix}", stem.display()));
        crate::write::figure(&path, &line_chart(&format!("Stress on {}", base.name), &x_label, y, &s)?)?;
    }
    println!("wrote {}.{{csv,md}} and its figures", stem.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_parse_and_refuse_nonsense() {
        let l = levels("3-6x50, 1.5-3x150").unwrap();
        assert_eq!(l[1], Level { interarrival_min: 1.5, interarrival_max: 3.0, aircraft: 150 });
        for bad in ["3-6", "6-3x50", "0-1x5", "1-2x0", "a-bx5", "1-2x99999"] {
            assert!(levels(bad).is_err(), "{bad}");
        }
        assert_eq!(levels(LEVELS).unwrap().len(), 5);
    }
}
