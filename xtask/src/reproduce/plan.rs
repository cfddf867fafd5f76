//! The experiment plan: profiles and their budgets, conditions, and the
//! stages (training runs and test cells) a profile runs.

use agents::Baseline;
use airspace::LosDetection;
use clap::ValueEnum;
use learning::{Framework, Precision, Preset};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
pub enum Profile {
    /// Every table on tiny budgets (CI): minutes.
    Smoke,
    /// Case A only, MAASA and D2MAV-A trained to the paper's convergence
    /// (or 500 episodes) against the baselines: 10–14 minutes on 2 cores, by
    /// CPU kind (the README's table).
    Quick,
    /// Every table in at most 2 hours on 2 cores: A 600 episodes, B and D
    /// 1,500, C 1,000 and its sweeps 700 (short of the paper's convergence
    /// on C and D; the cells say how far their budgets are below the paper's).
    Default,
    /// Cases A–D (main settings), MAASA and D2MAV-A, each trained to the
    /// paper's convergence or a budget sized from the convergence study
    /// (A 1,000, B 3,000, C and D 3,000 episodes), tested on 200 episodes:
    /// 1 h 28 min on 2 cores of an Intel Xeon (AVX-512), about 2 h 30 min
    /// expected on an AMD EPYC (AVX2), or its longest stage on a cluster.
    Converge,
    /// The paper's budget and PPO preset: 150k training episodes, 200 test episodes.
    Paper,
    /// Real airspace: two sectors of the suite where MVP falls short of
    /// the planner's ceiling, MAASA trained 1,000 episodes with the
    /// `c10f1` recipe ([`real_recipe`]) beside Hold, rule, MVP and the
    /// planner; 100 test episodes, exact detection.
    Real,
}

/// What a profile spends.
#[derive(Debug, Clone, Serialize)]
pub struct Budget {
    pub profile: Profile,
    /// Training episodes per run (a run stops earlier at the paper's convergence).
    pub train_episodes: u64,
    /// Per case (A–D), instead of `train_episodes`.
    pub per_case: Option<[u64; 4]>,
    /// For the sweep conditions on C (Tables VI–VII), instead of C's.
    pub sweep_episodes: Option<u64>,
    pub test_episodes: usize,
    /// Aircraft per episode, when the profile shrinks episodes.
    pub aircraft: Option<usize>,
    pub cases: Vec<Case>,
    /// Table VI–VII's conditions on case C.
    pub sweeps: bool,
    /// PPO settings where the paper is silent.
    pub preset: Preset,
    /// Arithmetic of the network's matrix products (training and tests).
    pub precision: Precision,
    /// Sectors of the real-airspace suite (`scenarios::Scenario::suite`).
    pub real: Vec<Sector>,
    /// Training episodes of each real sector's run.
    pub real_episodes: u64,
}

impl Budget {
    pub fn of(p: Profile) -> Self {
        let all = Case::ALL.to_vec();
        let budget = |train_episodes, test_episodes, cases, sweeps, preset| Budget {
            profile: p,
            train_episodes,
            per_case: None,
            sweep_episodes: None,
            test_episodes,
            aircraft: None,
            cases,
            sweeps,
            preset,
            precision: Precision::F32,
            real: Vec::new(),
            real_episodes: 0,
        };
        match p {
            Profile::Smoke => Budget {
                aircraft: Some(6),
                real: vec![Sector("jp-central")],
                real_episodes: 2,
                ..budget(2, 2, all, true, Preset::Tuned)
            },
            // Measured (docs/convergence.md, "The budget is the schedule"): the
            // learning rate anneals to 0 over the budget, and on a budget of
            // 500 MAASA's and D2MAV-A's seed 1 reach rolling means of 49.80
            // and 49.96 and their best weights test at 50.00, 0 aircraft
            // lost (200 episodes); on 600, all three MAASA seeds ≥ 49.96.
            Profile::Quick => budget(500, 100, vec![Case::A], false, Preset::Tuned),
            // Sized from measured runs (docs/convergence.md, "The budget is
            // the schedule"; the learning rate anneals to 0 over the
            // budget): MAASA's seed 1 reaches rolling means of 49.96 on A's
            // 600 and B's 1,500, 49.71 on C's 1,000 (D2MAV-A 43.40) and
            // 49.39 on D's 1,500, where D's 1,200 gave 39.60. The eight
            // sweep runs are over half the training on C's 1,000: with
            // them there, a run on these budgets still had five trainings
            // to go at 1 h 34 min, projected at 1 h 58 min to 2 h 2 min
            // (docs/convergence.md, "At B and D 1,500"), so
            // the sweeps get 700.
            Profile::Default => Budget {
                per_case: Some([600, 1_500, 1_000, 1_500]),
                sweep_episodes: Some(700),
                ..budget(1_000, 40, all, true, Preset::Tuned)
            },
            // The study: A converges inside 1,000 (four runs of the two
            // frameworks, at 913–991), B inside 3,000 (2,675 and 2,609), C
            // nearly inside 1,500 (49.93); 3,000 leaves C and D room.
            Profile::Converge => Budget {
                per_case: Some([1_000, 3_000, 3_000, 3_000]),
                ..budget(3_000, 200, all, false, Preset::Tuned)
            },
            Profile::Paper => budget(150_000, 200, all, true, Preset::Paper),
            // docs/real-airspace.md, "Kickstarting from the rule policy": on
            // 1,000 episodes the recipe's seed-1 runs test at 43.74 and
            // 39.86 (MVP 39.58 and 41.14): one sector above MVP, one below.
            // Two trainings side by side: measured 21 min 17 s in all on the
            // AVX2 EPYC ("The `real` profile" there), inside 2 hours.
            Profile::Real => Budget {
                real: ["jp-central", "de-south"].map(Sector).to_vec(),
                real_episodes: 1_000,
                ..budget(0, 100, Vec::new(), false, Preset::Tuned)
            },
        }
    }
}

impl Budget {
    /// Training episodes for a run under `c`.
    pub fn episodes(&self, c: &Condition) -> u64 {
        match self.sweep_episodes {
            Some(e) if !c.is_main() => e,
            _ => self.per_case.map_or(self.train_episodes, |p| p[c.case as usize]),
        }
    }

    /// The training budget, for the report.
    pub fn describe(&self) -> String {
        let mut per_run = match self.per_case {
            None => self.train_episodes.to_string(),
            Some(p) => self
                .cases
                .iter()
                .map(|&c| format!("{} on {}", p[c as usize], c.label()))
                .collect::<Vec<_>>()
                .join(", "),
        };
        if let Some(e) = self.sweep_episodes.filter(|_| self.sweeps) {
            per_run.push_str(&format!(", {e} on C's sweeps (Tables VI–VII)"));
        }
        let paper = (!self.cases.is_empty())
            .then(|| format!("up to {per_run} training episodes per run (stopping at convergence)"));
        let real = (!self.real.is_empty()).then(|| {
            let names: Vec<&str> = self.real.iter().map(|s| s.0).collect();
            format!("{} training episodes on each real sector ({})", self.real_episodes, names.join(", "))
        });
        paper.into_iter().chain(real).collect::<Vec<_>>().join("; ")
    }
}

/// A sector of the real-airspace suite, by its name there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Sector(pub &'static str);

/// The teacher of the real-airspace recipe: the rule with shared
/// sequencing under the MVP shield, a learner taught by it scoring at least
/// what one taught by the first rule under the shield scored, with about
/// half the delay, on every sector tried (`docs/real-airspace.md`, "Taught
/// by the shared rule").
pub const REAL_TEACHER: agents::Controller = agents::Controller::shielded(Baseline::RuleShared);

/// The recipe of the real-airspace runs (`docs/real-airspace.md`, `c10f1`):
/// MAASA, preset `ours`, the `reachable` intruder rule, kickstarted from
/// [`REAL_TEACHER`] with a weight of 10 falling linearly to a floor of 1 at
/// episode 1,000. Seed-for-seed the runs of the study's records.
pub fn real_recipe(episodes: u64, seed: u64) -> learning::TrainConfig {
    use learning::kickstart::Kickstart;
    let mut c = learning::TrainConfig::preset(Preset::Tuned, Framework::Maasa, episodes, seed);
    c.env.intruders = agents::IntruderRule::Reachable;
    c.kickstart =
        Some(Kickstart { teacher: REAL_TEACHER, coef: 10.0, episodes: 1_000, floor: 1.0, critical: 1.0 });
    c
}

/// What the real-airspace table flies on every sector.
pub const REAL_TESTED: [Tested; 6] = [
    Tested::Baseline(Baseline::Hold),
    Tested::Baseline(Baseline::Rule),
    Tested::Baseline(Baseline::RuleShared),
    Tested::Baseline(Baseline::Mvp),
    Tested::Baseline(Baseline::Planner),
    Tested::Learned(Framework::Maasa),
];

/// A case study of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Case {
    A,
    B,
    C,
    D,
}

impl Case {
    pub const ALL: [Case; 4] = [Case::A, Case::B, Case::C, Case::D];

    /// The built-in scenario's name.
    pub fn key(self) -> &'static str {
        match self {
            Case::A => "a",
            Case::B => "b",
            Case::C => "c",
            Case::D => "d",
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Case::A => "A",
            Case::B => "B",
            Case::C => "C",
            Case::D => "D",
        }
    }
}

/// One experimental condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition {
    pub case: Case,
    /// Reward functions (Table VI).
    pub models: usize,
    /// Longest inter-arrival gap, minutes (Table VII).
    pub interarrival_max: f64,
}

impl Condition {
    /// The paper's main setting of a case: 3 models, 3–6 min.
    pub fn main(case: Case) -> Self {
        Self { case, models: 3, interarrival_max: 6.0 }
    }

    /// Whether this is a case's main setting (Tables IV, V, VIII, IX).
    pub fn is_main(&self) -> bool {
        self.models == 3 && self.interarrival_max == 6.0
    }

    pub fn key(&self) -> String {
        format!("{}-m{}-i{}", self.case.key(), self.models, self.interarrival_max)
    }
}

/// What a test cell flies: a learned framework, or a baseline (the
/// planner the real-airspace table's ceiling).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tested {
    Learned(Framework),
    Baseline(Baseline),
}

impl Tested {
    pub const BASELINES: [Tested; 4] = [
        Tested::Baseline(Baseline::Random),
        Tested::Baseline(Baseline::Hold),
        Tested::Baseline(Baseline::Rule),
        Tested::Baseline(Baseline::Mvp),
    ];

    pub fn key(self) -> &'static str {
        match self {
            Tested::Learned(f) => f.name(),
            Tested::Baseline(b) => b.name(),
        }
    }
}

pub const FRAMEWORKS: [Framework; 2] = [Framework::Maasa, Framework::D2mavA];

/// Whether a test cell flies its policy alone or under the runtime-assurance
/// shield (`agents::Shield`, fallback MVP and the default substitution rule,
/// as `eval --shield mvp`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guard {
    Bare,
    Shielded,
}

impl Guard {
    /// The shield, as `eval --shield` names it (`agents::ShieldSpec`).
    pub fn shield(self) -> Option<String> {
        match self {
            Guard::Bare => None,
            Guard::Shielded => Some(format!("mvp:{}", agents::Substitution::default().name())),
        }
    }

    /// The suffix of a test stage's name: none when bare (so bare stage
    /// files keep the names they had before shields); the shield with its
    /// rule otherwise (so a cache of another rule is not taken for this one).
    fn suffix(self) -> String {
        self.shield().map_or(String::new(), |s| format!("-shield-{}", s.replace(':', "-")))
    }
}
/// Every test runs under both detections: ours for the tables, the paper's
/// beside it.
pub const DETECTIONS: [LosDetection; 2] = [LosDetection::Exact, LosDetection::IntrudersAtSteps];

/// The conditions of a budget, main settings first.
pub fn conditions(budget: &Budget) -> Vec<Condition> {
    let mut out: Vec<Condition> = budget.cases.iter().map(|&c| Condition::main(c)).collect();
    if budget.sweeps {
        for models in [1, 5] {
            out.push(Condition { models, ..Condition::main(Case::C) });
        }
        for interarrival_max in [8.0, 10.0] {
            out.push(Condition { interarrival_max, ..Condition::main(Case::C) });
        }
    }
    out
}

/// The test cells of a condition: every policy alone, and on a main
/// setting every policy but MVP (the shield's own fallback) also shielded.
pub fn tested(c: &Condition) -> Vec<(Tested, Guard)> {
    let mut bare: Vec<Tested> = FRAMEWORKS.iter().map(|&f| Tested::Learned(f)).collect();
    if c.is_main() {
        bare.extend(Tested::BASELINES);
    }
    let mut out: Vec<(Tested, Guard)> = bare.iter().map(|&t| (t, Guard::Bare)).collect();
    if c.is_main() {
        out.extend(
            bare.iter().filter(|&&t| t != Tested::Baseline(Baseline::Mvp)).map(|&t| (t, Guard::Shielded)),
        );
    }
    out
}

/// One unit of a profile's work, runnable on its own (`--stage`): a
/// training run, or a test cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stage {
    Train(Condition, Framework),
    Test(Condition, Tested, LosDetection, Guard),
    /// MAASA trained on a real sector with [`real_recipe`].
    TrainReal(Sector),
    /// A policy of [`REAL_TESTED`] on a real sector, alone, exact detection.
    TestReal(Sector, Tested),
}

impl Stage {
    /// The stage's name: its result is `OUT/stages/NAME.json`.
    pub fn name(&self) -> String {
        match self {
            Stage::Train(c, f) => format!("train-{}-{}", c.key(), f.name()),
            Stage::Test(c, t, d, g) => format!("test-{}-{}-{}{}", c.key(), t.key(), d.name(), g.suffix()),
            Stage::TrainReal(s) => format!("train-real-{}-maasa", s.0),
            Stage::TestReal(s, t) => format!("test-real-{}-{}-exact", s.0, t.key()),
        }
    }

    /// The stage whose result this one reads: a learned policy's test needs its training.
    pub fn needs(&self) -> Option<Stage> {
        match *self {
            Stage::Test(c, Tested::Learned(f), _, _) => Some(Stage::Train(c, f)),
            Stage::TestReal(s, Tested::Learned(_)) => Some(Stage::TrainReal(s)),
            _ => None,
        }
    }

    /// 0 for a stage that needs nothing, 1 for one that needs a wave-0 stage:
    /// a batch engine runs wave 0, then wave 1.
    pub fn wave(&self) -> usize {
        usize::from(self.needs().is_some())
    }
}

/// What a stage's result depends on beyond its name (which holds the
/// condition, the policy, the detection and the shield): the budget's
/// settings it ran under. Kept in the stage's file, so that a rerun into a
/// folder written under another budget stops instead of reusing its results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageSettings {
    /// The training run's episodes (a learned policy's test: those of the
    /// run it tests); `None` for a baseline's test.
    pub train_episodes: Option<u64>,
    /// `None` for a training run.
    pub test_episodes: Option<usize>,
    pub aircraft: Option<usize>,
    /// `None` for a baseline's test, which no PPO setting touches.
    pub preset: Option<Preset>,
    pub precision: Option<Precision>,
    /// A real-airspace run's teacher (its training, and its learned
    /// policy's test); left out elsewhere, so the paper's stage files of
    /// before it stay valid, and a real stage of another teacher is refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teacher: Option<agents::Controller>,
}

impl Budget {
    /// The settings `stage` runs under.
    pub fn settings(&self, stage: &Stage) -> StageSettings {
        let (episodes, learned, test) = match *stage {
            Stage::Train(c, _) => (self.episodes(&c), true, false),
            Stage::Test(c, t, _, _) => (self.episodes(&c), matches!(t, Tested::Learned(_)), true),
            Stage::TrainReal(_) => (self.real_episodes, true, false),
            Stage::TestReal(_, t) => (self.real_episodes, matches!(t, Tested::Learned(_)), true),
        };
        let real = matches!(stage, Stage::TrainReal(_) | Stage::TestReal(..));
        StageSettings {
            train_episodes: learned.then_some(episodes),
            test_episodes: test.then_some(self.test_episodes),
            aircraft: self.aircraft,
            preset: learned.then_some(self.preset),
            precision: learned.then_some(self.precision),
            teacher: (real && learned).then_some(REAL_TEACHER),
        }
    }
}

/// Every stage of a budget, in the order a single process runs them: wave
/// 0 first, so that each wave is one range of indices (a job array's).
pub fn stages(budget: &Budget) -> Vec<Stage> {
    let mut out = Vec::new();
    for c in conditions(budget) {
        out.extend(FRAMEWORKS.iter().map(|&f| Stage::Train(c, f)));
        for (t, g) in tested(&c) {
            out.extend(DETECTIONS.iter().map(|&d| Stage::Test(c, t, d, g)));
        }
    }
    for &s in &budget.real {
        out.push(Stage::TrainReal(s));
        out.extend(REAL_TESTED.iter().map(|&t| Stage::TestReal(s, t)));
    }
    out.sort_by_key(Stage::wave);
    out
}

#[derive(Serialize)]
struct StageInfo {
    index: usize,
    name: String,
    wave: usize,
    needs: Vec<String>,
    /// A training stage's episode budget (absent for a test stage).
    #[serde(skip_serializing_if = "Option::is_none")]
    episodes: Option<u64>,
}

/// The run, in named steps: plan the stages, run them (or one, or list
/// them), collect their outputs, measure the latency, write the report.
/// Prints the stages (index, name, wave, what each needs), or as JSON.
pub fn list(all: &[Stage], budget: &Budget, json: bool) -> anyhow::Result<()> {
    let infos: Vec<StageInfo> = all
        .iter()
        .enumerate()
        .map(|(index, s)| StageInfo {
            index,
            name: s.name(),
            wave: s.wave(),
            needs: s.needs().iter().map(Stage::name).collect(),
            episodes: match s {
                Stage::Train(c, _) => Some(budget.episodes(c)),
                Stage::TrainReal(_) => Some(budget.real_episodes),
                Stage::Test(..) | Stage::TestReal(..) => None,
            },
        })
        .collect();
    if json {
        println!("{}", serde_json::to_string_pretty(&infos)?);
    } else {
        for i in &infos {
            let needs =
                if i.needs.is_empty() { String::new() } else { format!("  needs {}", i.needs.join(", ")) };
            let budget = i.episodes.map_or(String::new(), |e| format!("  ({e} episodes)"));
            println!("{:>4}  wave {}  {}{budget}{needs}", i.index, i.wave, i.name);
        }
    }
    Ok(())
}

/// The stage `--stage` or `--stage-index` names, if either does.
pub fn chosen_stage(
    (stage, index): (Option<&str>, Option<usize>),
    profile: Profile,
    all: &[Stage],
) -> anyhow::Result<Option<Stage>> {
    use anyhow::Context as _;
    Ok(match (stage, index) {
        (Some(name), _) => Some(
            *all.iter()
                .find(|s| s.name() == name)
                .with_context(|| format!("no stage `{name}` in profile {:?} (see --list-stages)", profile))?,
        ),
        (None, Some(i)) => Some(*all.get(i).with_context(|| {
            format!("--stage-index {i}: profile {:?} has stages 0 to {}", profile, all.len() - 1)
        })?),
        (None, None) => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stage_settings_follow_its_budget() {
        let mut b = Budget::of(Profile::Default);
        let c = Condition::main(Case::B);
        let train = Stage::Train(c, Framework::Maasa);
        let learned = Stage::Test(c, Tested::Learned(Framework::Maasa), LosDetection::Exact, Guard::Bare);
        let rule = Stage::Test(c, Tested::Baseline(Baseline::Rule), LosDetection::Exact, Guard::Bare);
        let s = b.settings(&learned);
        assert_eq!(
            (s.train_episodes, s.test_episodes, s.preset),
            (Some(1_500), Some(40), Some(Preset::Tuned))
        );
        assert_eq!(b.settings(&train).test_episodes, None);
        let baseline = b.settings(&rule);
        assert_eq!((baseline.train_episodes, baseline.preset, baseline.precision), (None, None, None));
        // A budget change reaches the training and its tests, not a baseline's test.
        let before = (b.settings(&train), b.settings(&learned));
        b.per_case = Some([600, 3_000, 1_000, 1_500]);
        assert_ne!(b.settings(&train), before.0);
        assert_ne!(b.settings(&learned), before.1);
        assert_eq!(b.settings(&rule), baseline);
    }

    #[test]
    fn sweeps_take_their_own_budget_or_else_cs() {
        let mut b = Budget { per_case: Some([10, 20, 30, 40]), ..Budget::of(Profile::Smoke) };
        let sweeps: Vec<Condition> = conditions(&b).into_iter().filter(|c| !c.is_main()).collect();
        assert_eq!(sweeps.len(), 4);
        assert!(sweeps.iter().all(|c| b.episodes(c) == 30));
        b.sweep_episodes = Some(7);
        assert!(sweeps.iter().all(|c| b.episodes(c) == 7));
        let main: Vec<u64> = Case::ALL.iter().map(|&c| b.episodes(&Condition::main(c))).collect();
        assert_eq!(main, [10, 20, 30, 40]);
        assert!(b.describe().contains(
            "30 on C, 40 on D, 7 on C's sweeps (Tables VI–VII) training episodes per run (stopping"
        ));
    }
}
