//! `cargo xtask safety`: a policy's losses of separation per flight hour
//! with exact upper bounds (`eval::safety`), under exact detection and the
//! paper's check, its conflicts per flight hour and the domino effect of its
//! resolutions (against Hold on the same episodes), closest approaches and
//! delay. Flies test episodes in parts of `--part` episodes until
//! `--flight-hours`; each part is kept in `OUT/parts/`, so a killed run
//! continues where it stopped, on the same episodes.

use anyhow::{bail, Context, Result};
use clap::Args;
use eval::safety::{domino_effect, Safety};
use eval::{evaluate_range, EpisodeMetrics};
use scenarios::Scenario;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args)]
pub struct SafetyArgs {
    #[command(flatten)]
    precision: crate::precision::Flag,
    /// A built-in name (a, b, c, d) or a sector file.
    #[arg(long)]
    scenario: String,
    #[arg(long, help = crate::policies::POLICY_HELP)]
    policy: String,
    /// Fly the policy under this shield (`FALLBACK[:RULE[:HOLD]]`, as `eval --shield`).
    #[arg(long)]
    shield: Option<String>,
    /// What an agent sees; a run folder's own by default.
    #[command(flatten)]
    sight: crate::sight::SightFlags,
    /// Number of reward functions.
    #[arg(long, default_value_t = 3)]
    models: usize,
    /// Fly until the exact-detection runs total this many flight hours.
    #[arg(long, default_value_t = 1_000.0)]
    flight_hours: f64,
    /// Test episodes per part (each part is kept, so a rerun continues).
    #[arg(long, default_value_t = 100)]
    part: u64,
    /// Base seed of the test episodes (those of `eval` by default).
    #[arg(long, default_value_t = eval::TEST_SEED_BASE)]
    seed: u64,
    /// Output folder: report.md, report.json, the figure, parts/.
    #[arg(long, default_value = "out/safety")]
    out: PathBuf,
}

/// What a run's parts depend on: a rerun with other settings is refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Settings {
    scenario: String,
    policy: String,
    shield: Option<String>,
    models: usize,
    intruders: String,
    part: u64,
    seed: u64,
}

/// One part: the same episodes flown three ways.
#[derive(Serialize, Deserialize)]
struct Part {
    /// The policy, exact detection.
    exact: Vec<EpisodeMetrics>,
    /// The policy, the paper's check (`intruders-at-steps`).
    paper: Vec<EpisodeMetrics>,
    /// Hold (no resolution), exact detection: the domino effect's baseline.
    hold: Vec<EpisodeMetrics>,
}

#[derive(Serialize)]
struct Report<'a> {
    settings: &'a Settings,
    exact: Safety,
    paper_check: Safety,
    hold: Safety,
    /// Conflicts with the policy's resolutions over those of Hold, minus 1.
    domino_effect: Option<f64>,
    /// Under a shield: the share of decisions it overrode.
    override_rate: Option<f64>,
    /// (flight hours, LOS per flight hour, its upper bound) after each part, exact detection.
    progress: Vec<(f64, f64, f64)>,
}

pub fn run(args: SafetyArgs) -> Result<()> {
    if !(args.flight_hours.is_finite() && args.flight_hours > 0.0) {
        bail!("--flight-hours must be a positive number, got {}", args.flight_hours);
    }
    if args.part == 0 || args.part > 1_000_000 {
        bail!("--part must be 1 to 1000000 episodes, got {}", args.part);
    }
    let scenario = Scenario::load(&args.scenario)?;
    let choice = crate::policies::Choice {
        policy: &args.policy,
        shield: args.shield.as_deref(),
        models: args.models,
        greedy: false,
        precision: args.precision.value,
    };
    let crate::policies::Flight { make, env: config } = choice.flight(&scenario, &args.sight)?;
    // The same episodes without resolutions, for the domino effect.
    let hold: crate::policies::Factory = Box::new(|_| Box::new(agents::HoldPolicy));
    let settings = Settings {
        scenario: scenario.name.clone(),
        policy: args.policy.clone(),
        shield: args.shield.clone(),
        models: args.models,
        intruders: config.intruders.name().to_owned(),
        part: args.part,
        seed: args.seed,
    };
    // The lock first, so that two runs racing on a new folder cannot both
    // write their settings.
    let _lock = crate::write::lock_folder(&args.out, ".lock", "another safety run")?;
    let settings_file = args.out.join("settings.json");
    match std::fs::read_to_string(&settings_file) {
        Ok(text) => {
            let then: Settings = serde_json::from_str(&text)
                .with_context(|| format!("{} is not a safety run's settings", settings_file.display()))?;
            let differ = crate::settings::differences(&serde_json::to_value(&then)?, &settings, &[])?;
            if !differ.is_empty() {
                bail!(
                    "{} holds a run with other settings ({}): give another --out",
                    args.out.display(),
                    differ.join("; ")
                );
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            crate::write::atomic(&settings_file, serde_json::to_string_pretty(&settings)?.as_bytes())?
        }
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", settings_file.display())),
    }

    let mut paper_scenario = scenario.clone();
    paper_scenario.sim.los_detection = airspace::LosDetection::IntrudersAtSteps;
    let mut exact_scenario = scenario;
    exact_scenario.sim.los_detection = airspace::LosDetection::Exact;
    let (mut exact, mut paper, mut held) = (Vec::new(), Vec::new(), Vec::new());
    let mut progress = Vec::new();
    for k in 0.. {
        let hours: f64 = exact.iter().map(|e: &EpisodeMetrics| e.flight_hours).sum();
        if hours >= args.flight_hours {
            break;
        }
        let file = args.out.join("parts").join(format!("part-{k}.json"));
        let part = match std::fs::read_to_string(&file) {
            Ok(text) => serde_json::from_str::<Part>(&text)
                .with_context(|| format!("corrupt part {}: delete it to fly it again", file.display()))?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let range = k * args.part..(k + 1) * args.part;
                let fly = |s: &Scenario, m: &crate::policies::Factory| {
                    evaluate_range(s, &config, &**m, range.clone(), args.seed).episodes
                };
                let part = Part {
                    exact: fly(&exact_scenario, &make),
                    paper: fly(&paper_scenario, &make),
                    hold: fly(&exact_scenario, &hold),
                };
                crate::write::atomic(&file, serde_json::to_string(&part)?.as_bytes())?;
                part
            }
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", file.display())),
        };
        exact.extend(part.exact);
        paper.extend(part.paper);
        held.extend(part.hold);
        let s = Safety::of(&exact);
        progress.push((s.flight_hours, s.los.per_flight_hour, s.los.upper_bound));
        println!(
            "part {k}: {:.0} flight hours, {} LOS, bound {:.2e} per flight hour",
            s.flight_hours, s.los.events, s.los.upper_bound
        );
    }
    let (exact_safety, hold_safety) = (Safety::of(&exact), Safety::of(&held));
    let shield = exact.iter().filter_map(|e| e.shield).reduce(|a, b| (a.0 + b.0, a.1 + b.1));
    let report = Report {
        settings: &settings,
        domino_effect: domino_effect(exact_safety.conflicts.events, hold_safety.conflicts.events),
        exact: exact_safety,
        paper_check: Safety::of(&paper),
        hold: hold_safety,
        override_rate: shield.map(|(decisions, overrides)| overrides as f64 / decisions.max(1) as f64),
        progress,
    };
    crate::write::atomic(&args.out.join("report.json"), serde_json::to_string_pretty(&report)?.as_bytes())?;
    crate::write::atomic(&args.out.join("report.md"), markdown(&report).as_bytes())?;
    let points: Vec<(f64, f64)> = report.progress.iter().map(|&(h, _, bound)| (h, bound)).collect();
    let series = [eval::plots::Series { name: "LOS per flight hour, 95 % upper bound", points }];
    let title = format!("{} on {}: LOS rate bound, exact detection", settings.policy, settings.scenario);
    crate::write::figure(
        &args.out.join("los-bound"),
        &eval::plots::line_chart(&title, "flight hours", "LOS per flight hour", &series)?,
    )?;
    print!("{}", markdown(&report));
    println!("report: {}", args.out.join("report.md").display());
    Ok(())
}

fn markdown(r: &Report<'_>) -> String {
    let s = r.settings;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Safety of {}{} on {}\n\n{} test episodes (seeds from {:#x}, as `eval`), intruder rule `{}`, {:.0} flight hours. \
         Rates are per flight hour; bounds are exact one-sided {} % upper bounds of a Poisson rate, and of a share for the conflicts ending in a loss (Clopper–Pearson; one minus the share is the intrusion prevention rate; `eval::safety`). \
         Conflicts: pairs predicted within the separation within {:.0} s on straight lines.\n",
        s.policy,
        s.shield.as_ref().map_or(String::new(), |x| format!(" under the shield {x}")),
        s.scenario,
        r.exact.episodes,
        s.seed,
        s.intruders,
        r.exact.flight_hours,
        eval::safety::CONFIDENCE * 100.0,
        eval::CONFLICT_LOOK_AHEAD_S
    );
    let _ = writeln!(md, "| flown | flight hours | LOS (pairs) | LOS per flight hour | upper bound | aircraft lost per flight hour | upper bound | conflicts per flight hour | conflicts ending in a LOS: of all, share, upper bound | LOS never predicted | closest approach min / 1 % / 5 % / median, nmi | delay, s |\n|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, x) in
        [("exact detection", &r.exact), ("the paper's check", &r.paper_check), ("Hold, exact", &r.hold)]
    {
        let c = x.closest_approach_nmi;
        let _ = writeln!(
            md,
            "| {name} | {:.0} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} / {:.2} / {:.2} / {:.2} | {:.0} |",
            x.flight_hours,
            x.los.events,
            rate(x.los.per_flight_hour),
            rate(x.los.upper_bound),
            rate(x.aircraft_lost.per_flight_hour),
            rate(x.aircraft_lost.upper_bound),
            rate(x.conflicts.per_flight_hour),
            x.conflicts_lost.map_or("—".into(), |c| format!(
                "{} of {}, {}, {}",
                c.events,
                c.trials,
                rate(c.share),
                rate(c.upper_bound)
            )),
            x.unpredicted_los.map_or("—".into(), |n| n.to_string()),
            c[0],
            c[1],
            c[2],
            c[3],
            x.mean_delay_s
        );
    }
    let _ = writeln!(
        md,
        "\nDomino effect parameter (conflicts with the policy's resolutions over Hold's on the same episodes, minus 1): {}.",
        r.domino_effect.map_or("— (Hold had no conflict)".into(), |d| format!("{d:+.3}"))
    );
    if let Some(rate) = r.override_rate {
        let _ = writeln!(md, "\nThe shield overrode {:.3} % of decisions.", 100.0 * rate);
    }
    md
}

/// A rate per flight hour in three significant figures: `0`, `0.0123` or `1.23e-5`.
fn rate(x: f64) -> String {
    match x {
        0.0 => "0".into(),
        x if x.abs() >= 1e-3 => format!("{x:.4}"),
        x => format!("{x:.2e}"),
    }
}
