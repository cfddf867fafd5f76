//! `cargo xtask replay`: an episode as a self-contained HTML page (and a still SVG).

use crate::write;
use agents::{record_episode, Env, EpisodeRecord};
use anyhow::{Context, Result};
use clap::Args;
use scenarios::Scenario;
use std::path::PathBuf;

#[derive(Args)]
pub struct ReplayArgs {
    #[command(flatten)]
    pub precision: crate::precision::Flag,
    /// A built-in name (a, b, c, d) or a sector file.
    #[arg(long)]
    scenario: String,
    #[arg(long, default_value = "rule", help = crate::policies::POLICY_HELP)]
    policy: String,
    /// Fly the policy under this shield (`FALLBACK[:RULE[:HOLD]]`, as `eval --shield`); its overrides are drawn.
    #[arg(long)]
    shield: Option<String>,
    /// Number of reward functions.
    #[arg(long, default_value_t = 3)]
    models: usize,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Replay this episode record (JSON) instead of simulating.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Also write the episode record (JSON) here.
    #[arg(long)]
    save_record: Option<PathBuf>,
    /// The HTML page.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write the picture at this time (s) as SVG to the --out path with `.svg`
    /// (or to `replay.svg` without --out).
    #[arg(long)]
    svg: Option<f64>,
}

pub fn run(args: ReplayArgs) -> Result<()> {
    let scenario = Scenario::load(&args.scenario)?;
    let record: EpisodeRecord = match &args.record {
        Some(path) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("{} is not an episode record", path.display()))?
        }
        None => {
            let choice = crate::policies::Choice {
                policy: &args.policy,
                shield: args.shield.as_deref(),
                models: args.models,
                greedy: false,
                precision: args.precision.value,
            };
            let crate::policies::Flight { make, env: config } =
                choice.flight(&scenario, &crate::sight::SightFlags::default())?;
            let mut env = Env::new(scenario.clone(), config)?;
            let mut policies: Vec<_> = (0..args.models).map(&make).collect();
            record_episode(&mut env, &mut policies, args.seed)
        }
    };
    if let Some(path) = &args.save_record {
        write::atomic(path, serde_json::to_string(&record)?.as_bytes())?;
        println!("wrote {}", path.display());
    }
    if let Some(out) = &args.out {
        write::atomic(out, eval::replay::replay_html(&scenario, &record).as_bytes())?;
        println!(
            "wrote {} ({} steps, score {}, {} LOS)",
            out.display(),
            record.steps.len(),
            record.score(),
            record.los_events()
        );
    }
    if let Some(t) = args.svg {
        let path = args.out.as_ref().map_or(PathBuf::from("replay.svg"), |o| o.with_extension("svg"));
        write::atomic(&path, eval::replay::still_svg(&scenario, &record, t).as_bytes())?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
