//! The records the tables are read from: `eval --json` outputs and training
//! run folders, with the file and field named in every error.

use anyhow::{Context, Result};
use flate2::read::GzDecoder;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A JSON record with the file it came from, for the messages.
pub(super) struct Record {
    pub(super) path: PathBuf,
    pub(super) value: Value,
}

impl Record {
    pub(super) fn read(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        let value = serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
        Ok(Self { path: path.to_path_buf(), value })
    }

    /// The field at `pointer` (`/warnings/late`), or an error naming file and field.
    pub(super) fn field(&self, pointer: &str) -> Result<&Value> {
        self.value.pointer(pointer).with_context(|| format!("{}: no field `{pointer}`", self.path.display()))
    }

    pub(super) fn num(&self, pointer: &str) -> Result<f64> {
        let v = self.field(pointer)?;
        v.as_f64()
            .with_context(|| format!("{}: field `{pointer}` is not a number ({v})", self.path.display()))
    }

    pub(super) fn count(&self, pointer: &str) -> Result<u64> {
        let v = self.field(pointer)?;
        v.as_u64().with_context(|| format!("{}: field `{pointer}` is not a count ({v})", self.path.display()))
    }
}

/// Every `*.json` of a records folder, by file stem.
pub(super) fn folder(dir: &Path) -> Result<BTreeMap<String, Record>> {
    let mut out = BTreeMap::new();
    for path in sorted_entries(dir)? {
        if path.extension().is_some_and(|e| e == "json") {
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            out.insert(stem, Record::read(&path)?);
        }
    }
    Ok(out)
}

pub(super) fn sorted_entries(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))?;
    let mut paths = entries.map(|e| e.map(|e| e.path())).collect::<std::io::Result<Vec<_>>>()?;
    paths.sort();
    Ok(paths)
}

pub(super) fn get<'a>(records: &'a BTreeMap<String, Record>, dir: &Path, stem: &str) -> Result<&'a Record> {
    records.get(stem).with_context(|| format!("{} has no {stem}.json", dir.display()))
}

/// The baselines' record folders (each with its path, for the messages).
pub(super) struct Baselines<'a> {
    pub(super) base: (&'a BTreeMap<String, Record>, &'a Path),
    pub(super) warn: (&'a BTreeMap<String, Record>, &'a Path),
    pub(super) plan: (&'a BTreeMap<String, Record>, &'a Path),
}

/// The teacher of a run trained with the real profile's recipe
/// ([`crate::reproduce::real_recipe`]) by any teacher, in either framework:
/// same intruder rule and kickstart schedule, read from the recipe itself
/// so that the tables follow it. `None` for any other run.
pub(super) fn recipe_teacher(config: &Record) -> Result<Option<String>> {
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
pub(super) struct Run {
    pub(super) name: String,
    pub(super) sector: String,
    pub(super) seed: u64,
    pub(super) episodes: u64,
    pub(super) intruders: String,
    pub(super) kickstarted: bool,
    /// The teacher, for a run of the real profile's recipe
    /// (`reproduce::plan::real_recipe`: kickstarted with weight 10
    /// falling to a floor of 1 at episode 1,000) by any teacher.
    pub(super) recipe: Option<String>,
    /// `config.framework`: `maasa` (the recipe's) or `d2mav-a`.
    pub(super) framework: String,
    /// `config.env.delay_reward`: 0, the paper's rewards alone, where absent.
    pub(super) delay_reward: f64,
    /// `test-shield-F.json`: the best weights under the shield with fallback F.
    pub(super) shielded: BTreeMap<String, Record>,
    /// `test-greedy.json`: the best weights flown greedily (`eval --greedy`).
    pub(super) greedy: Option<Record>,
    pub(super) scores: Vec<f64>,
    pub(super) best: Record,
    pub(super) test: Option<Record>,
}

impl Run {
    pub(super) fn maasa(&self) -> bool {
        self.framework == "maasa"
    }

    pub(super) fn read(dir: &Path) -> Result<Self> {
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
}
