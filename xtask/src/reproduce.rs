//! `cargo xtask reproduce`: the paper's experiments end to end — training,
//! test episodes, tables beside the paper's numbers, figures — resumable
//! stage by stage.

use crate::train::{self, TrainArgs, LOG};
use crate::write;
use agents::{EnvConfig, Policy, RewardParams, RulePolicy};
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use eval::curves::{first_convergence, rolling_mean};
use eval::plots::{bar_chart, line_chart, Series};
use eval::{evaluate, Evaluation, Stats, TEST_SEED_BASE};
use learning::LearnedPolicy;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
pub enum Profile {
    /// Every table on tiny budgets (CI): minutes.
    Smoke,
    /// Case A only, MAASA and D2MAV-A against the baselines: at most 15 minutes.
    Quick,
    /// Every table in at most 2 hours on 2 cores.
    Default,
    /// The paper's budget: 150k training episodes, 200 test episodes.
    Paper,
}

#[derive(Args)]
pub struct ReproduceArgs {
    /// Budget profile.
    #[arg(long, value_enum, default_value = "quick")]
    profile: Profile,
    /// Output folder (report.md, figures, CSVs, runs); a rerun continues it.
    #[arg(long, default_value = "out/reproduce")]
    out: PathBuf,
    /// Rollout threads (default: all cores).
    #[arg(long)]
    workers: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// What a profile spends.
#[derive(Debug, Clone, Serialize)]
struct Budget {
    profile: Profile,
    train_episodes: u64,
    test_episodes: usize,
    /// Aircraft per episode, when the profile shrinks episodes.
    aircraft: Option<usize>,
    cases: Vec<&'static str>,
    sweeps: bool,
    /// Adam learning rate: the paper's 1e-4 at its budget; 1e-3 on short
    /// budgets, where it learned faster on case A (measured: 46 against 42
    /// mean score over episodes 300–350).
    learning_rate: f64,
}

impl Budget {
    fn of(p: Profile) -> Self {
        let all = vec!["a", "b", "c", "d"];
        match p {
            Profile::Smoke => Budget {
                profile: p,
                train_episodes: 2,
                test_episodes: 2,
                aircraft: Some(6),
                cases: all,
                sweeps: true,
                learning_rate: 1e-3,
            },
            // Measured with the fused operations: 120 episodes took 66 s (8.5 min before), 500 took 221 s.
            Profile::Quick => Budget {
                profile: p,
                train_episodes: 500,
                test_episodes: 30,
                aircraft: None,
                cases: vec!["a"],
                sweeps: false,
                learning_rate: 1e-3,
            },
            // Measured with the fused operations: 150 episodes took 521 s for every table, 800 took 2,483 s.
            Profile::Default => Budget {
                profile: p,
                train_episodes: 800,
                test_episodes: 40,
                aircraft: None,
                cases: all,
                sweeps: true,
                learning_rate: 1e-3,
            },
            Profile::Paper => Budget {
                profile: p,
                train_episodes: 150_000,
                test_episodes: 200,
                aircraft: None,
                cases: all,
                sweeps: true,
                learning_rate: 1e-4,
            },
        }
    }
}

/// One experimental condition.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Condition {
    case: &'static str,
    models: usize,
    interarrival_max: f64,
}

impl Condition {
    fn key(&self) -> String {
        format!("{}-m{}-i{}", self.case, self.models, self.interarrival_max)
    }
}

const FRAMEWORKS: [&str; 2] = ["maasa", "d2mav-a"];
const BASELINES: [&str; 3] = ["random", "hold", "rule"];

/// The stored result of one test stage.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TestResult {
    mean: f64,
    std: f64,
    median: f64,
    los_events: usize,
    episodes: usize,
    intent_accuracy: Option<f64>,
    wasserstein: Option<(f64, f64)>,
    uniform_wasserstein: Option<(f64, f64)>,
    mean_min_separation_nmi: f64,
    mean_advisories: f64,
}

impl TestResult {
    fn of(e: &Evaluation) -> Self {
        let pair = |s: &Stats| (s.mean, s.std);
        TestResult {
            mean: e.score.mean,
            std: e.score.std,
            median: e.score.median,
            los_events: e.los_events,
            episodes: e.episodes.len(),
            intent_accuracy: e.intent.as_ref().map(|i| i.accuracy),
            wasserstein: e.intent.as_ref().map(|i| pair(&i.wasserstein)),
            uniform_wasserstein: e.intent.as_ref().map(|i| pair(&i.uniform_wasserstein)),
            mean_min_separation_nmi: e.episode_min_separation_nmi.mean,
            mean_advisories: e.advisories.mean,
        }
    }

    fn cell(&self) -> String {
        format!("{:.2} ± {:.2} (median {})", self.mean, self.std, self.median)
    }
}

struct Run<'a> {
    args: &'a ReproduceArgs,
    budget: Budget,
    bar: crate::progress::Progress,
}

impl Run<'_> {
    fn train_args(&self, c: &Condition, framework: &str) -> TrainArgs {
        let out = self.args.out.join("runs").join(format!("{}-{framework}", c.key()));
        TrainArgs {
            models: c.models,
            workers: self.args.workers,
            seed: 1,
            resume: true,
            checkpoint_every: 20,
            interarrival_max: Some(c.interarrival_max),
            aircraft: self.budget.aircraft,
            learning_rate: Some(self.budget.learning_rate),
            ..TrainArgs::new(c.case, framework, self.budget.train_episodes, out)
        }
    }

    fn stage<T: Serialize + for<'de> Deserialize<'de>>(
        &self,
        name: &str,
        f: impl FnOnce() -> Result<T>,
    ) -> Result<T> {
        self.bar.message(name);
        let path = self.args.out.join("stages").join(format!("{name}.json"));
        let out = if let Ok(text) = std::fs::read_to_string(&path) {
            serde_json::from_str(&text).with_context(|| {
                format!("corrupt stage file {}: delete it to redo the stage", path.display())
            })?
        } else {
            let v = f()?;
            write::atomic(&path, serde_json::to_string_pretty(&v)?.as_bytes())?;
            v
        };
        self.bar.inc();
        Ok(out)
    }

    fn train(&self, c: &Condition, framework: &str) -> Result<Vec<f64>> {
        let args = self.train_args(c, framework);
        self.stage(&format!("train-{}-{framework}", c.key()), || {
            train::train(&args, |_, done| {
                self.bar.message(&format!("train {} {framework}: episode {done}", c.key()))
            })?;
            Ok(true)
        })?;
        read_scores(&args.out.join(LOG))
    }

    fn test(&self, c: &Condition, policy: &str) -> Result<TestResult> {
        self.stage(&format!("test-{}-{policy}", c.key()), || {
            let targs = self.train_args(c, "maasa");
            let scenario = train::scenario(&targs)?;
            let config = EnvConfig { models: RewardParams::first(c.models), ..EnvConfig::default() };
            let name = match policy {
                "maasa" | "d2mav-a" => self.train_args(c, policy).out.display().to_string(),
                baseline => baseline.to_owned(),
            };
            let make = crate::policies::factory(&name, &scenario, c.models)?;
            let e = evaluate(&scenario, &config, &*make, self.budget.test_episodes, TEST_SEED_BASE);
            Ok(TestResult::of(&e))
        })
    }
}

fn read_scores(log: &Path) -> Result<Vec<f64>> {
    let mut r = csv::Reader::from_path(log).with_context(|| format!("cannot read {}", log.display()))?;
    let col = r.headers()?.iter().position(|h| h == "score").context("no score column")?;
    r.records().map(|row| row?.get(col).and_then(|s| s.parse().ok()).context("bad score")).collect()
}

/// The paper's numbers, for the report.
mod paper {
    pub const TABLE_IV: [(&str, &str, &str); 4] =
        [("A", "3110", "5225"), ("B", "28278", "67172"), ("C", "81539", "-"), ("D", "81898", "-")];
    pub const TABLE_V: [(&str, &str, &str, &str); 4] = [
        ("A", "49.75 ± 0.719 (median 50)", "47.52 ± 2.21 (median 48)", "19.6 ± 3.54 (median 20)"),
        ("B", "50.0 ± 0.0 (median 50)", "49.96 ± 0.28 (median 50)", "32.455 ± 4.31 (median 32)"),
        ("C", "50.0 ± 0.0 (median 50)", "49.84 ± 0.578 (median 50)", "19.62 ± 3.33 (median 20)"),
        ("D", "49.92 ± 0.44 (median 50)", "49.775 ± 0.689 (median 50)", "19.19 ± 3.21 (median 20)"),
    ];
    pub const TABLE_VI: [(usize, &str, &str); 3] = [
        (1, "50.0 ± 0.0 (median 50), 0 LOS", "50.0 ± 0.0 (median 50), 0 LOS"),
        (3, "50.0 ± 0.0 (median 50), 0 LOS", "49.84 ± 0.578 (median 50), 32 LOS"),
        (5, "49.98 ± 0.199 (median 50), 4 LOS", "49.86 ± 0.51 (median 50), 28 LOS"),
    ];
    pub const TABLE_VII: [(f64, &str, &str); 3] = [
        (6.0, "50.0 ± 0.0 (median 50)", "49.84 ± 0.578 (median 50)"),
        (8.0, "50.0 ± 0.0 (median 50)", "50.0 ± 0.0 (median 50)"),
        (10.0, "50.0 ± 0.0 (median 50)", "50.0 ± 0.0 (median 50)"),
    ];
    pub const TABLE_VIII: [(&str, &str); 4] = [("A", "92%"), ("B", "92%"), ("C", "91%"), ("D", "89%")];
    pub const TABLE_IX: [(&str, &str, &str); 4] = [
        ("A", "0.03 ± 0.06", "0.41 ± 0.07"),
        ("B", "0.02 ± 0.06", "0.42 ± 0.06"),
        ("C", "0.03 ± 0.07", "0.42 ± 0.06"),
        ("D", "0.03 ± 0.07", "0.42 ± 0.06"),
    ];
}

#[derive(Serialize)]
struct Summary {
    budget: Budget,
    seconds: f64,
    convergence: Vec<(String, String, Option<usize>, f64)>,
    tests: Vec<(String, String, TestResult)>,
    realtime_ms_per_step: Option<(usize, f64, f64)>,
}

pub fn run(args: ReproduceArgs) -> Result<()> {
    let started = Instant::now();
    let budget = Budget::of(args.profile);
    let main = |case| Condition { case, models: 3, interarrival_max: 6.0 };
    let mut conditions: Vec<Condition> = budget.cases.iter().map(|&c| main(c)).collect();
    if budget.sweeps {
        for models in [1, 5] {
            conditions.push(Condition { case: "c", models, interarrival_max: 6.0 });
        }
        for interarrival_max in [8.0, 10.0] {
            conditions.push(Condition { case: "c", models: 3, interarrival_max });
        }
    }
    let stages = conditions.len() * (2 * FRAMEWORKS.len()) + budget.cases.len() * BASELINES.len();
    let bar = crate::progress::Progress::new(stages as u64, "stages", args.quiet);
    let run = Run { args: &args, budget: budget.clone(), bar };

    let mut curves: Vec<(Condition, &str, Vec<f64>)> = Vec::new();
    let mut tests: Vec<(Condition, String, TestResult)> = Vec::new();
    for c in &conditions {
        for fw in FRAMEWORKS {
            curves.push((*c, fw, run.train(c, fw)?));
            tests.push((*c, fw.to_owned(), run.test(c, fw)?));
        }
        if c.models == 3 && c.interarrival_max == 6.0 {
            for b in BASELINES {
                tests.push((*c, b.to_owned(), run.test(c, b)?));
            }
        }
    }
    run.bar.finish();
    let realtime = realtime(&run, &conditions)?;
    report(&args.out, &budget, &curves, &tests, realtime, started.elapsed().as_secs_f64())?;
    println!("report: {}", args.out.join("report.md").display());
    Ok(())
}

/// Decision latency for every aircraft of case D at its peak, with the trained MAASA models
/// (of case D when trained, else of the first case): (aircraft, ms per step, ms per aircraft).
fn realtime(run: &Run<'_>, conditions: &[Condition]) -> Result<Option<(usize, f64, f64)>> {
    let c = conditions.iter().find(|c| c.case == "d").or(conditions.first()).copied();
    let Some(c) = c else { return Ok(None) };
    let dir = run.train_args(&c, "maasa").out;
    let mut policies: Vec<Box<dyn Policy>> = LearnedPolicy::load_all(&dir.join(train::CHECKPOINT))?
        .into_iter()
        .map(|p| Box::new(p) as Box<dyn Policy>)
        .collect();
    let scenario = scenarios::Scenario::builtin("d")?;
    let models = policies.len();
    let mut env = agents::Env::new(
        scenario,
        EnvConfig { models: RewardParams::first(models), ..EnvConfig::default() },
    )?;
    // Fly case D with the rule controller to its peak, then time the learned models there.
    let mut rule: Vec<Box<dyn Policy>> = (0..models)
        .map(|_| Box::new(RulePolicy::new(env.scenario().performance.speed_initial)) as Box<dyn Policy>)
        .collect();
    let record = agents::run_episode(&mut env, &mut rule, TEST_SEED_BASE);
    let peak_step =
        record.steps.iter().enumerate().max_by_key(|(_, s)| s.aircraft.len()).map_or(0, |(i, _)| i);
    env.reset(TEST_SEED_BASE);
    let mut d = agents::Decisions::default();
    for _ in 0..peak_step {
        d.fit(env.observation());
        let norm = *env.normalisation();
        for (g, b) in env.observation().groups.iter().enumerate() {
            rule[g].act(b, &norm, &mut rand::rngs::mock::StepRng::new(0, 1), &mut d.actions[g], None);
        }
        env.step(&d)?;
    }
    let obs = env.observation().clone();
    let norm = *env.normalisation();
    let mut times = Vec::new();
    for _ in 0..21 {
        d.fit(&obs);
        let t = Instant::now();
        for (g, b) in obs.groups.iter().enumerate() {
            policies[g].act(b, &norm, &mut rand::rngs::mock::StepRng::new(0, 1), &mut d.actions[g], None);
        }
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let ms = Stats::of(times).median;
    let n = obs.agents();
    Ok(Some((n, ms, ms / n.max(1) as f64)))
}

fn report(
    out: &Path,
    budget: &Budget,
    curves: &[(Condition, &str, Vec<f64>)],
    tests: &[(Condition, String, TestResult)],
    realtime: Option<(usize, f64, f64)>,
    seconds: f64,
) -> Result<()> {
    let find = |case: &str, models: usize, ia: f64, policy: &str| {
        tests
            .iter()
            .find(|(c, p, _)| c.case == case && c.models == models && c.interarrival_max == ia && p == policy)
            .map(|t| &t.2)
    };
    let cell = |t: Option<&TestResult>| t.map_or("not run".to_owned(), TestResult::cell);
    let mut md = String::new();
    let _ = writeln!(md, "# Reproduction report\n");
    let _ = writeln!(
        md,
        "Profile **{:?}**: {} training episodes per model set, learning rate {:e}, {} test episodes per table cell{}, seeds: training 1, test base {TEST_SEED_BASE:#x}. Wall time {:.0} s. \
         The paper trained 150,000 episodes and tested 200: a smaller budget is not a result to compare as equal.\n",
        budget.profile,
        budget.train_episodes,
        budget.learning_rate,
        budget.test_episodes,
        budget.aircraft.map_or(String::new(), |n| format!(", **{n} aircraft an episode instead of 50**")),
        seconds
    );
    let _ = writeln!(md, "Cells are `mean ± std (median)` of the score (aircraft that reached their goal without a loss of separation).\n");

    let _ =
        writeln!(md, "## Table IV — training episodes until convergence (150-episode rolling mean = 50)\n");
    let _ = writeln!(md, "| case | MAASA | D2MAV-A | MAASA best rolling mean¹ | D2MAV-A best rolling mean¹ | paper MAASA | paper D2MAV-A |\n|---|---|---|---|---|---|---|");
    let mut convergence = Vec::new();
    for (case, pm, pd) in paper::TABLE_IV {
        let lc = case.to_ascii_lowercase();
        let get = |fw: &str| {
            curves
                .iter()
                .find(|(c, f, _)| c.case == lc && c.models == 3 && c.interarrival_max == 6.0 && *f == fw)
                .map(|t| &t.2)
        };
        let mut cells = Vec::new();
        for fw in FRAMEWORKS {
            let scores = get(fw);
            let conv = scores.and_then(|s| first_convergence(s, 150, 50.0));
            let best =
                scores.map(|s| rolling_mean(s, 150).into_iter().fold(f64::NAN, f64::max)).unwrap_or(f64::NAN);
            cells.push((conv, best, scores.is_some()));
            convergence.push((case.to_owned(), fw.to_owned(), conv, best));
        }
        let fmt = |(c, _, ran): (Option<usize>, f64, bool)| {
            if !ran {
                "not run".into()
            } else {
                c.map_or("-".into(), |e| (e + 1).to_string())
            }
        };
        let best =
            |(_, b, ran): (Option<usize>, f64, bool)| if ran { format!("{b:.2}") } else { "not run".into() };
        let _ = writeln!(
            md,
            "| {case} | {} | {} | {} | {} | {pm} | {pd} |",
            fmt(cells[0]),
            fmt(cells[1]),
            best(cells[0]),
            best(cells[1])
        );
    }

    let _ = writeln!(md, "\n¹ Best 150-episode rolling mean of the training score (over all episodes while fewer than 150 were played); `-`: not converged within the budget.");
    let _ = writeln!(md, "\n## Table V — test scores\n");
    let _ = writeln!(md, "| case | MAASA | D2MAV-A | Random | Hold | Rule-based | paper MAASA | paper D2MAV-A | paper Random |\n|---|---|---|---|---|---|---|---|---|");
    for (case, pm, pd, pr) in paper::TABLE_V {
        let lc = case.to_ascii_lowercase();
        let row: Vec<String> = ["maasa", "d2mav-a", "random", "hold", "rule"]
            .iter()
            .map(|p| cell(find(&lc, 3, 6.0, p)))
            .collect();
        let _ = writeln!(md, "| {case} | {} | {pm} | {pd} | {pr} |", row.join(" | "));
    }
    let _ = writeln!(
        md,
        "\nLOS events over the test (pairs): {}",
        tests
            .iter()
            .filter(|(c, _, _)| c.models == 3 && c.interarrival_max == 6.0)
            .map(|(c, p, t)| format!("{} {p}: {}", c.case.to_uppercase(), t.los_events))
            .collect::<Vec<_>>()
            .join(", ")
    );

    let _ = writeln!(md, "\n## Table VI — case C, number of models (score and LOS events over the test)\n");
    let _ = writeln!(md, "| models | MAASA | D2MAV-A | paper MAASA | paper D2MAV-A |\n|---|---|---|---|---|");
    let los_cell = |t: Option<&TestResult>| {
        t.map_or("not run".to_owned(), |t| format!("{}, {} LOS", t.cell(), t.los_events))
    };
    let mut bars = Vec::new();
    for (m, pm, pd) in paper::TABLE_VI {
        let (a, b) = (find("c", m, 6.0, "maasa"), find("c", m, 6.0, "d2mav-a"));
        let _ = writeln!(md, "| {m} | {} | {} | {pm} | {pd} |", los_cell(a), los_cell(b));
        for (fw, t) in [("MAASA", a), ("D2MAV-A", b)] {
            if let Some(t) = t {
                bars.push((format!("{fw} {m}m"), t.los_events as f64));
            }
        }
    }

    let _ = writeln!(md, "\n## Table VII — case C, inter-arrival window\n");
    let _ = writeln!(md, "| window | MAASA | D2MAV-A | paper MAASA | paper D2MAV-A |\n|---|---|---|---|---|");
    for (ia, pm, pd) in paper::TABLE_VII {
        let _ = writeln!(
            md,
            "| 3–{ia} min | {} | {} | {pm} | {pd} |",
            cell(find("c", 3, ia, "maasa")),
            cell(find("c", 3, ia, "d2mav-a"))
        );
    }

    let _ = writeln!(md, "\n## Tables VIII–IX — intent prediction (MAASA, 3 models)\n");
    let _ = writeln!(md, "| case | accuracy | paper | W1 predicted | W1 uniform baseline | paper predicted | paper baseline |\n|---|---|---|---|---|---|---|");
    for ((case, pa), (_, pw, pb)) in paper::TABLE_VIII.iter().zip(paper::TABLE_IX) {
        let t = find(&case.to_ascii_lowercase(), 3, 6.0, "maasa");
        let acc =
            t.and_then(|t| t.intent_accuracy).map_or("not run".into(), |a| format!("{:.1}%", 100.0 * a));
        let w = |x: Option<(f64, f64)>| x.map_or("not run".into(), |(m, s)| format!("{m:.3} ± {s:.3}"));
        let _ = writeln!(
            md,
            "| {case} | {acc} | {pa} | {} | {} | {pw} | {pb} |",
            w(t.and_then(|t| t.wasserstein)),
            w(t.and_then(|t| t.uniform_wasserstein))
        );
    }

    let _ = writeln!(md, "\n## Real time\n");
    match realtime {
        Some((n, ms, per)) => {
            let _ = writeln!(md, "Case D at its peak, {n} aircraft: {ms:.2} ms per decision step for the whole sector ({per:.3} ms per aircraft), against a 12 s decision step (median of 21).");
        }
        None => {
            let _ = writeln!(md, "Not measured.");
        }
    }

    // Figures.
    let figures = out.join("figures");
    let mut fig5 = Vec::new();
    for case in &budget.cases {
        let series: Vec<Series<'_>> = curves
            .iter()
            .filter(|(c, _, _)| c.case == *case && c.models == 3 && c.interarrival_max == 6.0)
            .map(|(_, fw, s)| Series {
                name: fw,
                points: rolling_mean(s, 200)
                    .into_iter()
                    .enumerate()
                    .map(|(i, v)| (i as f64 + 1.0, v))
                    .collect(),
            })
            .collect();
        let stem = figures.join(format!("fig5-learning-{case}"));
        line_chart(
            &stem,
            &format!("Case {}: score, 200-episode rolling mean", case.to_uppercase()),
            "training episode",
            "score",
            &series,
        )?;
        fig5.push(stem);
    }
    let mut airborne = Vec::new();
    for case in &budget.cases {
        let scenario = scenarios::Scenario::builtin(case)?;
        let mut env = agents::Env::new(scenario, EnvConfig::default())?;
        let nominal = env.scenario().performance.speed_initial;
        let mut rule: Vec<Box<dyn Policy>> =
            (0..3).map(|_| Box::new(RulePolicy::new(nominal)) as Box<dyn Policy>).collect();
        let rec = agents::run_episode(&mut env, &mut rule, TEST_SEED_BASE);
        airborne.push((
            case.to_uppercase(),
            rec.steps.iter().map(|s| (s.time / 60.0, s.aircraft.len() as f64)).collect::<Vec<_>>(),
        ));
    }
    let series: Vec<Series<'_>> =
        airborne.iter().map(|(n, p)| Series { name: n, points: p.clone() }).collect();
    line_chart(
        &figures.join("fig4-airborne"),
        "Aircraft in the sector (rule-based controller, one episode)",
        "minutes",
        "aircraft",
        &series,
    )?;
    if !bars.is_empty() {
        bar_chart(
            &figures.join("fig6-los-models"),
            "Case C: LOS events in test, by number of models",
            "LOS events",
            &bars,
        )?;
    }
    let _ = writeln!(md, "\n## Figures\n");
    for stem in &fig5 {
        let name = stem.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        let _ = writeln!(md, "![{name}](figures/{name}.png)");
    }
    let _ = writeln!(md, "![aircraft airborne](figures/fig4-airborne.png)");
    if !bars.is_empty() {
        let _ = writeln!(md, "![LOS by models](figures/fig6-los-models.png)");
    }
    let _ = writeln!(md, "\nTraining logs (one CSV row per episode): `runs/*/episodes.csv`; per-stage results: `stages/*.json`; everything: `summary.json`.");
    write::atomic(&out.join("report.md"), md.as_bytes())?;

    let summary = Summary {
        budget: budget.clone(),
        seconds,
        convergence,
        tests: tests.iter().map(|(c, p, t)| (c.key(), p.clone(), t.clone())).collect(),
        realtime_ms_per_step: realtime,
    };
    write::atomic(&out.join("summary.json"), serde_json::to_string_pretty(&summary)?.as_bytes())?;
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "condition",
        "policy",
        "mean",
        "std",
        "median",
        "los_events",
        "episodes",
        "intent_accuracy",
    ])?;
    for (c, p, t) in tests {
        w.write_record([
            c.key(),
            p.clone(),
            t.mean.to_string(),
            t.std.to_string(),
            t.median.to_string(),
            t.los_events.to_string(),
            t.episodes.to_string(),
            t.intent_accuracy.map_or(String::new(), |a| a.to_string()),
        ])?;
    }
    write::atomic(&out.join("tests.csv"), &w.into_inner()?)
}
