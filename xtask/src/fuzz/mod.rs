//! `cargo xtask fuzz`: hostile inputs driven through the library entry
//! points in-process — sector files (parse, validate, describe, build an
//! environment, fly a few steps) and checkpoint files (load, restore) — with
//! every panic caught and every case timed, and hostile command lines run
//! as child processes ([`cli`]). Every accepted sector is also
//! checked against its geodesics (`scenarios::oracle`): an accepted sector
//! whose plane disagrees with its file is a wrong answer. Cases come from a seeded
//! generator, so a failing case is found again by its seed and index.

mod cli;

use anyhow::{bail, Result};
use clap::Args;
use cli::{CliCases, CliOutcome};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::time::Duration;

/// A case that takes more of its thread's CPU time than this is a failure:
/// CPU time, not wall time, so that a machine shared with other work does
/// not make a fast case look slow.
const SLOW: Duration = Duration::from_secs(2);

#[derive(Args)]
pub struct FuzzArgs {
    /// Cases to run (sector files; one checkpoint case per 50).
    #[arg(long, default_value_t = 10_000)]
    cases: u64,
    /// Seed of the case generator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Where failing cases are written.
    #[arg(long, default_value = "out/fuzz")]
    out: PathBuf,
    /// One command-line case per this many sector cases (0: none).
    #[arg(long, default_value_t = 100)]
    cli_every: u64,
}

/// Values that have broken parsers and arithmetic before.
const NASTY: [&str; 22] = [
    "0",
    "-1",
    "1e308",
    "1e307",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "1e-320",
    "0.0",
    "3.0",
    "1000000000",
    "10001",
    "10000",
    "\"x\"",
    "[]",
    "[1.0]",
    "{ lat = 1e308, lon = 0 }",
    "[91.0, 181.0]",
];

fn mutate(base: &str, rng: &mut ChaCha8Rng) -> String {
    let mut lines: Vec<String> = base.lines().map(str::to_owned).collect();
    for _ in 0..rng.gen_range(1..6) {
        if lines.is_empty() {
            break;
        }
        let i = rng.gen_range(0..lines.len());
        match rng.gen_range(0..7) {
            // A number replaced by a nasty value.
            0 | 1 => {
                let line = &lines[i];
                let starts: Vec<usize> = line
                    .char_indices()
                    .filter(|&(k, c)| {
                        (c.is_ascii_digit() || c == '-')
                            && (k == 0 || !line.as_bytes()[k - 1].is_ascii_alphanumeric())
                    })
                    .map(|(k, _)| k)
                    .collect();
                if let Some(&s) = starts.choose(rng) {
                    let end = line[s..]
                        .find(|c: char| !(c.is_ascii_digit() || "-.eE+".contains(c)))
                        .map_or(line.len(), |e| s + e);
                    let v = NASTY.choose(rng).copied().unwrap_or("0");
                    lines[i] = format!("{}{v}{}", &line[..s], &line[end..]);
                }
            }
            2 => {
                lines.remove(i);
            }
            3 => {
                let l = lines[i].clone();
                for _ in 0..rng.gen_range(1..4) {
                    lines.insert(i, l.clone());
                }
            }
            4 => {
                let j = rng.gen_range(0..lines.len());
                lines.swap(i, j);
            }
            5 => {
                // A route of many waypoints, or many routes.
                let n = rng.gen_range(2..80);
                let pts: Vec<String> = (0..n)
                    .map(|k| {
                        format!(
                            "{{ lat = {:.3}, lon = {:.3} }}",
                            41.0 + rng.gen_range(-1.0..1.0),
                            -95.0 + 0.07 * k as f64
                        )
                    })
                    .collect();
                lines.push(format!("[[routes]]\nid = \"f{i}\"\nwaypoints = [{}]", pts.join(", ")));
            }
            _ => {
                // Bytes cut out of a line.
                let l = &mut lines[i];
                let cut = rng.gen_range(0..=l.len());
                let keep = l.char_indices().map(|(k, _)| k).take_while(|&k| k <= cut).last().unwrap_or(0);
                l.truncate(keep);
            }
        }
    }
    lines.join("\n")
}

/// What a sector case came to.
#[derive(PartialEq)]
enum Outcome {
    Refused,
    Accepted,
    /// Accepted, but its geometry disagrees with the oracle.
    Wrong,
}

/// One sector case through every entry point a user's file reaches.
fn sector_case(text: &str, seed: u64) -> Outcome {
    let Ok(scenario) = scenarios::Scenario::from_toml(text, "fuzz.toml") else { return Outcome::Refused };
    if scenarios::oracle::check(&scenario).is_err() {
        return Outcome::Wrong;
    }
    let _ = scenario.summary();
    let _ = scenarios::draw_svg(&scenario);
    let _ = scenarios::bluesky_scenario(&scenario, seed, scenarios::EntryTimes::Scheduled);
    let Ok(mut env) = agents::Env::new(scenario, agents::EnvConfig::default()) else {
        return Outcome::Accepted;
    };
    env.reset(seed);
    let mut d = agents::Decisions::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..5 {
        if env.is_done() {
            break;
        }
        d.resize_for(env.observation());
        for a in d.actions.iter_mut().flatten() {
            *a = airspace::SpeedAdvisory::ALL[rng.gen_range(0..3)];
        }
        if env.step(&d).is_err() {
            break;
        }
    }
    Outcome::Accepted
}

/// One checkpoint case: `bytes` damaged and loaded as a policy.
fn checkpoint_case(bytes: &[u8], rng: &mut ChaCha8Rng, path: &std::path::Path) -> Result<bool> {
    let mut b = bytes.to_vec();
    match rng.gen_range(0..4) {
        0 => b.truncate(rng.gen_range(0..b.len())),
        1 => {
            for _ in 0..rng.gen_range(1..20) {
                let i = rng.gen_range(0..b.len());
                b[i] ^= 1 << rng.gen_range(0..8);
            }
        }
        2 => {
            // Inside the JSON header (its first 8 bytes are its length).
            let header = usize::try_from(u64::from_le_bytes(b[..8].try_into()?)).unwrap_or(usize::MAX);
            let end = header.saturating_add(8).min(b.len());
            let i = rng.gen_range(8.min(end)..end.max(9).min(b.len()));
            b[i] = *b" {}[]\",:0123456789-e".choose(rng).unwrap_or(&b'0');
        }
        _ => b.extend((0..rng.gen_range(1..64)).map(|_| rng.gen::<u8>())),
    }
    std::fs::write(path, &b)?;
    let loads = learning::LearnedPolicy::load_all(path).is_ok();
    // A substitution can put back the byte that was there: not a damage.
    Ok(loads && b != bytes)
}

pub fn run(args: FuzzArgs) -> Result<()> {
    let bases = [
        include_str!("../../../scenarios/data/a.toml"),
        include_str!("../../../scenarios/data/b.toml"),
        include_str!("../../../scenarios/data/c.toml"),
        include_str!("../../../scenarios/data/d.toml"),
    ];
    // A real checkpoint to damage: one update of a tiny run.
    let dir = std::env::temp_dir().join(format!("xtask-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let ckpt_bytes = {
        let mut s = scenarios::Scenario::builtin("a")?;
        s.traffic.aircraft = 2;
        let mut c = learning::TrainConfig::new(learning::Framework::Maasa, 1, 0);
        c.episodes_per_update = 1;
        let mut t = learning::Trainer::new(s, c)?;
        t.step()?;
        let p = dir.join("good.safetensors");
        crate::write::atomic(&p, &t.checkpoint()?)?;
        std::fs::read(&p)?
    };
    let damaged = dir.join("damaged.safetensors");
    let commands = if args.cli_every > 0 { Some(CliCases::new(&dir.join("cli"))?) } else { None };
    let (mut cli_refused, mut cli_stopped, mut cli_failed, mut cli_cases) = (0u64, 0u64, 0u64, 0u64);
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let (mut accepted, mut loaded, mut panics, mut slow, mut wrong) = (0u64, 0u64, 0u64, 0u64, 0u64);
    let mut slowest = Duration::ZERO;
    // Panics are counted and saved, not printed by the default hook.
    std::panic::set_hook(Box::new(|_| {}));
    for i in 0..args.cases {
        let text = mutate(bases.choose(&mut rng).copied().unwrap_or_default(), &mut rng);
        let t = cpu_time::ThreadTime::now();
        let outcome = catch_unwind(AssertUnwindSafe(|| sector_case(&text, i)));
        let took = t.elapsed();
        slowest = slowest.max(took);
        let bad = match outcome {
            Ok(outcome) => {
                accepted += u64::from(outcome != Outcome::Refused);
                wrong += u64::from(outcome == Outcome::Wrong);
                took > SLOW || outcome == Outcome::Wrong
            }
            Err(_) => {
                panics += 1;
                true
            }
        };
        if took > SLOW {
            slow += 1;
        }
        if bad {
            crate::write::atomic(&args.out.join(format!("case-{}-{i}.toml", args.seed)), text.as_bytes())?;
        }
        if let Some(commands) = commands.as_ref().filter(|_| i % args.cli_every == 0) {
            let argv = commands.draw(&mut rng);
            cli_cases += 1;
            match commands.run(&argv)? {
                CliOutcome::Succeeded => {}
                CliOutcome::Refused => cli_refused += 1,
                CliOutcome::Stopped => {
                    cli_stopped += 1;
                    // Kept to look at: a long job is not a failure, a hang would be.
                    let case = serde_json::json!({ "argv": argv, "why": "still running at the time limit" });
                    crate::write::atomic(
                        &args.out.join(format!("stopped-{}-{i}.json", args.seed)),
                        serde_json::to_string_pretty(&case)?.as_bytes(),
                    )?;
                }
                CliOutcome::Failed(why) => {
                    cli_failed += 1;
                    let case = serde_json::json!({ "argv": argv, "why": why });
                    crate::write::atomic(
                        &args.out.join(format!("command-{}-{i}.json", args.seed)),
                        serde_json::to_string_pretty(&case)?.as_bytes(),
                    )?;
                }
            }
        }
        if i % 50 == 0 {
            match catch_unwind(AssertUnwindSafe(|| checkpoint_case(&ckpt_bytes, &mut rng, &damaged))) {
                Ok(r) => loaded += u64::from(r?),
                Err(_) => {
                    panics += 1;
                    std::fs::copy(
                        &damaged,
                        args.out.join(format!("checkpoint-{}-{i}.safetensors", args.seed)),
                    )?;
                }
            }
        }
    }
    let _ = std::panic::take_hook();
    std::fs::remove_dir_all(&dir).ok();
    println!(
        "{} sector cases ({accepted} accepted, the rest refused with an error; {wrong} accepted with a geometry the geodesic oracle disagrees with) \
         and {} checkpoint cases ({loaded} damaged and still loadable): {panics} panics, {slow} over {} s of CPU, slowest {:.3} s of CPU",
        args.cases,
        args.cases.div_ceil(50),
        SLOW.as_secs(),
        slowest.as_secs_f64()
    );
    println!(
        "{cli_cases} command-line cases ({cli_refused} refused with a clear error, {cli_stopped} long jobs accepted and stopped): \
         {cli_failed} failed (a panic, an abort, an unclear refusal or a file named that is not there)"
    );
    if panics > 0 || slow > 0 || wrong > 0 || cli_failed > 0 {
        bail!("failing cases written to {}", args.out.display());
    }
    Ok(())
}
