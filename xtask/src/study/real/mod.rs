//! `cargo xtask study tables`: the tables of `docs/real-airspace.md` from the
//! committed records, so that every figure there can be regenerated and
//! checked (`xtask/tests/docs.rs` fails when the document and the records
//! disagree).
//!
//! The records are `eval --json` outputs: `real-baselines/S-{random,rule,rule-shared}.json`
//! (and `S-rule-shield-mvp.json`, `S-rule-shared-shield-mvp.json`, the two
//! rules under the MVP shield),
//! `real-warnings/S-{hold,mvp}-{paper,reachable,zones}.json` (S under the
//! three intruder rules), `real-planner/S-planner.json`, and one folder per
//! training run in `real-learning/` (`config.json`, `best.json`,
//! `episodes.csv.gz`, `test.json` when it was tested).

mod baselines;
mod cells;
mod delay;
mod entries;
mod frameworks;
mod recipe;
mod records;
mod runs;

use anyhow::{bail, Result};
use delay::Flown;
use records::{folder, sorted_entries, Baselines, Run};
use std::path::Path;

/// The tables, as Markdown: baselines, the two rules' sequencings,
/// warnings, training runs, kickstarting, the recipe a table a teacher,
/// the delay reward, and D2MAV-A against MAASA.
pub fn tables(records: &Path) -> Result<String> {
    let (base_dir, warn_dir, plan_dir) =
        (records.join("real-baselines"), records.join("real-warnings"), records.join("real-planner"));
    let (base, warn, plan) = (folder(&base_dir)?, folder(&warn_dir)?, folder(&plan_dir)?);
    let b = Baselines { base: (&base, &base_dir), warn: (&warn, &warn_dir), plan: (&plan, &plan_dir) };
    let sectors: Vec<String> =
        warn.keys().filter_map(|k| k.strip_suffix("-hold-zones")).map(str::to_owned).collect();
    if sectors.is_empty() {
        bail!("{} has no S-hold-zones.json record", warn_dir.display());
    }
    let runs_dir = records.join("real-learning");
    let runs = sorted_entries(&runs_dir)?
        .into_iter()
        .filter(|p| p.is_dir())
        .map(|p| Run::read(&p))
        .collect::<Result<Vec<_>>>()?;
    Ok([
        baselines::baselines_table(&sectors, &b)?,
        baselines::sequencing_table(&sectors, &b)?,
        baselines::warnings_table(&sectors, &b)?,
        runs::runs_table(&runs)?,
        runs::kickstart_table(&runs, &b)?,
        recipe::recipe_tables(&runs, &b)?,
        delay::delay_table(&runs, &b, Flown::Alone)?,
        delay::delay_table(&runs, &b, Flown::UnderMvpShield)?,
        frameworks::framework_table(&runs, &b)?,
        entries::entry_table(&runs, &b)?,
    ]
    .join("\n"))
}
