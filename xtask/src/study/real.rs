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

use anyhow::{bail, Context, Result};
use flate2::read::GzDecoder;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The intruder rules the warning records compare, in column order.
const RULES: [&str; 3] = ["paper", "reachable", "zones"];

/// Training episodes per block of the learning table's curve column.
const BLOCK: usize = 100;

/// A JSON record with the file it came from, for the messages.
struct Record {
    path: PathBuf,
    value: Value,
}

impl Record {
    fn read(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        let value = serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
        Ok(Self { path: path.to_path_buf(), value })
    }

    /// The field at `pointer` (`/warnings/late`), or an error naming file and field.
    fn field(&self, pointer: &str) -> Result<&Value> {
        self.value.pointer(pointer).with_context(|| format!("{}: no field `{pointer}`", self.path.display()))
    }

    fn num(&self, pointer: &str) -> Result<f64> {
        let v = self.field(pointer)?;
        v.as_f64()
            .with_context(|| format!("{}: field `{pointer}` is not a number ({v})", self.path.display()))
    }

    fn count(&self, pointer: &str) -> Result<u64> {
        let v = self.field(pointer)?;
        v.as_u64().with_context(|| format!("{}: field `{pointer}` is not a count ({v})", self.path.display()))
    }
}

/// Every `*.json` of a records folder, by file stem.
fn folder(dir: &Path) -> Result<BTreeMap<String, Record>> {
    let mut out = BTreeMap::new();
    for path in sorted_entries(dir)? {
        if path.extension().is_some_and(|e| e == "json") {
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            out.insert(stem, Record::read(&path)?);
        }
    }
    Ok(out)
}

fn sorted_entries(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))?;
    let mut paths = entries.map(|e| e.map(|e| e.path())).collect::<std::io::Result<Vec<_>>>()?;
    paths.sort();
    Ok(paths)
}

fn get<'a>(records: &'a BTreeMap<String, Record>, dir: &Path, stem: &str) -> Result<&'a Record> {
    records.get(stem).with_context(|| format!("{} has no {stem}.json", dir.display()))
}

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
        baselines_table(&sectors, &b)?,
        sequencing_table(&sectors, &b)?,
        warnings_table(&sectors, &b)?,
        runs_table(&runs)?,
        kickstart_table(&runs, &b)?,
        recipe_tables(&runs, &b)?,
        delay_table(&runs, &b, Flown::Alone)?,
        delay_table(&runs, &b, Flown::UnderMvpShield)?,
        framework_table(&runs, &b)?,
        entry_table(&runs, &b)?,
    ]
    .join("\n"))
}

/// Every sector's baselines and the planner.
fn baselines_table(sectors: &[String], b: &Baselines<'_>) -> Result<String> {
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
fn sequencing_table(sectors: &[String], b: &Baselines<'_>) -> Result<String> {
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
fn warnings_table(sectors: &[String], b: &Baselines<'_>) -> Result<String> {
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

/// Every training run: its training score a block, its best window, its test.
fn runs_table(runs: &[Run]) -> Result<String> {
    let mut md = String::from(
        "| run | training score per 100 episodes | best 150-ep. rolling mean (episode) | test: score, aircraft lost, delay s |\n\
         |---|---|---|---|\n",
    );
    for run in runs {
        let blocks: Vec<String> = run
            .scores
            .chunks(BLOCK)
            .map(|b| format!("{:.1}", b.iter().sum::<f64>() / b.len() as f64))
            .collect();
        let test = run.test.as_ref().map_or(Ok("—".to_string()), test_cell)?;
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} ({}) | {test} |",
            run.name,
            blocks.join(" "),
            run.best.num("/rolling_mean")?,
            run.best.count("/episode")? + 1
        );
    }
    Ok(md)
}

/// Plain PPO against kickstarted runs, on the sectors with a kickstarted run.
fn kickstart_table(runs: &[Run], b: &Baselines<'_>) -> Result<String> {
    let ((base, base_dir), (warn, warn_dir), (plan, plan_dir)) = (b.base, b.warn, b.plan);
    let mut md = String::from(
        "| sector | rule | MVP | planner | plain PPO, test (seed) | kickstarted, test: score, lost, delay s (run) |\n\
         |---|---|---|---|---|---|\n",
    );
    let mut by_sector: BTreeMap<&str, (Vec<&Run>, Vec<&Run>)> = BTreeMap::new();
    for run in runs.iter().filter(|r| r.test.is_some()) {
        let entry = by_sector.entry(run.sector.as_str()).or_default();
        if run.kickstarted {
            entry.1.push(run);
        } else if run.intruders == "reachable" {
            entry.0.push(run);
        }
    }
    for (s, (plain, kicked)) in by_sector.iter().filter(|(_, (_, k))| !k.is_empty()) {
        let tested =
            |r: &Run| -> Result<f64> { r.test.as_ref().map_or(Ok(f64::NAN), |t| t.num("/mean_score")) };
        let plain = plain
            .iter()
            .map(|r| Ok(format!("{:.2} (s{})", tested(r)?, r.seed)))
            .collect::<Result<Vec<_>>>()?;
        let kicked = kicked
            .iter()
            .map(|r| Ok(format!("{} ({})", test_cell(r.test.as_ref().expect("tested runs only"))?, r.name)))
            .collect::<Result<Vec<_>>>()?;
        let _ = writeln!(
            md,
            "| {s} | {:.2} | {:.2} | {:.2} | {} | {} |",
            get(base, base_dir, &format!("{s}-rule"))?.num("/mean_score")?,
            get(warn, warn_dir, &format!("{s}-mvp-reachable"))?.num("/mean_score")?,
            get(plan, plan_dir, &format!("{s}-planner"))?.num("/mean_score")?,
            if plain.is_empty() { "—".to_string() } else { plain.join(", ") },
            kicked.join("; ")
        );
    }
    Ok(md)
}

/// The teachers whose runs get a recipe table, in the document's order.
const RECIPE_TEACHERS: [&str; 3] = ["rule", "shielded-rule", "shielded-rule-shared"];

/// The baselines' record folders (each with its path, for the messages).
struct Baselines<'a> {
    base: (&'a BTreeMap<String, Record>, &'a Path),
    warn: (&'a BTreeMap<String, Record>, &'a Path),
    plan: (&'a BTreeMap<String, Record>, &'a Path),
}

/// The recipe taught by each of [`RECIPE_TEACHERS`], a table each (the
/// paper's rewards alone: runs with a delay reward are [`delay_table`]'s).
fn recipe_tables(runs: &[Run], b: &Baselines<'_>) -> Result<String> {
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

/// How a run's best weights were flown in a test: alone, or under the MVP
/// shield (`test-shield-mvp.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flown {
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
fn delay_table(runs: &[Run], b: &Baselines<'_>, flown: Flown) -> Result<String> {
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
fn delay_summary(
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

/// Pairs lost, split by how long both aircraft had been airborne (the
/// `warnings` of an eval record): `(both ≥ 3 min, one < 3 min)`.
fn by_airborne(r: &Record) -> Result<(u64, u64)> {
    let (losses, long) = (r.count("/warnings/losses")?, r.count("/warnings/airborne_long")?);
    Ok((long, losses - long))
}

/// Where the recipe's losses come from, against MVP's and its teacher's:
/// pairs lost between aircraft both airborne for ≥ 3 min, and with one of
/// them airborne for less (just after an entry), per sector, for each seed
/// at the shortest budget and for the longest budget tried.
fn entry_table(runs: &[Run], b: &Baselines<'_>) -> Result<String> {
    const TEACHER: &str = "shielded-rule-shared";
    let ((base, base_dir), (warn, warn_dir)) = (b.base, b.warn);
    let taught: Vec<&Run> = runs
        .iter()
        .filter(|r| {
            r.recipe.as_deref() == Some(TEACHER) && r.maasa() && r.delay_reward == 0.0 && r.test.is_some()
        })
        .collect();
    let mut sectors: Vec<&str> = taught.iter().map(|r| r.sector.as_str()).collect();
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

/// D2MAV-A against MAASA on the recipe: each D2MAV-A run beside the MAASA
/// run of the same sector, teacher, seed and budget (the paper's rewards),
/// alone and under the MVP shield.
fn framework_table(runs: &[Run], b: &Baselines<'_>) -> Result<String> {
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
    let score_lost = |r: Option<&Record>| -> Result<String> {
        r.map_or(Ok("—".into()), |r| {
            Ok(format!("{:.2}, {}", r.num("/mean_score")?, r.count("/aircraft_lost")?))
        })
    };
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
        let score_lost = |r: Option<&Record>| -> Result<String> {
            r.map_or(Ok("—".into()), |r| {
                Ok(format!("{:.2}, {}", r.num("/mean_score")?, r.count("/aircraft_lost")?))
            })
        };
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

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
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

/// `n` things, `thing` in the plural where `n` is not 1.
fn of(n: usize, thing: &str) -> String {
    if n == 1 {
        format!("1 {thing}")
    } else {
        format!("{n} {thing}s")
    }
}

/// A difference with its sign, `—` where a record was missing (NaN).
fn signed(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else {
        format!("{x:+.2}")
    }
}

fn test_cell(t: &Record) -> Result<String> {
    Ok(format!(
        "{:.2}, {}, {:.0}",
        t.num("/mean_score")?,
        t.count("/aircraft_lost")?,
        t.num("/mean_delay_s")?
    ))
}

/// The teacher of a run trained with the real profile's recipe
/// ([`crate::reproduce::real_recipe`]) by any teacher, in either framework:
/// same intruder rule and kickstart schedule, read from the recipe itself
/// so that the tables follow it. `None` for any other run.
fn recipe_teacher(config: &Record) -> Result<Option<String>> {
    fn as_json(v: impl serde::Serialize) -> Result<Value> {
        serde_json::to_value(v).context("the recipe serialises")
    }
    let recipe = crate::reproduce::real_recipe(config.count("/config/episodes")?, 0);
    let mut schedule = as_json(recipe.kickstart)?;
    let teacher = config.value.pointer("/config/kickstart/teacher").cloned();
    let Some(teacher) = teacher else { return Ok(None) };
    schedule["teacher"] = teacher.clone();
    let same = config.field("/config/env/intruders")? == &as_json(recipe.env.intruders)?
        && config.field("/config/kickstart")? == &schedule;
    Ok(same.then(|| teacher.as_str().map(str::to_owned)).flatten())
}

/// One training run's record.
struct Run {
    name: String,
    sector: String,
    seed: u64,
    episodes: u64,
    intruders: String,
    kickstarted: bool,
    /// The teacher, for a run of the real profile's recipe
    /// (`reproduce::plan::real_recipe`: kickstarted with weight 10
    /// falling to a floor of 1 at episode 1,000) by any teacher.
    recipe: Option<String>,
    /// `config.framework`: `maasa` (the recipe's) or `d2mav-a`.
    framework: String,
    /// `config.env.delay_reward`: 0, the paper's rewards alone, where absent.
    delay_reward: f64,
    /// `test-shield-F.json`: the best weights under the shield with fallback F.
    shielded: BTreeMap<String, Record>,
    /// `test-greedy.json`: the best weights flown greedily (`eval --greedy`).
    greedy: Option<Record>,
    scores: Vec<f64>,
    best: Record,
    test: Option<Record>,
}

impl Run {
    fn maasa(&self) -> bool {
        self.framework == "maasa"
    }

    fn read(dir: &Path) -> Result<Self> {
        let config = Record::read(&dir.join("config.json"))?;
        let text = |pointer: &str| -> Result<String> {
            let v = config.field(pointer)?;
            let s = v
                .as_str()
                .with_context(|| format!("{}: field `{pointer}` is not text", config.path.display()));
            s.map(str::to_owned)
        };
        let log = dir.join("episodes.csv.gz");
        let file = std::fs::File::open(&log).with_context(|| format!("cannot read {}", log.display()))?;
        let test = dir.join("test.json");
        let recipe = recipe_teacher(&config)?;
        let mut records = folder(dir)?;
        let greedy = records.remove("test-greedy");
        let shielded = records
            .into_iter()
            .filter_map(|(stem, r)| stem.strip_prefix("test-shield-").map(|f| (f.to_owned(), r)))
            .collect();
        Ok(Self {
            name: dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            sector: text("/scenario")?,
            seed: config.count("/config/seed")?,
            episodes: config.count("/config/episodes")?,
            intruders: text("/config/env/intruders")?,
            kickstarted: config.value.pointer("/config/kickstart").is_some_and(|k| !k.is_null()),
            recipe,
            framework: text("/config/framework")?,
            delay_reward: match config.value.pointer("/config/env/delay_reward") {
                None => 0.0,
                Some(_) => config.num("/config/env/delay_reward")?,
            },
            shielded,
            greedy,
            scores: crate::train::scores_in(GzDecoder::new(file), &log)?,
            best: Record::read(&dir.join("best.json"))?,
            test: if test.exists() { Some(Record::read(&test)?) } else { None },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run is the recipe's only with the recipe's intruder rule and
    /// kickstart schedule, whatever its teacher, framework and budget.
    #[test]
    fn a_run_is_the_recipes_only_with_its_rule_and_schedule() {
        let config = |edit: &dyn Fn(&mut learning::TrainConfig)| {
            let mut c = crate::reproduce::real_recipe(2_000, 3);
            edit(&mut c);
            let value = serde_json::json!({ "scenario": "s", "config": c });
            Record { path: PathBuf::from("config.json"), value }
        };
        let teacher = |c: &Record| recipe_teacher(c).unwrap();
        assert_eq!(teacher(&config(&|_| {})).as_deref(), Some("shielded-rule-shared"));
        let by_rule = |c: &mut learning::TrainConfig| {
            c.kickstart.as_mut().unwrap().teacher = agents::Controller::alone(agents::Baseline::Rule);
        };
        assert_eq!(teacher(&config(&by_rule)).as_deref(), Some("rule"));
        let by_first_shielded_rule = |c: &mut learning::TrainConfig| {
            c.kickstart.as_mut().unwrap().teacher = agents::Controller::shielded(agents::Baseline::Rule);
        };
        assert_eq!(teacher(&config(&by_first_shielded_rule)).as_deref(), Some("shielded-rule"));
        let in_d2mav_a = |c: &mut learning::TrainConfig| c.framework = learning::Framework::D2mavA;
        assert_eq!(teacher(&config(&in_d2mav_a)).as_deref(), Some("shielded-rule-shared"));
        let not_the_recipe: [&dyn Fn(&mut learning::TrainConfig); 4] = [
            &|c| c.env.intruders = agents::IntruderRule::Zones,
            &|c| c.kickstart.as_mut().unwrap().critical = 10.0,
            &|c| c.kickstart.as_mut().unwrap().floor = 0.0,
            &|c| c.kickstart = None,
        ];
        for edit in not_the_recipe {
            assert_eq!(teacher(&config(edit)), None);
        }
    }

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
