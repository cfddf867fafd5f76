//! The non-learned controllers by name: one list for every place that
//! flies one (`--policy NAME`, a shield's fallback, a kickstart teacher).
//! A [`Baseline`] flies alone; a [`Controller`] is a baseline alone or
//! under the MVP shield (`shielded-NAME`).
//!
//! ```
//! use agents::{Baseline, Controller};
//! let a = scenarios::Scenario::builtin("a")?;
//! let mvp: Baseline = "mvp".parse()?;
//! assert_eq!(mvp.for_scenario(&a).make().name(), "mvp");
//! assert_eq!(Baseline::RuleShared.name(), "rule-shared");
//! assert!("tcas".parse::<Baseline>().is_err());
//! let taught: Controller = "shielded-rule-shared".parse()?;
//! assert_eq!(taught, Controller::shielded(Baseline::RuleShared));
//! assert_eq!(taught.for_scenario(&a).make().name(), "rule-shared+shield(mvp)");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::{HoldPolicy, MvpPolicy, PlanCache, PlannerPolicy, Policy, RandomPolicy, RulePolicy, Shield};
use scenarios::Scenario;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A non-learned controller. Its name is its [`Policy::name`].
#[derive(strum::IntoStaticStr, strum::EnumString, strum::VariantArray)]
#[strum(serialize_all = "kebab-case")]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Baseline {
    /// [`RandomPolicy`]: an advisory drawn uniformly.
    Random,
    /// [`HoldPolicy`]: every aircraft keeps its speed.
    Hold,
    /// [`RulePolicy::new`]: sequencing at meeting points (the later
    /// aircraft slows), speed matching in trail.
    Rule,
    /// [`RulePolicy::shared`]: the rule where the earlier aircraft of a
    /// short pair also speeds up.
    RuleShared,
    /// [`MvpPolicy`]: the speed-only MVP resolver, BlueSky's defaults.
    Mvp,
    /// [`PlannerPolicy`]: the centralised plan of the episode's whole
    /// traffic (privileged: a reference, not an onboard controller).
    Planner,
}

impl Baseline {
    /// The name used in flags and files.
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// Every baseline's name, `, `-separated, for messages.
    pub fn names() -> String {
        <Self as strum::VariantArray>::VARIANTS.iter().map(|b| b.name()).collect::<Vec<_>>().join(", ")
    }

    /// This controller for the policies flying `scenario` (a planner plans
    /// each episode once for all of them).
    pub fn for_scenario(self, scenario: &Scenario) -> Baselines {
        Baselines { baseline: self, scenario: Arc::new(scenario.clone()), plans: PlanCache::default() }
    }
}

/// A [`Baseline`] for one scenario's policies ([`Baseline::for_scenario`]).
#[derive(Clone)]
pub struct Baselines {
    baseline: Baseline,
    scenario: Arc<Scenario>,
    /// The planner's plans, shared by every policy made here.
    plans: PlanCache,
}

impl Baselines {
    /// One more policy of this controller.
    pub fn make(&self) -> Box<dyn Policy> {
        // The resolvers return to the scenario's initial speed.
        let nominal = self.scenario.performance.speed_initial;
        match self.baseline {
            Baseline::Random => Box::new(RandomPolicy),
            Baseline::Hold => Box::new(HoldPolicy),
            Baseline::Rule => Box::new(RulePolicy::new(nominal)),
            Baseline::RuleShared => Box::new(RulePolicy::shared(nominal)),
            Baseline::Mvp => Box::new(MvpPolicy::new(nominal)),
            Baseline::Planner => Box::new(PlannerPolicy::new(self.scenario.clone(), self.plans.clone())),
        }
    }
}

/// A baseline alone, or under the MVP shield with its default settings
/// ([`Shield::new`]: the baseline's advisory, MVP's where the shield
/// predicts a loss under it; `--policy NAME --shield mvp`). Named as the
/// baseline, or `shielded-NAME`, in flags and files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Controller {
    /// Whose advisories.
    pub baseline: Baseline,
    /// Whether under the MVP shield.
    pub shielded: bool,
}

impl Controller {
    /// The prefix of a shielded controller's name.
    const SHIELDED: &'static str = "shielded-";

    /// `baseline` alone.
    pub const fn alone(baseline: Baseline) -> Self {
        Self { baseline, shielded: false }
    }

    /// `baseline` under the MVP shield.
    pub const fn shielded(baseline: Baseline) -> Self {
        Self { baseline, shielded: true }
    }

    /// Every controller, each baseline alone then shielded.
    pub fn all() -> impl Iterator<Item = Self> {
        <Baseline as strum::VariantArray>::VARIANTS.iter().flat_map(|&b| [Self::alone(b), Self::shielded(b)])
    }

    /// This controller for the policies flying `scenario`.
    pub fn for_scenario(self, scenario: &Scenario) -> Controllers {
        Controllers {
            baseline: self.baseline.for_scenario(scenario),
            shield: self.shielded.then(|| Baseline::Mvp.for_scenario(scenario)),
        }
    }
}

impl std::fmt::Display for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let prefix = if self.shielded { Self::SHIELDED } else { "" };
        write!(f, "{prefix}{}", self.baseline.name())
    }
}

impl std::str::FromStr for Controller {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (shielded, name) = s.strip_prefix(Self::SHIELDED).map_or((false, s), |n| (true, n));
        let baseline = name.parse::<Baseline>().map_err(|_| {
            format!(
                "unknown controller `{s}`: expected a baseline ({}), alone or as shielded-NAME",
                Baseline::names()
            )
        })?;
        Ok(Self { baseline, shielded })
    }
}

impl TryFrom<String> for Controller {
    type Error = String;

    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl From<Controller> for String {
    fn from(c: Controller) -> Self {
        c.to_string()
    }
}

/// A [`Controller`] for one scenario's policies ([`Controller::for_scenario`]).
#[derive(Clone)]
pub struct Controllers {
    baseline: Baselines,
    /// The MVP fallback, if shielded.
    shield: Option<Baselines>,
}

impl Controllers {
    /// One more policy of this controller.
    pub fn make(&self) -> Box<dyn Policy> {
        match &self.shield {
            None => self.baseline.make(),
            Some(fallback) => Box::new(Shield::new(self.baseline.make(), fallback.make())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use strum::VariantArray;

    #[test]
    fn every_baseline_flies_under_its_own_name_and_parses_back() {
        let a = Scenario::builtin("a").unwrap();
        for &b in Baseline::VARIANTS {
            assert_eq!(b.for_scenario(&a).make().name(), b.name());
            assert_eq!(b.name().parse::<Baseline>(), Ok(b));
        }
        assert_eq!(Baseline::names(), "random, hold, rule, rule-shared, mvp, planner");
        for c in Controller::all() {
            let name = c.to_string();
            assert_eq!(name.parse(), Ok(c), "{name}");
        }
    }
}
