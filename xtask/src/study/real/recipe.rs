//! The real profile's recipe on every sector, a table a teacher, with the
//! summary lines counted from its rows.

use super::cells::{median, score_lost, signed, test_cell};
use super::records::{get, Baselines, Record, Run};
use anyhow::Result;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The teachers whose runs get a recipe table, in the document's order.
pub(super) const RECIPE_TEACHERS: [&str; 3] = ["rule", "shielded-rule", "shielded-rule-shared"];

/// The recipe taught by each of [`RECIPE_TEACHERS`], a table each (the
/// paper's rewards alone: runs with a delay reward are [`super::delay::delay_table`]'s).
pub(super) fn recipe_tables(runs: &[Run], b: &Baselines<'_>) -> Result<String> {
    let mut md = String::new();
    for teacher in RECIPE_TEACHERS {
        let taught: Vec<&Run> = runs
            .iter()
            .filter(|r| r.recipe.as_deref() == Some(teacher) && r.maasa() && r.delay_reward == 0.0)
            .collect();
        if !taught.is_empty() {
            let _ = writeln!(md, "Taught by `{teacher}`:\n");
            md.push_str(&recipe_table(&taught, b)?);
            md.push('\n');
        }
    }
    Ok(md)
}

/// One recipe run's standing, for the summary line.
#[derive(Debug, Clone, Copy)]
struct Standing {
    /// The run's training budget, episodes.
    episodes: u64,
    minus_mvp: f64,
    minus_rule: f64,
    /// − the rule with shared sequencing (NaN without its record).
    minus_shared_rule: f64,
    /// MVP's mean delay − the run's: at least 0 where it is no worse.
    mvp_minus_delay: f64,
    of_planner: f64,
    minus_shielded_rule: f64,
    /// − the shared rule under the MVP shield (NaN without its record).
    minus_shielded_shared_rule: f64,
    /// The run under the MVP shield − the rule under the MVP shield.
    shielded_minus_shielded_rule: f64,
    /// Aircraft lost: the fewer of the run alone and MVP alone − the run
    /// under the MVP shield (at least 0 where the shield made neither part worse).
    shield_no_worse: f64,
    /// Aircraft lost: the planner − the run under the MVP shield.
    planner_minus_shielded_lost: f64,
}

/// The recipe on every sector it was tested on, against the baselines and
/// the planner, alone and shielded, with a summary line counted from the
/// rows (one row per run; the summary takes each sector's median seed and
/// its worst, at the shortest budget the sector was trained on).
fn recipe_table(runs: &[&Run], b: &Baselines<'_>) -> Result<String> {
    let ((base, base_dir), (warn, warn_dir), (plan, plan_dir)) = (b.base, b.warn, b.plan);
    let mut md = String::from(
        "| sector | seed | episodes | MAASA: score, lost, delay s | − MVP | − rule | − rule under the MVP shield | − shared rule under the MVP shield | / planner | greedy: score, lost | shielded by MVP: score, lost | shielded by the rule: score, lost | planner lost |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    // NaN where a record is missing: it then counts for no side.
    let mut by_sector: BTreeMap<&str, Vec<Standing>> = BTreeMap::new();
    for run in runs {
        let Some(test) = &run.test else { continue };
        let s = run.sector.as_str();
        let learned = test.num("/mean_score")?;
        let mvp_record = get(warn, warn_dir, &format!("{s}-mvp-reachable"))?;
        let mvp = mvp_record.num("/mean_score")?;
        let rule = get(base, base_dir, &format!("{s}-rule"))?.num("/mean_score")?;
        // A baseline's score, NaN without its record (it then counts for no side).
        let score_or_nan = |stem: &str| -> Result<f64> {
            base.get(&format!("{s}-{stem}")).map_or(Ok(f64::NAN), |r| r.num("/mean_score"))
        };
        let shared_rule = score_or_nan("rule-shared")?;
        let planner = get(plan, plan_dir, &format!("{s}-planner"))?;
        let ceiling = planner.num("/mean_score")?;
        let shielded = |fallback: &str| score_lost(run.shielded.get(fallback));
        let shielded_rule = score_or_nan("rule-shield-mvp")?;
        let shielded_shared_rule = score_or_nan("rule-shared-shield-mvp")?;
        let (learned_shielded, shielded_lost) = match run.shielded.get("mvp") {
            Some(r) => (r.num("/mean_score")?, r.count("/aircraft_lost")? as f64),
            None => (f64::NAN, f64::NAN),
        };
        let lost = |r: &Record| -> Result<f64> { Ok(r.count("/aircraft_lost")? as f64) };
        by_sector.entry(s).or_default().push(Standing {
            episodes: run.episodes,
            minus_mvp: learned - mvp,
            minus_rule: learned - rule,
            minus_shared_rule: learned - shared_rule,
            mvp_minus_delay: mvp_record.num("/mean_delay_s")? - test.num("/mean_delay_s")?,
            of_planner: learned / ceiling,
            minus_shielded_rule: learned - shielded_rule,
            minus_shielded_shared_rule: learned - shielded_shared_rule,
            shielded_minus_shielded_rule: learned_shielded - shielded_rule,
            shield_no_worse: lost(test)?.min(lost(mvp_record)?) - shielded_lost,
            planner_minus_shielded_lost: lost(planner)? - shielded_lost,
        });
        let _ = writeln!(
            md,
            "| {s} | {} | {} | {} | {:+.2} | {:+.2} | {:+.2} | {} | {:.0} % | {} | {} | {} | {} |",
            run.seed,
            run.episodes,
            test_cell(test)?,
            learned - mvp,
            learned - rule,
            learned - shielded_rule,
            signed(learned - shielded_shared_rule),
            100.0 * learned / ceiling,
            score_lost(run.greedy.as_ref())?,
            shielded("mvp")?,
            shielded("rule")?,
            planner.count("/aircraft_lost")?,
        );
    }
    if let Some(line) = summary(&by_sector, Budget::Shortest) {
        let _ = writeln!(md, "\n{line}");
    }
    let budgets =
        |runs: &Vec<Standing>| runs.iter().map(|r| r.episodes).collect::<std::collections::BTreeSet<_>>();
    if by_sector.values().any(|runs| budgets(runs).len() > 1) {
        if let Some(line) = summary(&by_sector, Budget::Longest) {
            let _ = writeln!(md, "\n{line}");
        }
    }
    Ok(md)
}

/// Which of a sector's training budgets its summary standing is taken at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Budget {
    /// The shortest it was trained on: the recipe's one budget where every
    /// sector has it.
    Shortest,
    /// The longest it was trained on: what the sector reached within the
    /// budgets tried (not the best of them).
    Longest,
}

impl Budget {
    fn name(self) -> &'static str {
        match self {
            Budget::Shortest => "shortest",
            Budget::Longest => "longest",
        }
    }
}

/// The summary line over sectors (`None` with no sector). A sector stands
/// by its runs at one of its budgets: their median seed, and, where some
/// sector has more than one seed there, their worst beside it.
fn summary(by_sector: &BTreeMap<&str, Vec<Standing>>, budget: Budget) -> Option<String> {
    if by_sector.is_empty() {
        return None;
    }
    let seeds: Vec<Vec<Standing>> = by_sector
        .values()
        .map(|runs| {
            let budgets = runs.iter().map(|r| r.episodes);
            let at = match budget {
                Budget::Shortest => budgets.min(),
                Budget::Longest => budgets.max(),
            };
            runs.iter().filter(|r| Some(r.episodes) == at).copied().collect()
        })
        .collect();
    let most = seeds.iter().map(Vec::len).max().unwrap_or(0);
    // Per sector, its median seed's or its worst seed's value of `field`
    // (NaN where a record is missing: it then counts for no side).
    let of = |field: fn(&Standing) -> f64, worst: bool| -> Vec<f64> {
        seeds
            .iter()
            .map(|runs| {
                let v: Vec<f64> = runs.iter().map(field).collect();
                if !worst {
                    median(v)
                } else if v.iter().any(|x| x.is_nan()) {
                    f64::NAN
                } else {
                    v.into_iter().fold(f64::INFINITY, f64::min)
                }
            })
            .collect()
    };
    // "k of n": n the sectors where the measure has its records.
    let count = |v: Vec<f64>| {
        let measured = v.iter().filter(|x| !x.is_nan()).count();
        let k = v.iter().filter(|&&x| x >= 0.0).count();
        if measured == v.len() {
            k.to_string()
        } else {
            format!("{k} of the {measured} measured")
        }
    };
    let at_least = |field: fn(&Standing) -> f64| {
        let median_seed = count(of(field, false));
        if most > 1 {
            format!("{median_seed} (worst seed: {})", count(of(field, true)))
        } else {
            median_seed
        }
    };
    let at = budget.name();
    let which = if most > 1 {
        format!("each sector's median seed, up to {most} a sector, at its {at} budget")
    } else {
        format!("one seed a sector, at its {at} budget")
    };
    Some(format!(
        "Over the {} ({which}): MAASA ≥ MVP on {}, ≥ the rule on {}, ≥ the shared rule on {}, \
         ≥ the rule under the MVP shield on {}, ≥ the shared rule under it on {}; under the MVP shield itself, ≥ the rule under it on {}, \
         losing no more aircraft than alone and than MVP alone on {} and no more than the planner on {}; \
         mean delay no longer than MVP's on {}; median MAASA / planner {:.0} %.",
        if by_sector.len() == 1 { "one sector".to_string() } else { format!("{} sectors", by_sector.len()) },
        at_least(|r| r.minus_mvp),
        at_least(|r| r.minus_rule),
        at_least(|r| r.minus_shared_rule),
        at_least(|r| r.minus_shielded_rule),
        at_least(|r| r.minus_shielded_shared_rule),
        at_least(|r| r.shielded_minus_shielded_rule),
        at_least(|r| r.shield_no_worse),
        at_least(|r| r.planner_minus_shielded_lost),
        at_least(|r| r.mvp_minus_delay),
        100.0 * median(of(|r| r.of_planner, false))
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn standing(minus_mvp: f64, minus_rule: f64, of_planner: f64, shielded: f64) -> Standing {
        Standing {
            episodes: 1000,
            minus_mvp,
            minus_rule,
            minus_shared_rule: minus_rule - 2.0,
            mvp_minus_delay: -minus_rule,
            of_planner,
            minus_shielded_rule: minus_rule - 1.0,
            minus_shielded_shared_rule: minus_rule - 1.5,
            shielded_minus_shielded_rule: shielded,
            shield_no_worse: shielded,
            planner_minus_shielded_lost: -shielded,
        }
    }

    /// By hand: sector a's median of two seeds is their mean (−0.5 − MVP:
    /// below; +1.0 − rule: above; 0.93 of the planner; its shielded
    /// standing missing on one seed, so NaN: not measured), its worst seed
    /// the lower (−1.5, +0.5); a third run of a, on a longer budget, is
    /// left out at the shortest budgets; b's one run is level with MVP (≥ counts a tie) and below
    /// the rule; c is above everything but its delay. The shared rule is
    /// 2 above the rule (only c beats it), 1.5 under the MVP shield (only
    /// c, and a's longer run, beat it), each delay above MVP's by the
    /// standing against the rule (only b's is shorter). The shielded
    /// aircraft counts follow the shielded standing: no worse than either
    /// part where it is ≥ 0 (c), no worse than the planner where it is ≤ 0
    /// (b). Medians of planner shares 0.93, 0.97, 1.0: 97 %.
    #[test]
    fn the_summary_counts_each_sectors_median_and_worst_seed() {
        let mut by_sector = BTreeMap::new();
        let longer = Standing { episodes: 2000, ..standing(9.0, 9.0, 9.0, 9.0) };
        by_sector
            .insert("a", vec![standing(-1.5, 0.5, 0.92, f64::NAN), standing(0.5, 1.5, 0.94, 0.2), longer]);
        by_sector.insert("b", vec![standing(0.0, -0.25, 0.97, -0.1)]);
        by_sector.insert("c", vec![standing(2.0, 3.0, 1.0, 0.3)]);
        assert_eq!(
            summary(&by_sector, Budget::Shortest).unwrap(),
            "Over the 3 sectors (each sector's median seed, up to 2 a sector, at its shortest budget): \
             MAASA ≥ MVP on 2 (worst seed: 2), ≥ the rule on 2 (worst seed: 2), ≥ the shared rule on 1 (worst seed: 1), \
             ≥ the rule under the MVP shield on 2 (worst seed: 1), ≥ the shared rule under it on 1 (worst seed: 1); \
             under the MVP shield itself, ≥ the rule under it on 1 of the 2 measured (worst seed: 1 of the 2 measured), \
             losing no more aircraft than alone and than MVP alone on 1 of the 2 measured (worst seed: 1 of the 2 measured) \
             and no more than the planner on 1 of the 2 measured (worst seed: 1 of the 2 measured); \
             mean delay no longer than MVP's on 1 (worst seed: 1); median MAASA / planner 97 %."
        );
        // At the longest budgets a stands by its one 2,000-episode run (+9
        // everywhere, 9.0 of the planner): planner shares 0.97, 1.0, 9.0.
        assert_eq!(
            summary(&by_sector, Budget::Longest).unwrap(),
            "Over the 3 sectors (one seed a sector, at its longest budget): MAASA ≥ MVP on 3, ≥ the rule on 2, \
             ≥ the shared rule on 2, ≥ the rule under the MVP shield on 2, ≥ the shared rule under it on 2; under the MVP shield itself, ≥ the rule under it on 2, \
             losing no more aircraft than alone and than MVP alone on 2 and no more than the planner on 1; \
             mean delay no longer than MVP's on 1; median MAASA / planner 100 %."
        );
        by_sector.remove("a");
        assert_eq!(
            summary(&by_sector, Budget::Shortest).unwrap(),
            "Over the 2 sectors (one seed a sector, at its shortest budget): MAASA ≥ MVP on 2, ≥ the rule on 1, \
             ≥ the shared rule on 1, ≥ the rule under the MVP shield on 1, ≥ the shared rule under it on 1; under the MVP shield itself, ≥ the rule under it on 1, \
             losing no more aircraft than alone and than MVP alone on 1 and no more than the planner on 1; \
             mean delay no longer than MVP's on 1; median MAASA / planner 98 %."
        );
        assert_eq!(summary(&BTreeMap::new(), Budget::Shortest), None);
    }
}
