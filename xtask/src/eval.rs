//! `cargo xtask eval`: test episodes of a policy on a scenario.

use agents::{EnvConfig, RewardParams};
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
    /// Also write the first N test episodes' records (JSON, replayable with
    /// `cargo xtask replay --record`) into this folder.
    #[arg(long, value_name = "DIR")]
    save_records: Option<std::path::PathBuf>,
    /// How many records --save-records writes.
    #[arg(long, default_value_t = 1)]
    records: usize,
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
    let make = crate::policies::factory(&args.policy, &scenario, args.models)?;
    let config = EnvConfig { models: RewardParams::first(args.models), ..EnvConfig::default() };
    let e = eval::evaluate(&scenario, &config, &*make, args.episodes, args.seed);
    if let Some(dir) = &args.save_records {
        // Episodes are deterministic in their seed: replaying them gives the evaluated episodes.
        let mut env = agents::Env::new(scenario.clone(), config.clone())?;
        let mut policies: Vec<_> = (0..args.models).map(&make).collect();
        for i in 0..args.records.min(args.episodes) as u64 {
            let seed = agents::episode_seed(args.seed, i);
            let record = agents::run_episode(&mut env, &mut policies, seed);
            let path = dir.join(format!("episode-{i}-seed-{seed}.json"));
            crate::write::atomic(&path, serde_json::to_string(&record)?.as_bytes())?;
        }
    }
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
