//! Where the recipe's losses come from: pairs lost by how long both
//! aircraft had been airborne.

use super::cells::{median, of};
use super::records::{get, Baselines, Record, Run};
use anyhow::Result;
use std::fmt::Write as _;

/// Pairs lost, split by how long both aircraft had been airborne (the
/// `warnings` of an eval record): `(both ≥ 3 min, one < 3 min)`.
pub(super) fn by_airborne(r: &Record) -> Result<(u64, u64)> {
    let (losses, long) = (r.count("/warnings/losses")?, r.count("/warnings/airborne_long")?);
    Ok((long, losses - long))
}

/// Where the recipe's losses come from, against MVP's and its teacher's:
/// pairs lost between aircraft both airborne for ≥ 3 min, and with one of
/// them airborne for less (just after an entry), per sector, for each seed
/// at the shortest budget and for the longest budget tried.
pub(super) fn entry_table(runs: &[Run], b: &Baselines<'_>) -> Result<String> {
    const TEACHER: &str = "shielded-rule-shared";
    let ((base, base_dir), (warn, warn_dir)) = (b.base, b.warn);
    let taught: Vec<&Run> = runs
        .iter()
        .filter(|r| {
            r.recipe.as_deref() == Some(TEACHER) && r.maasa() && r.delay_reward == 0.0 && r.test.is_some()
        })
        .collect();
    let mut sectors: Vec<&str> = taught.iter().map(|r| r.sector.as_str()).collect();
    sectors.sort_unstable();
    sectors.dedup();
    if sectors.is_empty() {
        return Ok(String::new());
    }
    let mut md = String::from(
        "| sector | pairs lost (both airborne ≥ 3 min / one < 3 min): MVP | the teacher | MAASA, shortest budget, each seed | MAASA, longest budget |\n\
         |---|---|---|---|---|\n",
    );
    let pair = |(long, short): (u64, u64)| format!("{long} / {short}");
    let (mut fewer_long, mut fewer_short) = (0, 0);
    for s in &sectors {
        let here: Vec<&&Run> = taught.iter().filter(|r| r.sector == *s).collect();
        let shortest = here.iter().map(|r| r.episodes).min().unwrap_or_default();
        let longest = here.iter().map(|r| r.episodes).max().unwrap_or_default();
        let mvp = by_airborne(get(warn, warn_dir, &format!("{s}-mvp-reachable"))?)?;
        let teacher = get(base, base_dir, &format!("{s}-rule-shared-shield-mvp"))?;
        let at = |episodes: u64| -> Result<Vec<(u64, (u64, u64))>> {
            here.iter()
                .filter(|r| r.episodes == episodes)
                .map(|r| Ok((r.seed, by_airborne(r.test.as_ref().expect("tested runs only"))?)))
                .collect()
        };
        let first = at(shortest)?;
        let median_of = |f: fn(&(u64, u64)) -> u64| median(first.iter().map(|(_, p)| f(p) as f64).collect());
        fewer_long += usize::from(median_of(|p| p.0) < mvp.0 as f64);
        fewer_short += usize::from(median_of(|p| p.1) < mvp.1 as f64);
        let seeds = |v: Vec<(u64, (u64, u64))>| {
            v.into_iter().map(|(seed, p)| format!("s{seed} {}", pair(p))).collect::<Vec<_>>().join(", ")
        };
        let last =
            if longest > shortest { format!("{longest}: {}", seeds(at(longest)?)) } else { "—".into() };
        let _ = writeln!(
            md,
            "| {s} | {} | {} | {shortest}: {} | {last} |",
            pair(mvp),
            pair(by_airborne(teacher)?),
            seeds(first)
        );
    }
    let _ = writeln!(
        md,
        "\nOver the {}, at the shortest budget (each sector's median seed): MAASA loses fewer pairs than MVP \
         among those whose aircraft had both been airborne for ≥ 3 min on {fewer_long}, and among those with one \
         airborne for less on {fewer_short}.",
        of(sectors.len(), "sector")
    );
    Ok(md)
}
