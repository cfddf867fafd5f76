//! `cargo xtask eval`: test episodes of a policy on a scenario.

use airspace::LosDetection;
use anyhow::{Context, Result};
use clap::Args;
use scenarios::Scenario;
use serde::Serialize;

#[derive(Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub precision: crate::precision::Flag,
    /// A built-in name (a, b, c, d) or a sector file.
    #[arg(long)]
    scenario: String,
    #[arg(long, help = crate::policies::POLICY_HELP)]
    policy: String,
    /// Which losses of separation count: exact (ours) or intruders-at-steps
    /// (the paper's check), instead of the sector file's.
    #[arg(long)]
    los_detection: Option<String>,
    /// What an agent sees; a learned policy should be tested as it was trained.
    #[command(flatten)]
    sight: crate::sight::SightFlags,
    /// A learned policy takes its most likely advisory instead of sampling one.
    #[arg(long)]
    greedy: bool,
    /// Fly the policy under a runtime-assurance shield, `FALLBACK[:RULE[:HOLD]]`:
    /// the fallback a non-learned controller as --policy names one (mvp, rule-shared, shielded-rule-shared, ...); where a loss of separation is
    /// predicted under the proposed advisory, the fallback's is flown if the
    /// rule agrees: later-loss (the default: where the fallback's advisory
    /// is predicted to keep separation or to lose it later), fallback-safe
    /// (only where it keeps it) or always; HOLD: seconds an overridden
    /// aircraft keeps flying the fallback (default 0).
    #[arg(long)]
    shield: Option<String>,
    /// Number of reward functions (R1..Rm of Table III).
    #[arg(long, default_value_t = 3)]
    models: usize,
    /// Test episodes.
    #[arg(long, default_value_t = 200)]
    episodes: usize,
    /// Base seed of the test episodes.
    #[arg(long, default_value_t = eval::TEST_SEED_BASE)]
    seed: u64,
    /// Machine-readable output.
    #[arg(long)]
    json: bool,
    /// Also write the first N test episodes' records (JSON, replayable with
    /// `cargo xtask replay --record`) into this folder.
    #[arg(long, value_name = "DIR")]
    save_records: Option<std::path::PathBuf>,
    /// How many records --save-records writes.
    #[arg(long, default_value_t = 1)]
    records: usize,
}

pub fn run(args: EvalArgs) -> Result<()> {
    if !(1..=eval::MAX_TEST_EPISODES).contains(&args.episodes) {
        anyhow::bail!("--episodes must be 1 to {}, got {}", eval::MAX_TEST_EPISODES, args.episodes);
    }
    let mut scenario = Scenario::load(&args.scenario)?;
    if let Some(d) = &args.los_detection {
        scenario.sim.los_detection = d.parse::<LosDetection>().ok().with_context(|| {
            format!("unknown --los-detection `{d}`: expected exact or intruders-at-steps")
        })?;
    }
    // The planner alone is summed up from its plans (with the arrivals it
    // left unresolved); under a shield it flies as any policy.
    if args.policy == "planner" && args.shield.is_none() {
        return planner(&args, &scenario);
    }
    let choice = crate::policies::Choice {
        policy: &args.policy,
        shield: args.shield.as_deref(),
        models: args.models,
        greedy: args.greedy,
        precision: args.precision.value,
    };
    let crate::policies::Flight { make, env: config } = choice.flight(&scenario, &args.sight)?;
    let e = eval::evaluate(&scenario, &config, &*make, args.episodes, args.seed);
    if let Some(dir) = &args.save_records {
        // Episodes are deterministic in their seed: replaying them gives the evaluated episodes.
        let mut env = agents::Env::new(scenario.clone(), config.clone())?;
        let mut policies: Vec<_> = (0..args.models).map(&make).collect();
        for i in 0..args.records.min(args.episodes) as u64 {
            let seed = agents::episode_seed(args.seed, i);
            let record = agents::record_episode(&mut env, &mut policies, seed);
            let path = dir.join(format!("episode-{i}-seed-{seed}.json"));
            crate::write::atomic(&path, serde_json::to_string(&record)?.as_bytes())?;
        }
    }
    let weights = (!crate::policies::is_controller(&args.policy)
        && std::path::Path::new(&args.policy).exists())
    .then(|| crate::policies::weights_file(std::path::Path::new(&args.policy)).display().to_string());
    let out = eval::Summary::of(&e, &scenario, (&args.policy, args.shield.as_deref()), weights, &config);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        if let Some(w) = &out.weights {
            println!("weights: {w}");
        }
        println!(
            "{} on {} over {} episodes: score {:.2} ± {:.2} (median {}); LOS ({}): {} aircraft lost, {} pairs; \
             closest approach {:.2} nmi (mean of episode minima {:.2}); {:.0} advisories, delay {:.0} s",
            out.policy, out.scenario, out.episodes, out.mean_score, out.std_score, out.median_score,
            out.los_detection, out.aircraft_lost, out.los_pairs, out.min_separation_nmi,
            out.mean_episode_min_separation_nmi, out.mean_advisories, out.mean_delay_s
        );
        let w = out.warnings;
        println!(
            "warning ({} rule): of {} LOS pairs, {} between aircraft both airborne ≥ 3 min; {} of those seen < 3 min before",
            out.intruders, w.losses, w.airborne_long, w.late
        );
        if let Some(rate) = out.override_rate {
            println!("shield: {:.3} % of decisions overridden", 100.0 * rate);
        }
    }
    Ok(())
}

/// The planner over the test episodes (the same seeds as any policy's).
#[derive(Serialize)]
struct PlannerOutput<'a> {
    scenario: &'a str,
    policy: &'static str,
    episodes: usize,
    mean_score: f64,
    std_score: f64,
    median_score: f64,
    los_detection: &'static str,
    aircraft_lost: usize,
    /// Arrivals for which the planner found no single target speed adding no loss.
    unresolved: usize,
    mean_delay_s: f64,
}

/// The planner's plans of `episodes` test episodes from `seed`, summed up.
pub struct PlannerTest {
    pub score: eval::Stats,
    pub aircraft_lost: usize,
    pub unresolved: usize,
    /// Over the episodes with an aircraft at its goal.
    pub delay_s: eval::Stats,
}

pub fn planner_test(scenario: &Scenario, episodes: usize, seed: u64) -> PlannerTest {
    use rayon::prelude::*;
    let plans: Vec<agents::planner::Plan> = (0..episodes as u64)
        .into_par_iter()
        .map(|i| agents::planner::plan_episode(scenario, agents::episode_seed(seed, i)))
        .collect();
    PlannerTest {
        score: eval::Stats::of(plans.iter().map(|p| p.score as f64)),
        aircraft_lost: plans.iter().map(|p| p.lost).sum(),
        unresolved: plans.iter().map(|p| p.unresolved).sum(),
        delay_s: eval::Stats::of(plans.iter().map(|p| p.mean_delay_s).filter(|d| d.is_finite())),
    }
}

fn planner(args: &EvalArgs, scenario: &Scenario) -> Result<()> {
    let t = planner_test(scenario, args.episodes, args.seed);
    let out = PlannerOutput {
        scenario: &scenario.name,
        policy: "planner",
        episodes: args.episodes,
        mean_score: t.score.mean,
        std_score: t.score.std,
        median_score: t.score.median,
        los_detection: scenario.sim.los_detection.name(),
        aircraft_lost: t.aircraft_lost,
        unresolved: t.unresolved,
        mean_delay_s: t.delay_s.mean,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "planner on {} over {} episodes: score {:.2} ± {:.2} (median {}); LOS ({}): {} aircraft lost; \
             {} arrivals unresolved; delay {:.0} s",
            out.scenario,
            out.episodes,
            out.mean_score,
            out.std_score,
            out.median_score,
            out.los_detection,
            out.aircraft_lost,
            out.unresolved,
            out.mean_delay_s
        );
    }
    Ok(())
}
