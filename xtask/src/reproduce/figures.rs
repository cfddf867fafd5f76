//! The report's figures: Fig. 4 (aircraft airborne), Fig. 5 (learning
//! curves, one rolling window) and Fig. 6 (LOS by number of models).

use super::plan::{Case, Condition, Tested, FRAMEWORKS};
use super::report::Results;
use crate::write;
use agents::{EnvConfig, Policy, RulePolicy};
use airspace::LosDetection;
use anyhow::Result;
use eval::curves::{rolling_mean, ROLLING_WINDOW};
use eval::plots::{bar_chart, line_chart, Series};
use eval::TEST_SEED_BASE;
use learning::Framework;
use std::path::Path;

/// Draws every figure into `dir`; returns their stems, relative to `dir`'s parent, in report order.
pub fn draw(dir: &Path, r: &Results<'_>) -> Result<Vec<String>> {
    let mut stems = Vec::new();
    for &case in &r.budget.cases {
        let c = Condition::main(case);
        let series: Vec<Series<'_>> = FRAMEWORKS
            .iter()
            .filter_map(|&f| {
                let s = r.curve(&c, f)?;
                let points =
                    rolling_mean(s, ROLLING_WINDOW).into_iter().enumerate().map(|(i, v)| (i as f64 + 1.0, v));
                Some(Series { name: f.name(), points: points.collect() })
            })
            .collect();
        let stem = format!("fig5-learning-{}", case.key());
        let title = format!("Case {}: training score, {ROLLING_WINDOW}-episode rolling mean", case.label());
        write::figure(&dir.join(&stem), &line_chart(&title, "training episode", "score", &series)?)?;
        stems.push(stem);
    }

    let mut airborne = Vec::new();
    for &case in &r.budget.cases {
        let mut env = agents::Env::new(scenarios::Scenario::builtin(case.key())?, EnvConfig::default())?;
        let nominal = env.scenario().performance.speed_initial;
        let mut rule: Vec<Box<dyn Policy>> =
            (0..3).map(|_| Box::new(RulePolicy::new(nominal)) as Box<dyn Policy>).collect();
        let rec = agents::record_episode(&mut env, &mut rule, TEST_SEED_BASE);
        airborne.push((
            case.label(),
            rec.steps.iter().map(|s| (s.time / 60.0, s.aircraft.len() as f64)).collect::<Vec<_>>(),
        ));
    }
    let series: Vec<Series<'_>> =
        airborne.iter().map(|(n, p)| Series { name: n, points: p.clone() }).collect();
    let title = "Aircraft in the sector (rule-based controller, one episode)";
    write::figure(&dir.join("fig4-airborne"), &line_chart(title, "minutes", "aircraft", &series)?)?;
    stems.push("fig4-airborne".into());

    let mut bars = Vec::new();
    for m in [1, 3, 5] {
        let c = Condition { models: m, ..Condition::main(Case::C) };
        for (label, f) in [("MAASA", Framework::Maasa), ("D2MAV-A", Framework::D2mavA)] {
            if let Some(t) = r.find(&c, Tested::Learned(f), LosDetection::Exact) {
                bars.push((format!("{label} {m}m"), t.aircraft_lost as f64));
            }
        }
    }
    if !bars.is_empty() {
        let title = "Case C: aircraft lost in test, by number of models";
        write::figure(&dir.join("fig6-los-models"), &bar_chart(title, "aircraft lost", &bars)?)?;
        stems.push("fig6-los-models".into());
    }
    Ok(stems)
}
