//! The delay reward against the same recipe without it, alone and under
//! the MVP shield.

use super::cells::{median, of, test_cell};
use super::records::{get, Baselines, Record, Run};
use anyhow::Result;
use std::fmt::Write as _;

/// How a run's best weights were flown in a test: alone, or under the MVP
/// shield (`test-shield-mvp.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Flown {
    Alone,
    UnderMvpShield,
}

impl Flown {
    fn test(self, run: &Run) -> Option<&Record> {
        match self {
            Flown::Alone => run.test.as_ref(),
            Flown::UnderMvpShield => run.shielded.get("mvp"),
        }
    }
}

/// The recipe with a delay reward against the same recipe, seed and budget
/// without one, flown alone or under the MVP shield: score, aircraft lost
/// and mean delay for each delay reward tried (a column each, weakest
/// first), beside MVP's, and a summary line for each.
pub(super) fn delay_table(runs: &[Run], b: &Baselines<'_>, flown: Flown) -> Result<String> {
    let (warn, warn_dir) = b.warn;
    let recipe = |r: &&Run| r.recipe.is_some() && r.maasa() && r.test.is_some();
    let mut weights: Vec<f64> =
        runs.iter().filter(recipe).map(|r| r.delay_reward).filter(|&w| w != 0.0).collect();
    if weights.is_empty() {
        return Ok(String::new());
    }
    weights.sort_by(|a, b| b.total_cmp(a));
    weights.dedup();
    let minus = |w: f64| w.to_string().replace('-', "−");
    let without = match flown {
        Flown::Alone => "no delay reward",
        Flown::UnderMvpShield => "under the MVP shield, no delay reward",
    };
    let mut md = format!("| sector | teacher | seed | episodes | MVP: score, lost, delay s | {without} |");
    for &w in &weights {
        let _ = write!(md, " delay reward {} a minute |", minus(w));
    }
    let _ = writeln!(md, "\n|{}", "---|".repeat(6 + weights.len()));
    // Each (sector, teacher, seed, budget) with a delay-reward run.
    let mut keys: Vec<(&str, &str, u64, u64)> = runs
        .iter()
        .filter(recipe)
        .filter(|r| r.delay_reward != 0.0)
        .map(|r| (r.sector.as_str(), r.recipe.as_deref().unwrap_or_default(), r.seed, r.episodes))
        .collect();
    keys.sort_unstable();
    keys.dedup();
    for (s, teacher, seed, episodes) in keys {
        let cell = |w: f64| -> Result<String> {
            let run = runs.iter().filter(recipe).find(|r| {
                (r.sector.as_str(), r.recipe.as_deref(), r.seed, r.episodes, r.delay_reward)
                    == (s, Some(teacher), seed, episodes, w)
            });
            run.and_then(|r| flown.test(r)).map_or(Ok("—".into()), test_cell)
        };
        let mvp = get(warn, warn_dir, &format!("{s}-mvp-reachable"))?;
        let _ =
            write!(md, "| {s} | {teacher} | {seed} | {episodes} | {} | {} |", test_cell(mvp)?, cell(0.0)?);
        for &w in &weights {
            let _ = write!(md, " {} |", cell(w)?);
        }
        md.push('\n');
    }
    for &w in &weights {
        let with: Vec<&Run> = runs.iter().filter(recipe).filter(|r| r.delay_reward == w).collect();
        let _ = write!(md, "\n{}", delay_summary(minus(w), &with, runs, b, flown)?);
    }
    Ok(md)
}

/// The summary line of one delay reward's runs, flown as `flown`: against
/// MVP alone and the rule (under the MVP shield too where they are), and
/// against the same recipe, seed and budget without the term.
pub(super) fn delay_summary(
    weight: String,
    with: &[&Run],
    runs: &[Run],
    b: &Baselines<'_>,
    flown: Flown,
) -> Result<String> {
    let ((base, base_dir), (warn, warn_dir)) = (b.base, b.warn);
    let (rule_stem, opening, rule_name) = match flown {
        Flown::Alone => ("rule", format!("At {weight} a minute"), "the rule's"),
        Flown::UnderMvpShield => (
            "rule-shield-mvp",
            format!("Under the MVP shield at {weight} a minute"),
            "the rule's under the shield",
        ),
    };
    let (mut runs_flown, mut no_later, mut over_mvp, mut over_rule, mut all_three) = (0, 0, 0, 0, 0);
    let (mut d_score, mut d_delay) = (Vec::new(), Vec::new());
    let mut sectors = std::collections::BTreeSet::new();
    for run in with {
        let Some(test) = flown.test(run) else { continue };
        runs_flown += 1;
        let s = run.sector.as_str();
        sectors.insert(s);
        let mvp = get(warn, warn_dir, &format!("{s}-mvp-reachable"))?;
        let rule = get(base, base_dir, &format!("{s}-{rule_stem}"))?;
        let (score, delay) = (test.num("/mean_score")?, test.num("/mean_delay_s")?);
        let late = delay > mvp.num("/mean_delay_s")?;
        let (below_mvp, below_rule) = (score < mvp.num("/mean_score")?, score < rule.num("/mean_score")?);
        no_later += usize::from(!late);
        over_mvp += usize::from(!below_mvp);
        over_rule += usize::from(!below_rule);
        all_three += usize::from(!late && !below_mvp && !below_rule);
        let without = runs.iter().find(|r| {
            r.maasa()
                && r.delay_reward == 0.0
                && (r.sector.as_str(), &r.recipe, r.seed, r.episodes)
                    == (s, &run.recipe, run.seed, run.episodes)
        });
        if let Some(t) = without.and_then(|r| flown.test(r)) {
            d_score.push(score - t.num("/mean_score")?);
            d_delay.push(delay - t.num("/mean_delay_s")?);
        }
    }
    let paired = if d_score.is_empty() {
        String::new()
    } else {
        format!(
            "; against the same run without it ({}), a median change of {:+.2} in score and {:+.1} s in delay",
            of(d_score.len(), "run"),
            median(d_score),
            median(d_delay)
        )
    };
    Ok(format!(
        "{opening}, over {} on {}: mean delay no longer than MVP's on {no_later}, \
         score ≥ MVP's on {over_mvp} and ≥ {rule_name} on {over_rule}, all three on {all_three}{paired}.\n",
        of(runs_flown, "run"),
        of(sectors.len(), "sector")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;
    use std::path::{Path, PathBuf};

    fn record(score: f64, delay: f64) -> Record {
        let value = serde_json::json!({ "mean_score": score, "mean_delay_s": delay, "aircraft_lost": 0 });
        Record { path: PathBuf::from("r.json"), value }
    }

    fn run(sector: &str, delay_reward: f64, alone: (f64, f64), shielded: (f64, f64)) -> Run {
        Run {
            name: format!("{sector}-{delay_reward}"),
            sector: sector.into(),
            seed: 1,
            episodes: 1000,
            intruders: "reachable".into(),
            kickstarted: true,
            recipe: Some("shielded-rule-shared".into()),
            framework: "maasa".into(),
            delay_reward,
            shielded: BTreeMap::from([("mvp".to_owned(), record(shielded.0, shielded.1))]),
            greedy: None,
            scores: Vec::new(),
            best: record(0.0, 0.0),
            test: Some(record(alone.0, alone.1)),
        }
    }

    /// Two sectors, MVP at 40.0 and 8 s on both, the rule at 41.0 (42.0
    /// under the shield): on `a` the −5 run (42.0, 6 s) meets all three
    /// alone; on `b` (40.5, 5 s) it is under the rule. Shielded, `a` (43.0,
    /// 9 s) is late, `b` (42.5, 7 s) meets all three. Against the runs
    /// without the term (41.0, 20 s; 41.5, 15 s): score +1.0 and −1.0,
    /// median 0.0; delay −14 and −10 s, median −12.
    #[test]
    fn the_delay_summary_counts_by_hand() {
        let mut warn = BTreeMap::new();
        let mut base = BTreeMap::new();
        for s in ["a", "b"] {
            warn.insert(format!("{s}-mvp-reachable"), record(40.0, 8.0));
            base.insert(format!("{s}-rule"), record(41.0, 30.0));
            base.insert(format!("{s}-rule-shield-mvp"), record(42.0, 30.0));
        }
        let (plan, dir) = (BTreeMap::new(), Path::new("records"));
        let b = Baselines { base: (&base, dir), warn: (&warn, dir), plan: (&plan, dir) };
        let runs = vec![
            run("a", 0.0, (41.0, 20.0), (42.0, 20.0)),
            run("a", -5.0, (42.0, 6.0), (43.0, 9.0)),
            run("b", 0.0, (41.5, 15.0), (42.0, 15.0)),
            run("b", -5.0, (40.5, 5.0), (42.5, 7.0)),
        ];
        let with: Vec<&Run> = runs.iter().filter(|r| r.delay_reward == -5.0).collect();
        assert_eq!(
            delay_summary("−5".into(), &with, &runs, &b, Flown::Alone).unwrap(),
            "At −5 a minute, over 2 runs on 2 sectors: mean delay no longer than MVP's on 2, \
             score ≥ MVP's on 2 and ≥ the rule's on 1, all three on 1; against the same run without it (2 runs), \
             a median change of +0.00 in score and -12.0 s in delay.\n"
        );
        assert_eq!(
            delay_summary("−5".into(), &with, &runs, &b, Flown::UnderMvpShield).unwrap(),
            "Under the MVP shield at −5 a minute, over 2 runs on 2 sectors: mean delay no longer than MVP's on 1, \
             score ≥ MVP's on 2 and ≥ the rule's under the shield on 2, all three on 1; against the same run without it (2 runs), \
             a median change of +0.75 in score and -9.5 s in delay.\n"
        );
    }
}
