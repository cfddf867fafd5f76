//! `cargo xtask eval`: test episodes of a policy on a scenario.

use agents::{EnvConfig, HoldPolicy, Policy, RandomPolicy, RewardParams, RulePolicy};
use anyhow::{bail, Result};
use clap::Args;
use scenarios::Scenario;
use serde::Serialize;

#[derive(Args)]
pub struct EvalArgs {
    /// A built-in name (a, b, c, d) or a sector file.
    #[arg(long)]
    scenario: String,
    /// random, hold, rule, or a run folder of `cargo xtask train`.
    #[arg(long)]
    policy: String,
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
}

#[derive(Serialize)]
struct Output<'a> {
    scenario: &'a str,
    policy: &'a str,
    episodes: usize,
    mean_score: f64,
    std_score: f64,
    median_score: f64,
    los_events: usize,
    mean_min_separation_nmi: f64,
    mean_advisories: f64,
    mean_delay_s: f64,
}

pub fn run(args: EvalArgs) -> Result<()> {
    let scenario = Scenario::load(&args.scenario)?;
    if !(1..=5).contains(&args.models) {
        bail!("--models must be 1 to 5 (the reward functions of Table III), got {}", args.models);
    }
    let nominal = scenario.performance.speed_initial;
    let make: Box<dyn Fn(usize) -> Box<dyn Policy> + Sync> = match args.policy.as_str() {
        "random" => Box::new(|_| Box::new(RandomPolicy)),
        "hold" => Box::new(|_| Box::new(HoldPolicy)),
        "rule" => Box::new(move |_| Box::new(RulePolicy::new(nominal))),
        dir if std::path::Path::new(dir).is_dir() => {
            let learned =
                learning::LearnedPolicy::load_all(&std::path::Path::new(dir).join(crate::train::CHECKPOINT))?;
            if learned.len() != args.models {
                bail!("{dir} holds {} models; pass --models {}", learned.len(), learned.len());
            }
            Box::new(move |m| Box::new(learned[m].clone()))
        }
        other => bail!("unknown policy `{other}`: expected random, hold, rule or a training run folder"),
    };
    let config = EnvConfig { models: RewardParams::first(args.models), ..EnvConfig::default() };
    let e = eval::evaluate(&scenario, &config, &*make, args.episodes, args.seed);
    let out = Output {
        scenario: &scenario.name,
        policy: &args.policy,
        episodes: args.episodes,
        mean_score: e.score.mean,
        std_score: e.score.std,
        median_score: e.score.median,
        los_events: e.los_events,
        mean_min_separation_nmi: e.min_separation_nmi.mean,
        mean_advisories: e.advisories.mean,
        mean_delay_s: e.delay_s.mean,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "{} on {} over {} episodes: score {:.2} ± {:.2} (median {}), {} LOS events, min separation {:.2} nmi, {:.0} advisories, delay {:.0} s",
            out.policy, out.scenario, out.episodes, out.mean_score, out.std_score, out.median_score, out.los_events,
            out.mean_min_separation_nmi, out.mean_advisories, out.mean_delay_s
        );
    }
    Ok(())
}
