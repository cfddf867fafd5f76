//! `cargo xtask stress`: where each policy breaks down as traffic densifies
//! ([`eval::stress`]: the levels and each row's figures). Every policy is
//! tested on the same episode seeds at every level (and, with `--shield`,
//! also under the shield); written as `stress-<sector>.csv`, `.md` and three
//! figures: aircraft reached, aircraft lost, and the density frontier (the
//! LOS rate's 95 % upper bound per flight hour, log scale).

use anyhow::{bail, Context, Result};
use clap::Args;
use eval::plots::{line_chart, Series};
use eval::stress::{Level, StressRow};
use scenarios::Scenario;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args)]
pub struct StressArgs {
    /// A built-in name (a, b, c, d) or a sector file.
    #[arg(long, default_value = "c")]
    scenario: String,
    /// Policies, comma-separated, each as `eval --policy` names one.
    #[arg(long, value_delimiter = ',', default_value = "random,hold,rule,mvp")]
    policy: Vec<String>,
    /// Also test each policy under this shield (`FALLBACK[:RULE[:HOLD]]`, as `eval --shield`).
    #[arg(long)]
    shield: Option<String>,
    /// Densities, comma-separated, each `MIN-MAXxAIRCRAFT` (inter-arrival window in minutes, aircraft per episode).
    #[arg(long, default_value = eval::stress::DEFAULT_LEVELS)]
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

pub fn run(args: StressArgs) -> Result<()> {
    let base = Scenario::load(&args.scenario)?;
    let levels = eval::stress::levels(&args.levels).context("--levels")?;
    if !(1..=eval::MAX_TEST_EPISODES).contains(&args.episodes) {
        bail!("--episodes must be 1 to {}, got {}", eval::MAX_TEST_EPISODES, args.episodes);
    }
    let mut names: Vec<(String, Option<&str>)> = args.policy.iter().map(|p| (p.clone(), None)).collect();
    if let Some(s) = &args.shield {
        names.extend(args.policy.iter().map(|p| (p.clone(), Some(s.as_str()))));
    }
    let mut rows = Vec::new();
    for level in &levels {
        let scenario = level.apply(&base).with_context(|| format!("--levels {}", level.label()))?;
        for (name, shield) in &names {
            let choice = crate::policies::Choice {
                policy: name,
                shield: *shield,
                models: args.models,
                greedy: false,
                precision: args.precision.value,
            };
            // A run folder is stressed with the sight it was trained with.
            let flight = choice.flight(&scenario, &crate::sight::SightFlags::default())?;
            let e = eval::evaluate(&scenario, &flight.env, &*flight.make, args.episodes, args.seed);
            let policy = match shield {
                Some(s) => format!("{name} + shield({s})"),
                None => name.clone(),
            };
            println!(
                "{}: {policy}: score {:.2}, {} aircraft lost (intruders {}, {} slots)",
                level.label(),
                e.score.mean,
                e.aircraft_lost,
                flight.env.intruders.name(),
                flight.env.max_intruders
            );
            rows.push(StressRow::of(policy, level, &e));
        }
    }
    write(&args, &base, &levels, &rows)
}

fn write(args: &StressArgs, base: &Scenario, levels: &[Level], rows: &[StressRow]) -> Result<()> {
    let stem = args.out.join(format!("stress-{}", base.name.to_lowercase()));
    let mut csv = csv::Writer::from_writer(Vec::new());
    rows.iter().try_for_each(|r| csv.serialize(r))?;
    crate::write::atomic(&stem.with_extension("csv"), &csv.into_inner()?)?;

    let mut md = format!(
        "# Stress on {}\n\n{} test episodes per policy and level (seed base {:#x}), exact LOS detection; \
         reached = aircraft at their exit without a LOS, % of those flown; LOS per flight hour (pairs) ≤ its exact \
         95 % upper bound.\n\n| policy |",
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
            _ = write!(
                md,
                " {:.1}% reached, {:.2} lost/100, {:.2e} ≤ {:.2e} LOS/FH",
                r.reached_pct, r.lost_per_100, r.los_per_flight_hour, r.los_bound_per_flight_hour
            );
            if let Some(o) = r.override_pct {
                _ = write!(md, ", {o:.1}% overridden");
            }
            md.push_str(" |");
        }
    }
    md.push('\n');
    crate::write::atomic(&stem.with_extension("md"), md.as_bytes())?;

    // x: the level's index (its window and aircraft are in the axis label and the table).
    let series = |f: &dyn Fn(&StressRow) -> f64| -> Vec<(String, Vec<(f64, f64)>)> {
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
        (
            "reached",
            "aircraft reached, % of flown",
            &(|r: &StressRow| r.reached_pct) as &dyn Fn(&StressRow) -> f64,
        ),
        ("lost", "aircraft lost to LOS per 100 flown", &|r: &StressRow| r.lost_per_100),
        // Bounds span decades from the paper's density to four times it.
        ("los-bound", "log10 of LOS per flight hour, 95 % upper bound", &|r: &StressRow| {
            r.los_bound_per_flight_hour.log10()
        }),
    ] {
        let data = series(f);
        let s: Vec<Series<'_>> = data.iter().map(|(n, p)| Series { name: n, points: p.clone() }).collect();
        let path = PathBuf::from(format!("{}-{suffix}", stem.display()));
        crate::write::figure(&path, &line_chart(&format!("Stress on {}", base.name), &x_label, y, &s)?)?;
    }
    println!("wrote {}.{{csv,md}} and its figures", stem.display());
    Ok(())
}
