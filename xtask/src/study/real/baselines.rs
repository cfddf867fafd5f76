//! Every sector's baselines, the two rules' sequencings and the warning
//! times under the three intruder rules.

use super::cells::test_cell;
use super::records::{get, Baselines, Record};
use anyhow::Result;
use std::fmt::Write as _;

/// The intruder rules the warning records compare, in column order.
pub(super) const RULES: [&str; 3] = ["paper", "reachable", "zones"];

/// Every sector's baselines and the planner.
pub(super) fn baselines_table(sectors: &[String], b: &Baselines<'_>) -> Result<String> {
    let ((base, base_dir), (warn, warn_dir), (plan, _)) = (b.base, b.warn, b.plan);
    let mut md = String::from(
        "| sector | Hold | Random | rule | MVP | rule under the MVP shield | planner | MVP lost | planner lost (unresolved) | MVP / planner delay, s |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in sectors {
        let hold = get(warn, warn_dir, &format!("{s}-hold-reachable"))?;
        let mvp = get(warn, warn_dir, &format!("{s}-mvp-reachable"))?;
        let random = get(base, base_dir, &format!("{s}-random"))?;
        let rule = get(base, base_dir, &format!("{s}-rule"))?;
        let planner = match plan.get(&format!("{s}-planner")) {
            Some(p) => [
                format!("{:.2}", p.num("/mean_score")?),
                format!("{} ({})", p.count("/aircraft_lost")?, p.count("/unresolved")?),
                format!("{:.0}", p.num("/mean_delay_s")?),
            ],
            None => ["—".into(), "—".into(), "—".into()],
        };
        let shielded_rule = match base.get(&format!("{s}-rule-shield-mvp")) {
            Some(r) => format!("{:.2}", r.num("/mean_score")?),
            None => "—".into(),
        };
        let _ = writeln!(
            md,
            "| {s} | {:.2} | {:.2} | {:.2} | {:.2} | {shielded_rule} | {} | {} | {} | {:.0} / {} |",
            hold.num("/mean_score")?,
            random.num("/mean_score")?,
            rule.num("/mean_score")?,
            mvp.num("/mean_score")?,
            planner[0],
            mvp.count("/aircraft_lost")?,
            planner[1],
            mvp.num("/mean_delay_s")?,
            planner[2],
        );
    }
    Ok(md)
}

/// The rule's two sequencings ([`agents::Sequencing`]), alone and under the
/// MVP shield, beside MVP: score, aircraft lost and delay, with a summary
/// line counted from the rows.
pub(super) fn sequencing_table(sectors: &[String], b: &Baselines<'_>) -> Result<String> {
    let ((base, base_dir), (warn, warn_dir)) = (b.base, b.warn);
    let mut md = String::from(
        "| sector | rule: score, lost, delay s | shared | rule under the MVP shield | shared under the MVP shield | MVP |\n\
         |---|---|---|---|---|---|\n",
    );
    let (mut better, mut sooner, mut better_shielded, mut sooner_shielded) = (0, 0, 0, 0);
    for s in sectors {
        let record = |stem: &str| get(base, base_dir, &format!("{s}-{stem}"));
        let (rule, shared) = (record("rule")?, record("rule-shared")?);
        let (rule_shielded, shared_shielded) =
            (record("rule-shield-mvp")?, record("rule-shared-shield-mvp")?);
        let mvp = get(warn, warn_dir, &format!("{s}-mvp-reachable"))?;
        let at_least = |a: &Record, b: &Record, p: &str| -> Result<bool> { Ok(a.num(p)? >= b.num(p)?) };
        better += usize::from(at_least(shared, rule, "/mean_score")?);
        sooner += usize::from(at_least(rule, shared, "/mean_delay_s")?);
        better_shielded += usize::from(at_least(shared_shielded, rule_shielded, "/mean_score")?);
        sooner_shielded += usize::from(at_least(rule_shielded, shared_shielded, "/mean_delay_s")?);
        let _ = writeln!(
            md,
            "| {s} | {} | {} | {} | {} | {} |",
            test_cell(rule)?,
            test_cell(shared)?,
            test_cell(rule_shielded)?,
            test_cell(shared_shielded)?,
            test_cell(mvp)?,
        );
    }
    let n = sectors.len();
    let _ = writeln!(
        md,
        "\nOver the {n} sectors, the shared rule scores at least the rule's on {better}, with a mean delay no longer on {sooner}; \
         under the MVP shield, at least on {better_shielded}, no longer on {sooner_shielded}."
    );
    Ok(md)
}

/// Hold's losses by warning time under each intruder rule, and MVP's score under each.
pub(super) fn warnings_table(sectors: &[String], b: &Baselines<'_>) -> Result<String> {
    let (warn, warn_dir) = b.warn;
    let mut md = String::from(
        "| sector | LOS pairs | both airborne ≥ 3 min | late, paper | late, reachable | late, zones | MVP: paper / reachable / zones |\n\
         |---|---|---|---|---|---|---|\n",
    );
    let (mut late_total, mut long_total, mut pairs_total) = ([0u64; 3], 0, 0);
    for s in sectors {
        let zones = get(warn, warn_dir, &format!("{s}-hold-zones"))?;
        let mut late = [0u64; 3];
        let mut mvp = Vec::new();
        for (i, r) in RULES.iter().enumerate() {
            late[i] = get(warn, warn_dir, &format!("{s}-hold-{r}"))?.count("/warnings/late")?;
            late_total[i] += late[i];
            mvp.push(format!("{:.2}", get(warn, warn_dir, &format!("{s}-mvp-{r}"))?.num("/mean_score")?));
        }
        let (pairs, long) = (zones.count("/warnings/losses")?, zones.count("/warnings/airborne_long")?);
        pairs_total += pairs;
        long_total += long;
        let _ = writeln!(
            md,
            "| {s} | {pairs} | {long} | {} | {} | {} | {} |",
            late[0],
            late[1],
            late[2],
            mvp.join(" / ")
        );
    }
    let share = |n: u64| format!("{n} ({:.1} %)", 100.0 * n as f64 / long_total.max(1) as f64);
    let _ = writeln!(
        md,
        "| all | {pairs_total} | {long_total} | {} | {} | **{}** | |",
        share(late_total[0]),
        share(late_total[1]),
        late_total[2]
    );
    Ok(md)
}
