//! D2MAV-A against MAASA on the recipe, pair by pair.

use super::cells::{median, score_lost, test_cell};
use super::records::{get, Baselines, Run};
use anyhow::Result;
use std::fmt::Write as _;

/// D2MAV-A against MAASA on the recipe: each D2MAV-A run beside the MAASA
/// run of the same sector, teacher, seed and budget (the paper's rewards),
/// alone and under the MVP shield.
pub(super) fn framework_table(runs: &[Run], b: &Baselines<'_>) -> Result<String> {
    let ((warn, warn_dir), (plan, plan_dir)) = (b.warn, b.plan);
    let recipe = |r: &&Run| r.recipe.is_some() && r.delay_reward == 0.0 && r.test.is_some();
    let pairs: Vec<(&Run, &Run)> = runs
        .iter()
        .filter(recipe)
        .filter(|r| !r.maasa())
        .filter_map(|d| {
            let key = (&d.sector, &d.recipe, d.seed, d.episodes);
            let m = runs
                .iter()
                .filter(recipe)
                .find(|m| m.maasa() && (&m.sector, &m.recipe, m.seed, m.episodes) == key);
            m.map(|m| (m, d))
        })
        .collect();
    if pairs.is_empty() {
        return Ok(String::new());
    }
    let mut md = String::from(
        "| sector | teacher | seed | episodes | MVP: score, lost, delay s | MAASA: score, lost, delay s | D2MAV-A: score, lost, delay s | MAASA − D2MAV-A | MAASA shielded by MVP: score, lost | D2MAV-A shielded by MVP: score, lost | planner lost |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let (mut ahead, mut behind, mut differences) = (0, 0, Vec::new());
    for (m, d) in &pairs {
        let (mt, dt) =
            (m.test.as_ref().expect("tested runs only"), d.test.as_ref().expect("tested runs only"));
        let s = m.sector.as_str();
        let difference = mt.num("/mean_score")? - dt.num("/mean_score")?;
        ahead += usize::from(difference > 0.0);
        behind += usize::from(difference < 0.0);
        differences.push(difference);
        let _ = writeln!(
            md,
            "| {s} | {} | {} | {} | {} | {} | {} | {difference:+.2} | {} | {} | {} |",
            m.recipe.as_deref().unwrap_or_default(),
            m.seed,
            m.episodes,
            test_cell(get(warn, warn_dir, &format!("{s}-mvp-reachable"))?)?,
            test_cell(mt)?,
            test_cell(dt)?,
            score_lost(m.shielded.get("mvp"))?,
            score_lost(d.shielded.get("mvp"))?,
            get(plan, plan_dir, &format!("{s}-planner"))?.count("/aircraft_lost")?,
        );
    }
    let _ = writeln!(
        md,
        "\nOver the {} pairs: MAASA scores higher on {ahead}, D2MAV-A on {behind}, level on {}; \
         median MAASA − D2MAV-A {:+.2}.",
        pairs.len(),
        pairs.len() - ahead - behind,
        median(differences)
    );
    Ok(md)
}
