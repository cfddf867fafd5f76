//! The report: Tables IV–IX beside the paper's numbers, each with the
//! counting convention it uses, and the table none of the paper's tools
//! could give (LOS under the paper's check and under exact detection).

use super::paper;
use super::plan::{Budget, Case, Condition, Guard, Sector, Stage, Tested, FRAMEWORKS, REAL_TESTED};
use super::stages::{
    FinishedStage, RealResult, StageCost, StageOutput, TestResult, UnfinishedStage, TRAIN_SEED,
};
use agents::Baseline;
use airspace::LosDetection;
use eval::curves::{first_convergence, rolling_mean, PERFECT_SCORE, ROLLING_WINDOW};
use eval::TEST_SEED_BASE;
use learning::Framework;
use std::fmt::Write as _;

/// A training run's scores.
pub struct Curve {
    pub condition: Condition,
    pub framework: Framework,
    pub scores: Vec<f64>,
}

/// A test cell's result.
pub struct Cell {
    pub condition: Condition,
    pub tested: Tested,
    pub detection: LosDetection,
    pub guard: Guard,
    pub result: TestResult,
}

/// A real-airspace test cell's result.
pub struct RealCell {
    pub sector: Sector,
    pub tested: Tested,
    pub result: RealResult,
}

/// Everything the report is made of.
pub struct Results<'a> {
    pub budget: &'a Budget,
    pub curves: Vec<Curve>,
    pub cells: Vec<Cell>,
    /// Each real sector's training scores.
    pub real_curves: Vec<(Sector, Vec<f64>)>,
    pub real_cells: Vec<RealCell>,
    /// The decision latency at case D's peak.
    pub realtime: Option<eval::latency::Latency>,
    /// Wall time; `None` when collected from stages run apart.
    pub seconds: Option<f64>,
    /// Each stage's cost, in the plan's order (`None`: not kept).
    pub timings: Vec<(Stage, Option<StageCost>)>,
}

impl Results<'_> {
    /// A bare cell's result.
    pub fn find(&self, c: &Condition, tested: Tested, detection: LosDetection) -> Option<&TestResult> {
        self.find_guarded(c, tested, detection, Guard::Bare)
    }

    pub fn find_guarded(
        &self,
        c: &Condition,
        tested: Tested,
        detection: LosDetection,
        guard: Guard,
    ) -> Option<&TestResult> {
        self.cells
            .iter()
            .find(|x| x.condition == *c && x.tested == tested && x.detection == detection && x.guard == guard)
            .map(|x| &x.result)
    }

    pub fn curve(&self, c: &Condition, f: Framework) -> Option<&[f64]> {
        self.curves.iter().find(|x| x.condition == *c && x.framework == f).map(|x| x.scores.as_slice())
    }

    fn learned_cell(&self, c: &Condition, f: Framework, with_los: bool) -> String {
        match self.find(c, Tested::Learned(f), LosDetection::Exact) {
            None => "not run".into(),
            Some(t) => {
                let los = if with_los {
                    format!(", {} aircraft lost ({} pairs)", t.aircraft_lost, t.los_pairs)
                } else {
                    String::new()
                };
                format!(
                    "{}{los}{}",
                    t.cell(),
                    self.curve(c, f).map_or(String::new(), |s| budget_note(c, f, s))
                )
            }
        }
    }
}

/// The stages' outputs, sorted by kind for the report.
#[derive(Default)]
pub struct Collected {
    pub curves: Vec<Curve>,
    pub cells: Vec<Cell>,
    pub real_curves: Vec<(Sector, Vec<f64>)>,
    pub real_cells: Vec<RealCell>,
    pub timings: Vec<(Stage, Option<StageCost>)>,
}

/// Sorts the finished stages' outputs by kind; fails naming every stage
/// that is not finished (with `--collect`).
pub fn collect(
    all: &[Stage],
    finished: Vec<anyhow::Result<FinishedStage>>,
    out: &std::path::Path,
) -> anyhow::Result<Collected> {
    let mut c = Collected::default();
    let mut missing = Vec::new();
    for (stage, finished) in all.iter().zip(finished) {
        let finished = match finished {
            Ok(f) => f,
            Err(e) if e.is::<UnfinishedStage>() => {
                missing.push(stage.name());
                continue;
            }
            Err(e) => return Err(e),
        };
        c.timings.push((*stage, finished.cost));
        match (finished.output, *stage) {
            (StageOutput::Scores(scores), Stage::Train(condition, framework)) => {
                c.curves.push(Curve { condition, framework, scores })
            }
            (StageOutput::Test(result), Stage::Test(condition, tested, detection, guard)) => {
                c.cells.push(Cell { condition, tested, detection, guard, result })
            }
            (StageOutput::Scores(scores), Stage::TrainReal(sector)) => c.real_curves.push((sector, scores)),
            (StageOutput::Real(result), Stage::TestReal(sector, tested)) => {
                c.real_cells.push(RealCell { sector, tested, result })
            }
            _ => unreachable!("a stage gives the output of its kind"),
        }
    }
    if !missing.is_empty() {
        anyhow::bail!(
            "{} of {} stages are not finished in {}: {} (run each with --stage NAME)",
            missing.len(),
            all.len(),
            out.display(),
            missing.join(", ")
        );
    }
    Ok(c)
}

/// A learned cell's budget note when its run is far below the paper's.
/// The paper gives convergence only for each case's main setting, so a
/// sweep cell (Tables VI–VII) says only that it did not converge.
fn budget_note(c: &Condition, f: Framework, scores: &[f64]) -> String {
    if first_convergence(scores, ROLLING_WINDOW, PERFECT_SCORE).is_some() {
        return String::new();
    }
    if !c.is_main() {
        return format!(" — trained {} ep., not converged", scores.len());
    }
    let (pm, pd) = paper::convergence(c.case);
    match if f == Framework::Maasa { pm } else { pd } {
        Some(p) if scores.len() as u64 * 2 >= p => String::new(),
        Some(p) => format!(" — trained {} ep., paper converged at {p}", scores.len()),
        None => format!(" — trained {} ep., paper did not converge in 150,000", scores.len()),
    }
}

pub fn markdown(r: &Results<'_>) -> String {
    let b = r.budget;
    let mut md = String::new();
    let _ = writeln!(md, "# Reproduction report\n");
    let _ = writeln!(
        md,
        "Profile **{:?}**: {}, PPO preset `{}`, products in {}, {} test episodes per cell{}, seeds: training {TRAIN_SEED}, test base {TEST_SEED_BASE:#x}. {}. {} \
         (a seeded run is bit for bit the same on one CPU kind, another run on another). \
         The paper trained up to 150,000 episodes and tested 200: a smaller budget is not a result to compare as equal, and cells say so.\n",
        b.profile,
        b.describe(),
        b.preset.name(),
        b.precision.name(),
        b.test_episodes,
        b.aircraft.map_or(String::new(), |n| format!(", **{n} aircraft an episode instead of 50**")),
        r.seconds.map_or("Stages run apart, then collected (`--collect`): no single wall time".to_owned(), |s| format!("Wall time {s:.0} s")),
        machines(r)
    );
    conventions(&mut md, r);

    if !b.cases.is_empty() {
        paper_tables(&mut md, r);
    }
    if !b.real.is_empty() {
        real_table(&mut md, r);
    }
    let _ = writeln!(md, "\n## Real time\n");
    match r.realtime {
        Some(l) => {
            let _ = writeln!(
                md,
                "Case D at its peak, {} aircraft: {:.2} ms per decision step for the whole sector ({:.3} ms per aircraft), against a 12 s decision step (median of {}).",
                l.aircraft,
                l.ms_per_step,
                l.ms_per_aircraft(),
                eval::latency::REPEATS
            );
        }
        None => {
            let _ = writeln!(md, "Not measured.");
        }
    }
    stage_times(&mut md, r);
    md
}

/// Where this report's counting differs from the paper's, and how cells read.
fn conventions(md: &mut String, r: &Results<'_>) {
    let b = r.budget;
    let _ = writeln!(md, "## Conventions\n");
    let _ = writeln!(md, "| what | this report | the paper |\n|---|---|---|");
    let _ = writeln!(md, "| LOS detection (Tables V–VII) | `exact`: every pair, inside the step | `intruders-at-steps`: intruders only, at the 12 s instants (table \"What the paper's check misses\") |");
    let _ =
        writeln!(md, "| LOS unit | aircraft lost (did not reach their goal), pairs beside | aircraft lost |");
    let _ = writeln!(md, "| tested weights | those that played the last episode of the best {ROLLING_WINDOW}-episode rolling mean of training, before the update after it (`best.safetensors`; the latest while no full window was played) | the best model weights from training |");
    let _ = writeln!(
        md,
        "| rolling window (Table IV, figures, best weights) | {ROLLING_WINDOW} episodes | 150 |"
    );
    let _ = writeln!(md, "| convergence | first full window with mean {PERFECT_SCORE} | the same |");
    let _ = writeln!(md, "| intruders an agent sees | `reachable`: the paper's, plus any aircraft that could lose separation before the next decision | same path or meeting ahead |");
    let _ = writeln!(md, "| W1 of intent (Table IX) | both: `ordered-support` (ours) and `values-as-samples` (the paper's) | values as samples |");
    let _ = writeln!(md, "| PPO where the paper is silent | preset `{}` | preset `paper` (75 episodes an update, 8 epochs, minibatch 512, no clipping, Glorot) |", b.preset.name());
    let _ = writeln!(
        md,
        "| attention | `{}` (preset `{}`) | `authors`: unscaled, no query projection, tanh output |",
        b.preset.attention().name(),
        b.preset.name()
    );
    let _ = writeln!(
        md,
        "| LOS reward in training | {} (preset `{}`) | −1 |\n",
        b.preset.los_reward(),
        b.preset.name()
    );
    let _ = writeln!(md, "Cells are `mean ± std (median)` of the score (aircraft that reached their goal without a loss of separation).\n");
}

/// Tables IV–IX of the paper's case studies, each its own function.
fn paper_tables(md: &mut String, r: &Results<'_>) {
    table_iv(md, r);
    table_v(md, r);
    paper_check_table(md, r);
    shield_table(md, r);
    table_vi(md, r);
    table_vii(md, r);
    intent_tables(md, r);
}

/// Table IV: training episodes until convergence.
fn table_iv(md: &mut String, r: &Results<'_>) {
    let b = r.budget;
    let _ = writeln!(md, "## Table IV — training episodes until convergence ({ROLLING_WINDOW}-episode rolling mean = {PERFECT_SCORE})\n");
    let _ = writeln!(md, "| case | MAASA | D2MAV-A | MAASA best rolling mean | D2MAV-A best rolling mean | paper MAASA | paper D2MAV-A |\n|---|---|---|---|---|---|---|");
    for &case in &b.cases {
        let c = Condition::main(case);
        let mut conv = Vec::new();
        let mut best = Vec::new();
        for f in FRAMEWORKS {
            match r.curve(&c, f) {
                None => {
                    conv.push("not run".to_owned());
                    best.push("not run".to_owned());
                }
                Some(s) => {
                    conv.push(
                        first_convergence(s, ROLLING_WINDOW, PERFECT_SCORE)
                            .map_or(format!("not within {} ep.", s.len()), |e| (e + 1).to_string()),
                    );
                    let full = s.len() >= ROLLING_WINDOW;
                    let m = rolling_mean(s, ROLLING_WINDOW).into_iter().skip(if full {
                        ROLLING_WINDOW - 1
                    } else {
                        0
                    });
                    let m = m.fold(f64::NAN, f64::max);
                    best.push(if full {
                        format!("{m:.2}")
                    } else {
                        format!("{m:.2} (fewer than {ROLLING_WINDOW} ep.)")
                    });
                }
            }
        }
        let (pm, pd) = paper::convergence(case);
        let p = |x: Option<u64>| x.map_or("-".into(), |v| v.to_string());
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            case.label(),
            conv[0],
            conv[1],
            best[0],
            best[1],
            p(pm),
            p(pd)
        );
    }
}

/// Table V: test scores of the learned policies and the baselines.
fn table_v(md: &mut String, r: &Results<'_>) {
    let b = r.budget;
    let _ = writeln!(md, "\n## Table V — test scores (exact detection)\n");
    let _ = writeln!(md, "| case | MAASA | D2MAV-A | Random | Hold | Rule-based | MVP (speed) | paper MAASA | paper D2MAV-A | paper Random |\n|---|---|---|---|---|---|---|---|---|---|");
    for &case in &b.cases {
        let c = Condition::main(case);
        let mut row: Vec<String> = FRAMEWORKS.iter().map(|&f| r.learned_cell(&c, f, true)).collect();
        for t in Tested::BASELINES {
            row.push(
                r.find(&c, t, LosDetection::Exact)
                    .map_or("not run".into(), |t| format!("{}, {} aircraft lost", t.cell(), t.aircraft_lost)),
            );
        }
        let p = paper::test_scores(case);
        let _ = writeln!(md, "| {} | {} | {} | {} | {} |", case.label(), row.join(" | "), p[0], p[1], p[2]);
    }
}

/// What the paper's check misses: each tested policy under both detections.
fn paper_check_table(md: &mut String, r: &Results<'_>) {
    let b = r.budget;
    let _ = writeln!(md, "\n## What the paper's check misses — aircraft lost under each detection\n");
    let _ = writeln!(md, "The same test episodes flown twice: with the paper's check (`intruders-at-steps`, aircraft end only at a LOS it sees) and with exact detection. \
                         The difference is what a 12 s intruder-only check does not see.\n");
    let _ = writeln!(md, "| case | policy | score, paper's check | aircraft lost, paper's check | score, exact | aircraft lost, exact (pairs) |\n|---|---|---|---|---|---|");
    for &case in &b.cases {
        let c = Condition::main(case);
        for t in FRAMEWORKS.iter().map(|&f| Tested::Learned(f)).chain(Tested::BASELINES) {
            let (p, e) = (r.find(&c, t, LosDetection::IntrudersAtSteps), r.find(&c, t, LosDetection::Exact));
            if let (Some(p), Some(e)) = (p, e) {
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {} | {} | {} ({}) |",
                    case.label(),
                    t.key(),
                    p.cell(),
                    p.aircraft_lost,
                    e.cell(),
                    e.aircraft_lost,
                    e.los_pairs
                );
            }
        }
    }
}

/// Table VI: case C by number of models.
fn table_vi(md: &mut String, r: &Results<'_>) {
    let _ =
        writeln!(md, "\n## Table VI — case C, number of models (score; aircraft lost, exact detection)\n");
    let _ = writeln!(md, "| models | MAASA | D2MAV-A | paper MAASA | paper D2MAV-A |\n|---|---|---|---|---|");
    for (m, pm, pd) in paper::MODELS {
        let c = Condition { models: m, ..Condition::main(Case::C) };
        let _ = writeln!(
            md,
            "| {m} | {} | {} | {pm} | {pd} |",
            r.learned_cell(&c, Framework::Maasa, true),
            r.learned_cell(&c, Framework::D2mavA, true)
        );
    }
}

/// Table VII: case C by inter-arrival window.
fn table_vii(md: &mut String, r: &Results<'_>) {
    let _ = writeln!(md, "\n## Table VII — case C, inter-arrival window (exact detection)\n");
    let _ = writeln!(md, "| window | MAASA | D2MAV-A | paper MAASA | paper D2MAV-A |\n|---|---|---|---|---|");
    for (ia, pm, pd) in paper::WINDOWS {
        let c = Condition { interarrival_max: ia, ..Condition::main(Case::C) };
        let _ = writeln!(
            md,
            "| 3–{ia} min | {} | {} | {pm} | {pd} |",
            r.learned_cell(&c, Framework::Maasa, false),
            r.learned_cell(&c, Framework::D2mavA, false)
        );
    }
}

/// Tables VIII–IX: intent prediction.
fn intent_tables(md: &mut String, r: &Results<'_>) {
    let b = r.budget;
    let _ = writeln!(md, "\n## Tables VIII–IX — intent prediction (MAASA, 3 models)\n");
    let _ = writeln!(md, "| case | accuracy | paper | W1 predicted, values as samples | W1 uniform, values as samples | paper predicted | paper uniform | W1 predicted, ordered support | W1 uniform, ordered support |\n|---|---|---|---|---|---|---|---|---|");
    for &case in &b.cases {
        let t = r.find(&Condition::main(case), Tested::Learned(Framework::Maasa), LosDetection::Exact);
        let acc =
            t.and_then(|t| t.intent_accuracy).map_or("not run".into(), |a| format!("{:.1}%", 100.0 * a));
        let w = |x: Option<(f64, f64)>| x.map_or("not run".into(), |(m, s)| format!("{m:.3} ± {s:.3}"));
        let (paper_acc, paper_w, paper_u) = paper::intent(case);
        let (ours, theirs) = (t.and_then(|t| t.wasserstein), t.and_then(|t| t.wasserstein_paper));
        let _ = writeln!(
            md,
            "| {} | {acc} | {paper_acc} | {} | {} | {paper_w} | {paper_u} | {} | {} |",
            case.label(),
            w(theirs.map(|x| x.0)),
            w(theirs.map(|x| x.1)),
            w(ours.map(|x| x.0)),
            w(ours.map(|x| x.1)),
        );
    }
}

/// The real-airspace table: each sector's learned MAASA beside Hold, the
/// rule policy in its two sequencings, MVP and the planner's ceiling, on
/// the same test episodes.
fn real_table(md: &mut String, r: &Results<'_>) {
    let b = r.budget;
    let _ = writeln!(md, "\n## Real airspace — learned against the classical resolver and the planner's ceiling (exact detection)\n");
    let _ = writeln!(md, "Sectors of the real-airspace suite (`scenarios/data/real/`). MAASA trained {} episodes on each, seed {TRAIN_SEED}, with the `c10f1` recipe (preset `{}`, intruder rule `reachable`, kickstarted from the teacher `{}`: weight 10 falling linearly to 1 at episode 1,000, then kept), its best weights tested; every policy flies the same {} test episodes with the `reachable` rule. \
                     Cells: score mean ± std, aircraft lost, mean delay of the aircraft at their goal. \
                     The planner knows the whole episode's traffic in advance: a reference ceiling for speed-only control, not a policy an aircraft could fly.\n",
        b.real_episodes, b.preset.name(), super::plan::REAL_TEACHER, b.test_episodes);
    let _ = writeln!(md, "| sector | Hold | rule | shared rule | MVP | planner (arrivals unresolved) | MAASA | MAASA's best rolling mean (episode) | MAASA − MVP | MAASA / planner |\n|---|---|---|---|---|---|---|---|---|---|");
    for &sector in &b.real {
        let find =
            |t: Tested| r.real_cells.iter().find(|c| c.sector == sector && c.tested == t).map(|c| &c.result);
        let cell = |t: &RealResult| {
            format!("{:.2} ± {:.2}, {} lost, {:.0} s", t.mean, t.std, t.aircraft_lost, t.delay_s)
        };
        let mut row: Vec<String> = REAL_TESTED
            .iter()
            .map(|&t| match (find(t), t) {
                (None, _) => "not run".into(),
                (Some(x), Tested::Baseline(Baseline::Planner)) => {
                    format!("{} ({})", cell(x), x.unresolved.unwrap_or(0))
                }
                (Some(x), _) => cell(x),
            })
            .collect();
        let best = r.real_curves.iter().find(|(s, _)| *s == sector).and_then(|(_, scores)| {
            let full = scores.len() >= ROLLING_WINDOW;
            let means = rolling_mean(scores, ROLLING_WINDOW);
            let skip = if full { ROLLING_WINDOW - 1 } else { 0 };
            means.into_iter().enumerate().skip(skip).max_by(|x, y| x.1.total_cmp(&y.1))
        });
        row.push(best.map_or("not run".into(), |(i, m)| format!("{m:.2} ({})", i + 1)));
        let (learned, mvp, planner) = (
            find(Tested::Learned(Framework::Maasa)),
            find(Tested::Baseline(Baseline::Mvp)),
            find(Tested::Baseline(Baseline::Planner)),
        );
        row.push(learned.zip(mvp).map_or("—".into(), |(l, m)| format!("{:+.2}", l.mean - m.mean)));
        row.push(
            learned.zip(planner).map_or("—".into(), |(l, p)| format!("{:.0} %", 100.0 * l.mean / p.mean)),
        );
        let _ = writeln!(md, "| {} | {} |", sector.0, row.join(" | "));
    }
}

/// The machines the stages computed on, each with its count of stages when
/// there is more than one.
fn machines(r: &Results<'_>) -> String {
    machines_line(r.timings.iter().map(|(_, cost)| cost.as_ref().and_then(|c| c.machine.as_deref())))
}

/// [`machines`] over each stage's machine (`None`: not kept).
fn machines_line<'a>(stages: impl Iterator<Item = Option<&'a str>>) -> String {
    let mut seen: Vec<(&str, usize)> = Vec::new();
    for m in stages {
        let m = m.unwrap_or("a machine not kept");
        match seen.iter_mut().find(|(x, _)| *x == m) {
            Some((_, n)) => *n += 1,
            None => seen.push((m, 1)),
        }
    }
    match seen.as_slice() {
        [] => "Computed on no stage".to_owned(),
        [(m, _)] => format!("Computed on {m}"),
        _ => format!(
            "Computed on {}",
            seen.iter().map(|(m, n)| format!("{m} ({n} stages)")).collect::<Vec<_>>().join("; ")
        ),
    }
}

/// What each stage cost, so a budget can be sized from a measured run and a
/// cluster job from its longest stage.
fn stage_times(md: &mut String, r: &Results<'_>) {
    let _ = writeln!(md, "\n## Stage times\n");
    let _ = writeln!(md, "Seconds of the process that finished each stage (a training resumed after a kill counts only its last process; stages run side by side share the machine).\n");
    let _ = writeln!(md, "| training | episodes played | seconds | s per episode |\n|---|---|---|---|");
    let paper = r.curves.iter().map(|c| (Stage::Train(c.condition, c.framework), c.scores.len()));
    let real = r.real_curves.iter().map(|(s, scores)| (Stage::TrainReal(*s), scores.len()));
    for (stage, episodes) in paper.chain(real) {
        let seconds =
            r.timings.iter().find(|(s, _)| *s == stage).and_then(|(_, c)| c.as_ref()).map(|c| c.seconds);
        let (secs, per) = match seconds {
            Some(s) => (format!("{s:.1}"), format!("{:.2}", s / episodes.max(1) as f64)),
            None => ("not kept".into(), "-".into()),
        };
        let _ = writeln!(md, "| {} | {episodes} | {secs} | {per} |", stage.name());
    }
    let tests: Vec<f64> = r
        .timings
        .iter()
        .filter(|(s, _)| matches!(s, Stage::Test(..) | Stage::TestReal(..)))
        .filter_map(|(_, c)| c.as_ref())
        .map(|c| c.seconds)
        .collect();
    let total: f64 = r.timings.iter().filter_map(|(_, c)| c.as_ref()).map(|c| c.seconds).sum();
    let _ = writeln!(
        md,
        "\nTest cells: {} timed, {:.0} s in all (longest {:.0} s). All stages: {total:.0} s of compute.",
        tests.len(),
        tests.iter().sum::<f64>(),
        tests.iter().copied().fold(0.0, f64::max)
    );
}

/// Beyond the paper: each policy alone and under the runtime-assurance
/// shield (fallback MVP), on the same test episodes.
fn shield_table(md: &mut String, r: &Results<'_>) {
    let _ = writeln!(md, "\n## Runtime assurance — each policy alone and under the shield (fallback MVP)\n");
    let _ = writeln!(md, "The shield (`agents::Shield`, `eval --shield mvp`) predicts each aircraft's closest approach over 300 s under the proposed advisories and substitutes MVP's advisory where a LOS is predicted under the proposal and MVP's advisory is predicted to keep separation or to lose it later (substitution rule `{}`, the default). \
                         Same test episodes as above; aircraft lost under exact detection (pairs) and under the paper's check; delay is the mean per episode; \
                         LOS per flight hour under exact detection with its exact one-sided 95 % upper bound (`eval::safety`; `cargo xtask safety` flies as many flight hours as asked).\n", agents::Substitution::default().name());
    let _ = writeln!(md, "| case | policy | alone: score | alone: lost, exact (pairs) | shielded: score | shielded: lost, exact (pairs) | shielded: lost, paper's check | decisions overridden | delay alone / shielded, s | LOS per flight hour (≤ 95 % bound), alone / shielded |\n|---|---|---|---|---|---|---|---|---|---|");
    for &case in &r.budget.cases {
        let c = Condition::main(case);
        for t in FRAMEWORKS.iter().map(|&f| Tested::Learned(f)).chain(Tested::BASELINES) {
            let alone = r.find(&c, t, LosDetection::Exact);
            let shielded = r.find_guarded(&c, t, LosDetection::Exact, Guard::Shielded);
            let paper = r.find_guarded(&c, t, LosDetection::IntrudersAtSteps, Guard::Shielded);
            let (Some(a), Some(s)) = (alone, shielded) else { continue };
            let delay = |t: &TestResult| t.delay_s.map_or("-".to_owned(), |d| format!("{d:.0}"));
            let rate = |t: &TestResult| {
                t.los_rate().map_or("-".to_owned(), |r| {
                    format!("{:.2e} (≤ {:.2e})", r.per_flight_hour, r.upper_bound)
                })
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} ({}) | {} | {} ({}) | {} | {} | {} / {} | {} / {} |",
                case.label(),
                t.key(),
                a.cell(),
                a.aircraft_lost,
                a.los_pairs,
                s.cell(),
                s.aircraft_lost,
                s.los_pairs,
                paper.map_or("-".to_owned(), |p| p.aircraft_lost.to_string()),
                s.override_rate.map_or("-".to_owned(), |o| format!("{:.2} %", 100.0 * o)),
                delay(a),
                delay(s),
                rate(a),
                rate(s)
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{budget_note, machines_line, Case, Condition, Framework};

    #[test]
    fn only_a_main_setting_quotes_the_papers_convergence() {
        let short = vec![40.0; 700];
        let main = Condition::main(Case::C);
        assert_eq!(
            budget_note(&main, Framework::Maasa, &short),
            " — trained 700 ep., paper converged at 81539"
        );
        let one_model = Condition { models: 1, ..main };
        assert_eq!(budget_note(&one_model, Framework::Maasa, &short), " — trained 700 ep., not converged");
        let window = Condition { interarrival_max: 8.0, ..main };
        assert_eq!(budget_note(&window, Framework::D2mavA, &short), " — trained 700 ep., not converged");
        assert_eq!(budget_note(&one_model, Framework::Maasa, &[50.0; 150]), "");
    }

    #[test]
    fn one_machine_is_named_once_and_several_with_their_stage_counts() {
        assert_eq!(
            machines_line([Some("X, 2 threads, AVX2+FMA"); 3].into_iter()),
            "Computed on X, 2 threads, AVX2+FMA"
        );
        assert_eq!(
            machines_line([Some("X"), None, Some("Y"), Some("X")].into_iter()),
            "Computed on X (2 stages); a machine not kept (1 stages); Y (1 stages)"
        );
    }
}
