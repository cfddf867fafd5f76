//! The stages of a profile and their cache: each finished stage is a JSON
//! file in `OUT/stages/`, so a rerun (or a resumed, killed run) does only
//! what is missing. Training runs call `learning` through the training
//! command's run loop; test cells call `eval` directly.

use super::plan::{real_recipe, Budget, Case, Condition, Guard, Sector, Stage, StageSettings, Tested};
use crate::progress::Progress;
use crate::train::{self, RunOptions};
use crate::write;
use agents::{Baseline, EnvConfig, Policy, RewardParams};
use airspace::LosDetection;
use anyhow::{bail, Context, Result};
use eval::{evaluate, Evaluation, Stats, TEST_SEED_BASE};
use learning::run_folder::LOG;
use learning::{Framework, LearnedPolicy, TrainConfig};
use scenarios::Scenario;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The seed of every training run of a profile.
pub const TRAIN_SEED: u64 = 1;

/// The stored result of one test cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TestResult {
    pub mean: f64,
    pub std: f64,
    pub median: f64,
    /// Aircraft that did not reach their goal (the paper's LOS unit).
    pub aircraft_lost: usize,
    /// Loss-of-separation events (pairs).
    pub los_pairs: usize,
    pub episodes: usize,
    pub intent_accuracy: Option<f64>,
    /// W1 (mean, std) of the prediction and of a uniform one, ordered support (ours).
    pub wasserstein: Option<((f64, f64), (f64, f64))>,
    /// The same with the values as samples (the paper's).
    pub wasserstein_paper: Option<((f64, f64), (f64, f64))>,
    /// Closest approach over the test, nmi.
    pub min_separation_nmi: f64,
    pub mean_advisories: f64,
    /// Mean delay per episode, s (absent from stage files written before it was kept).
    #[serde(default)]
    pub delay_s: Option<f64>,
    /// Under the shield: the share of decisions it overrode.
    #[serde(default)]
    pub override_rate: Option<f64>,
    /// Which weights a learned policy was tested with.
    pub weights: Option<String>,
    /// Flight hours of every aircraft over the test (absent from stage files
    /// written before it was kept).
    #[serde(default)]
    pub flight_hours: Option<f64>,
}

impl TestResult {
    fn of(e: &Evaluation, weights: Option<String>) -> Self {
        let pair = |s: &Stats| (s.mean, s.std);
        TestResult {
            mean: e.score.mean,
            std: e.score.std,
            median: e.score.median,
            aircraft_lost: e.aircraft_lost,
            los_pairs: e.los_events,
            episodes: e.episodes.len(),
            intent_accuracy: e.intent.as_ref().map(|i| i.accuracy),
            wasserstein: e.intent.as_ref().map(|i| (pair(&i.wasserstein), pair(&i.uniform_wasserstein))),
            wasserstein_paper: e
                .intent
                .as_ref()
                .map(|i| (pair(&i.wasserstein_paper), pair(&i.uniform_wasserstein_paper))),
            min_separation_nmi: e.min_separation_nmi,
            mean_advisories: e.advisories.mean,
            delay_s: Some(e.delay_s.mean),
            override_rate: e.shield.map(|(decisions, overrides)| overrides as f64 / decisions.max(1) as f64),
            weights,
            flight_hours: Some(e.episodes.iter().map(|m| m.flight_hours).sum()),
        }
    }

    /// LOS (pairs) per flight hour and its exact 95 % upper bound (`eval::safety`).
    pub fn los_rate(&self) -> Option<eval::safety::Rate> {
        self.flight_hours.map(|h| eval::safety::Rate::of(self.los_pairs as u64, h))
    }

    /// `mean ± std (median m)`.
    pub fn cell(&self) -> String {
        format!("{:.2} ± {:.2} (median {})", self.mean, self.std, self.median)
    }
}

/// The stored result of one real-airspace test cell (exact detection).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RealResult {
    pub mean: f64,
    pub std: f64,
    pub aircraft_lost: usize,
    pub episodes: usize,
    /// Mean delay of the aircraft at their goal, s.
    pub delay_s: f64,
    /// The planner's arrivals with no candidate speed adding no loss.
    pub unresolved: Option<usize>,
    /// Which weights a learned policy was tested with.
    pub weights: Option<String>,
}

/// Runs a profile's stages into `out`, each once.
pub struct Stages<'a> {
    pub out: &'a Path,
    pub budget: &'a Budget,
    pub workers: Option<usize>,
    pub progress: Progress,
    /// Only read finished stages (`--collect`): a missing one is [`UnfinishedStage`].
    pub collect: bool,
}

/// A stage that `--collect` found unfinished.
#[derive(Debug, thiserror::Error)]
#[error("stage {0} is not finished")]
pub struct UnfinishedStage(pub String);

/// What a stage gives the report.
pub enum StageOutput {
    /// A training run's score per episode.
    Scores(Vec<f64>),
    /// A test cell.
    Test(TestResult),
    /// A real-airspace test cell.
    Real(RealResult),
}

/// A finished stage: its output and what it cost.
pub struct FinishedStage {
    pub output: StageOutput,
    /// `None` for stage files written before they kept their time.
    pub cost: Option<StageCost>,
}

/// What a finished stage cost, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct StageCost {
    /// Seconds the process that finished the stage spent on it (a training
    /// resumed after a kill counts only its last process).
    pub seconds: f64,
    /// The machine it computed on ([`crate::machine::describe`]); `None` in
    /// stage files written before they kept it.
    pub machine: Option<String>,
}

/// A finished stage's file.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum StageFile<T> {
    Timed {
        result: T,
        seconds: f64,
        /// `None` in files written before they kept their settings.
        #[serde(default)]
        settings: Option<StageSettings>,
        /// `None` in files written before they kept it.
        #[serde(default)]
        machine: Option<String>,
    },
    /// Written before stage files kept their time.
    Untimed(T),
}

impl<T> StageFile<T> {
    /// The result and cost of the file at `path`, if it was written under
    /// `now` (or before files kept their settings).
    fn checked(self, path: &Path, now: &StageSettings) -> Result<(T, Option<StageCost>)> {
        match self {
            StageFile::Timed { settings: Some(then), .. } if then != *now => {
                let differ = crate::settings::differences(&serde_json::to_value(then)?, now, &[])?;
                bail!(
                    "{} was written under other settings ({}): give another --out, or delete the file \
                     (and a training's run folder, OUT/runs/…) to redo the stage",
                    path.display(),
                    differ.join("; ")
                )
            }
            StageFile::Timed { result, seconds, machine, .. } => {
                Ok((result, Some(StageCost { seconds, machine })))
            }
            StageFile::Untimed(result) => Ok((result, None)),
        }
    }
}

impl Stages<'_> {
    /// A training run's folder.
    pub fn run_dir(&self, c: &Condition, f: Framework) -> PathBuf {
        self.out.join("runs").join(format!("{}-{}", c.key(), f.name()))
    }

    /// A real sector's training run folder.
    pub fn real_run_dir(&self, s: Sector) -> PathBuf {
        self.out.join("runs").join(format!("real-{}-maasa", s.0))
    }

    /// A real sector, with the budget's traffic.
    fn real_scenario(&self, s: Sector) -> Result<Scenario> {
        let mut scenario = Scenario::suite(s.0)?;
        scenario.sim.los_detection = LosDetection::Exact;
        if let Some(n) = self.budget.aircraft {
            scenario.traffic.aircraft = n;
        }
        scenario.traffic.validate()?;
        Ok(scenario)
    }

    /// The scenario of a condition, with the budget's traffic.
    pub fn scenario(&self, c: &Condition) -> Result<Scenario> {
        let mut s = Scenario::builtin(c.case.key())?;
        s.traffic.interarrival_max = c.interarrival_max * 60.0;
        if let Some(n) = self.budget.aircraft {
            s.traffic.aircraft = n;
        }
        s.traffic.validate()?;
        Ok(s)
    }

    /// The file holding a finished stage's result.
    pub fn result_file(&self, stage: &Stage) -> PathBuf {
        self.out.join("stages").join(format!("{}.json", stage.name()))
    }

    /// Runs (or reads, when finished) one stage.
    pub fn run(&self, stage: &Stage) -> Result<FinishedStage> {
        let (output, cost) = match *stage {
            Stage::Train(c, f) => {
                let (scores, cost) = self.train(&c, f)?;
                (StageOutput::Scores(scores), cost)
            }
            Stage::Test(c, t, d, g) => {
                let (result, cost) = self.test(&c, t, d, g)?;
                (StageOutput::Test(result), cost)
            }
            Stage::TrainReal(s) => {
                let (scores, cost) = self.train_real(s)?;
                (StageOutput::Scores(scores), cost)
            }
            Stage::TestReal(s, t) => {
                let (result, cost) = self.test_real(s, t)?;
                (StageOutput::Real(result), cost)
            }
        };
        Ok(FinishedStage { output, cost })
    }

    fn read<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Option<T>> {
        match std::fs::read_to_string(path) {
            Ok(text) => serde_json::from_str(&text).map(Some).with_context(|| {
                format!("corrupt stage file {}: delete it to redo the stage", path.display())
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }

    /// A stage's result and cost: read when finished, else computed by
    /// `f` under the stage's lock (so two processes never run one stage at
    /// once), timed and written atomically.
    fn cached<T: Serialize + for<'de> Deserialize<'de>>(
        &self,
        stage: &Stage,
        f: impl FnOnce() -> Result<T>,
    ) -> Result<(T, Option<StageCost>)> {
        let name = stage.name();
        self.progress.message(&name);
        let path = self.result_file(stage);
        let settings = self.budget.settings(stage);
        let out = match Self::read::<StageFile<T>>(&path)? {
            Some(v) => v.checked(&path, &settings)?,
            None if self.collect => return Err(UnfinishedStage(name).into()),
            None => {
                let lock = self.out.join("locks").join(format!("{name}.lock"));
                let _held = write::lock(&lock, &format!("another process running stage {name}"))?;
                // It may have finished while this process waited to look.
                match Self::read::<StageFile<T>>(&path)? {
                    Some(v) => v.checked(&path, &settings)?,
                    None => {
                        let started = std::time::Instant::now();
                        let result = f()?;
                        let cost = StageCost {
                            seconds: started.elapsed().as_secs_f64(),
                            machine: Some(crate::machine::describe()),
                        };
                        let file = StageFile::Timed {
                            result: &result,
                            seconds: cost.seconds,
                            settings: Some(settings),
                            machine: cost.machine.clone(),
                        };
                        write::atomic(&path, serde_json::to_string_pretty(&file)?.as_bytes())?;
                        (result, Some(cost))
                    }
                }
            }
        };
        self.progress.inc();
        Ok(out)
    }

    /// Trains a framework under a condition (once); returns its training
    /// scores and cost.
    pub fn train(&self, c: &Condition, f: Framework) -> Result<(Vec<f64>, Option<StageCost>)> {
        let dir = self.run_dir(c, f);
        let (_, cost) = self.cached(&Stage::Train(*c, f), || {
            let mut config = TrainConfig::preset(self.budget.preset, f, self.budget.episodes(c), TRAIN_SEED);
            config.env.reward_functions = RewardParams::first(c.models);
            self.run_training(self.scenario(c)?, config, &dir, true, &format!("{} {}", c.key(), f.name()))
        })?;
        Ok((train::read_scores(&dir.join(LOG))?, cost))
    }

    /// Trains MAASA on a real sector with the recipe (once); returns its
    /// training scores and cost. Not stopped at the paper's convergence,
    /// as the study's runs were not.
    pub fn train_real(&self, s: Sector) -> Result<(Vec<f64>, Option<StageCost>)> {
        let dir = self.real_run_dir(s);
        let (_, cost) = self.cached(&Stage::TrainReal(s), || {
            let config = real_recipe(self.budget.real_episodes, TRAIN_SEED);
            self.run_training(self.real_scenario(s)?, config, &dir, false, &format!("real {}", s.0))
        })?;
        Ok((train::read_scores(&dir.join(LOG))?, cost))
    }

    /// One training run into `dir` with the budget's precision and workers.
    fn run_training(
        &self,
        scenario: Scenario,
        mut config: TrainConfig,
        dir: &Path,
        until_converged: bool,
        label: &str,
    ) -> Result<bool> {
        config.ppo.precision = self.budget.precision;
        if let Some(w) = self.workers {
            anyhow::ensure!((1..=1024).contains(&w), "--workers must be 1 to 1024, got {w}");
            config.workers = w;
        }
        let run = RunOptions { out: dir.to_path_buf(), resume: true, checkpoint_every: 20, until_converged };
        train::train(scenario, config, &run, |_, done, _| {
            self.progress.message(&format!("train {label}: episode {done}"))
        })?;
        Ok(true)
    }

    /// A test stage whose training is not finished is refused (but under
    /// `--collect`, which only reads).
    fn check_needs(&self, stage: &Stage) -> Result<()> {
        match stage.needs().filter(|n| !self.result_file(n).exists() && !self.collect) {
            Some(needed) => {
                bail!(
                    "stage {} needs stage {} finished first (see --list-stages)",
                    stage.name(),
                    needed.name()
                )
            }
            None => Ok(()),
        }
    }

    /// Tests a policy of the real-airspace table on a real sector (once).
    pub fn test_real(&self, s: Sector, tested: Tested) -> Result<(RealResult, Option<StageCost>)> {
        let stage = Stage::TestReal(s, tested);
        self.check_needs(&stage)?;
        self.cached(&stage, || {
            let scenario = self.real_scenario(s)?;
            let episodes = self.budget.test_episodes;
            if tested == Tested::Baseline(Baseline::Planner) {
                let t = crate::eval::planner_test(&scenario, episodes, TEST_SEED_BASE);
                return Ok(RealResult {
                    mean: t.score.mean,
                    std: t.score.std,
                    aircraft_lost: t.aircraft_lost,
                    episodes,
                    delay_s: t.delay_s.mean,
                    unresolved: Some(t.unresolved),
                    weights: None,
                });
            }
            let config = real_recipe(self.budget.real_episodes, TRAIN_SEED).env;
            let (name, weights) = policy_of(tested, |_| self.real_run_dir(s));
            let models = config.reward_functions.len();
            let make = crate::policies::factory(&name, &scenario, models, (false, self.budget.precision))?;
            let e = evaluate(&scenario, &config, &*make, episodes, TEST_SEED_BASE);
            Ok(RealResult {
                mean: e.score.mean,
                std: e.score.std,
                aircraft_lost: e.aircraft_lost,
                episodes,
                delay_s: e.delay_s.mean,
                unresolved: None,
                weights,
            })
        })
    }

    /// Tests a policy under a condition and a detection convention, alone
    /// or shielded (once); returns its result and cost.
    pub fn test(
        &self,
        c: &Condition,
        tested: Tested,
        detection: LosDetection,
        guard: Guard,
    ) -> Result<(TestResult, Option<StageCost>)> {
        let stage = Stage::Test(*c, tested, detection, guard);
        self.check_needs(&stage)?;
        self.cached(&stage, || {
            let mut scenario = self.scenario(c)?;
            scenario.sim.los_detection = detection;
            let config =
                EnvConfig { reward_functions: RewardParams::first(c.models), ..EnvConfig::default() };
            let (name, weights) = policy_of(tested, |f| self.run_dir(c, f));
            let mut make =
                crate::policies::factory(&name, &scenario, c.models, (false, self.budget.precision))?;
            if let Some(shield) = guard.shield() {
                make = crate::policies::shielded(make, &shield, &scenario)?;
            }
            let e = evaluate(&scenario, &config, &*make, self.budget.test_episodes, TEST_SEED_BASE);
            Ok(TestResult::of(&e, weights))
        })
    }
}

/// The policy name a test flies and, for a learned one, its weights file's
/// name (the run folder from `run`).
fn policy_of(tested: Tested, run: impl FnOnce(Framework) -> PathBuf) -> (String, Option<String>) {
    match tested {
        Tested::Learned(f) => {
            let file = crate::policies::weights_file(&run(f));
            let label = file.file_name().map(|n| n.to_string_lossy().into_owned());
            (file.display().to_string(), label)
        }
        other => (other.key().to_owned(), None),
    }
}

/// Runs every stage, wave after wave, `jobs` stages of a wave at a time
/// (its trainings first: they are the long ones); the outputs in `all`'s
/// order, each an output or [`UnfinishedStage`]. A wave with a failed stage
/// ends the run with the first failure (in `all`'s order) once its other
/// stages are done.
pub fn run_waves(stages: &Stages<'_>, all: &[Stage], jobs: usize) -> Result<Vec<Result<FinishedStage>>> {
    let mut outputs: Vec<Option<Result<FinishedStage>>> = all.iter().map(|_| None).collect();
    let waves = all.iter().map(Stage::wave).max().map_or(0, |w| w + 1);
    for wave in 0..waves {
        let mut order: Vec<usize> = (0..all.len()).filter(|&i| all[i].wave() == wave).collect();
        order.sort_by_key(|&i| !matches!(all[i], Stage::Train(..) | Stage::TrainReal(_)));
        let next = std::sync::atomic::AtomicUsize::new(0);
        let done = std::sync::Mutex::new(Vec::new());
        std::thread::scope(|scope| {
            for _ in 0..jobs.min(order.len()) {
                scope.spawn(|| loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&i) = order.get(k) else { break };
                    let output = stages.run(&all[i]);
                    done.lock().unwrap_or_else(|e| e.into_inner()).push((i, output));
                });
            }
        });
        let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
        done.sort_by_key(|(i, _)| *i);
        for (i, output) in done {
            match output {
                Err(e) if !e.is::<UnfinishedStage>() => return Err(e),
                output => outputs[i] = Some(output),
            }
        }
    }
    Ok(outputs.into_iter().map(|o| o.expect("every stage is in one wave")).collect())
}

/// The decision latency at case D's peak ([`eval::latency`]) of the trained
/// MAASA models (of case D when trained, else of the first condition).
pub fn realtime(stages: &Stages<'_>, conditions: &[Condition]) -> Result<Option<eval::latency::Latency>> {
    let c = conditions.iter().find(|c| c.case == Case::D).or(conditions.first()).copied();
    let Some(c) = c else { return Ok(None) };
    let file = crate::policies::weights_file(&stages.run_dir(&c, Framework::Maasa));
    let mut policies: Vec<Box<dyn Policy>> =
        LearnedPolicy::load_all(&file)?.into_iter().map(|p| Box::new(p) as Box<dyn Policy>).collect();
    Ok(Some(eval::latency::at_peak(&scenarios::Scenario::builtin("d")?, &mut policies, TEST_SEED_BASE)?))
}

#[cfg(test)]
mod tests {
    use super::{StageCost, StageFile, StageSettings};
    use learning::Preset;
    use std::path::Path;

    fn settings(train_episodes: u64) -> StageSettings {
        StageSettings {
            train_episodes: Some(train_episodes),
            test_episodes: None,
            aircraft: None,
            preset: Some(Preset::Tuned),
            precision: None,
            teacher: None,
        }
    }

    #[test]
    fn stage_files_read_with_and_without_their_time_settings_or_machine() {
        let now = settings(1_500);
        let path = Path::new("s.json");
        let timed: StageFile<bool> = serde_json::from_str(r#"{"result": true, "seconds": 2.5}"#).unwrap();
        assert_eq!(
            timed.checked(path, &now).unwrap(),
            (true, Some(StageCost { seconds: 2.5, machine: None }))
        );
        let old: StageFile<Vec<u32>> = serde_json::from_str("[1, 2]").unwrap();
        assert_eq!(old.checked(path, &now).unwrap(), (vec![1, 2], None));
        let machine = Some("Some CPU, 2 threads, AVX2+FMA".to_owned());
        let same = StageFile::Timed {
            result: 3,
            seconds: 1.0,
            settings: Some(now.clone()),
            machine: machine.clone(),
        };
        let text = serde_json::to_string(&same).unwrap();
        let read: StageFile<i32> = serde_json::from_str(&text).unwrap();
        assert_eq!(read.checked(path, &now).unwrap(), (3, Some(StageCost { seconds: 1.0, machine })));
    }

    #[test]
    fn a_stage_file_of_another_budget_is_refused_naming_the_setting() {
        let file =
            StageFile::Timed { result: true, seconds: 1.0, settings: Some(settings(1_000)), machine: None };
        let e = file.checked(Path::new("out/stages/train-b.json"), &settings(1_500)).unwrap_err().to_string();
        assert!(e.starts_with("out/stages/train-b.json was written under other settings"), "{e}");
        assert!(e.contains("train_episodes = 1000, now 1500"), "{e}");
        assert!(!e.contains("preset"), "only what differs is named: {e}");
    }

    /// A real-airspace training cached before the recipe named its teacher
    /// (the rule's, then), or with an earlier teacher, is refused now that
    /// the teacher is the shared rule under the shield, and a file with the
    /// same teacher is read.
    #[test]
    fn a_real_stage_of_another_teacher_is_refused() {
        use agents::Controller;
        let now = StageSettings { teacher: Some(super::super::plan::REAL_TEACHER), ..settings(1_000) };
        assert_eq!(now.teacher, Some(Controller::shielded(agents::Baseline::RuleShared)));
        let earlier = |t| StageSettings { teacher: Some(t), ..settings(1_000) };
        for before in [
            settings(1_000),
            earlier(Controller::alone(agents::Baseline::Rule)),
            earlier(Controller::shielded(agents::Baseline::Rule)),
        ] {
            let file = StageFile::Timed { result: true, seconds: 1.0, settings: Some(before), machine: None };
            let e = file.checked(Path::new("train-real-jp-central.json"), &now).unwrap_err().to_string();
            assert!(e.contains("teacher"), "{e}");
        }
        let same =
            StageFile::Timed { result: true, seconds: 1.0, settings: Some(now.clone()), machine: None };
        assert!(same.checked(Path::new("s.json"), &now).unwrap().0);
        // The paper's stages leave it out: their files of before still match.
        assert!(!serde_json::to_string(&settings(1_000)).unwrap().contains("teacher"));
    }
}
