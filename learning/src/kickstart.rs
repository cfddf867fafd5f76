//! Kickstarting: PPO with an extra cross-entropy towards a non-learned
//! teacher's advisories, its weight decaying to zero (Schmitt et al.,
//! *Kickstarting deep reinforcement learning*, 2018).
//!
//! The learner plays every episode itself; at every state it visits, the
//! teacher ([`Teacher`], a deterministic controller seeing the same
//! observation) names the advisory it would take, `a*`. An update's loss
//! gains
//!
//! ```text
//! c_t · L_teacher,   L_teacher = −E[ln π(a* | s)],
//! c_t = coef · max(0, 1 − e / episodes)
//! ```
//!
//! with `e` the episodes trained before the update. Since the learner, not
//! the teacher, plays, its best weights are always weights that played,
//! and past `episodes` the run is plain PPO.
//!
//! ```
//! use learning::kickstart::{Kickstart, Teacher};
//! let k = Kickstart { teacher: Teacher::Rule, coef: 1.0, episodes: 400 };
//! assert_eq!(k.coef_at(0), 1.0);
//! assert_eq!(k.coef_at(100), 0.75);
//! assert_eq!(k.coef_at(400), 0.0);
//! assert_eq!(k.coef_at(1_000), 0.0);
//! ```

use agents::{MvpPolicy, Policy, RulePolicy};
use scenarios::Scenario;
use serde::{Deserialize, Serialize};

/// The controller whose advisories a kickstarted learner is pulled towards.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Teacher {
    /// [`agents::RulePolicy`]: sequencing at meeting points, speed matching in trail.
    Rule,
    /// [`agents::MvpPolicy`]: the speed-only MVP resolver.
    Mvp,
}

impl Teacher {
    /// Every teacher.
    pub const ALL: [Teacher; 2] = [Teacher::Rule, Teacher::Mvp];

    /// The name used in flags and files.
    pub fn name(self) -> &'static str {
        match self {
            Teacher::Rule => "rule",
            Teacher::Mvp => "mvp",
        }
    }

    /// Parses [`Teacher::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The teacher for `scenario`, returning to its entry speed with no
    /// conflict. Deterministic: it draws nothing from the generator it is given.
    pub fn policy(self, scenario: &Scenario) -> Box<dyn Policy> {
        let nominal = scenario.performance.speed_initial;
        match self {
            Teacher::Rule => Box::new(RulePolicy::new(nominal)),
            Teacher::Mvp => Box::new(MvpPolicy::new(nominal)),
        }
    }
}

/// Kickstarting settings (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Kickstart {
    /// Whose advisories.
    pub teacher: Teacher,
    /// The weight of the teacher's cross-entropy at the first update.
    pub coef: f32,
    /// Training episodes over which the weight falls linearly to 0.
    pub episodes: u64,
}

impl Kickstart {
    /// The weight of the teacher's cross-entropy in the update that follows
    /// `episode` training episodes.
    pub fn coef_at(&self, episode: u64) -> f32 {
        let left = 1.0 - episode as f64 / self.episodes.max(1) as f64;
        // In [0, coef]: f32 is the losses' precision.
        #[allow(clippy::cast_possible_truncation)]
        let w = (f64::from(self.coef) * left.max(0.0)) as f32;
        w
    }
}
