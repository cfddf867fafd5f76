//! The non-learned controllers by name: one list for every place that
//! flies one (`--policy NAME`, a shield's fallback, a kickstart teacher).
//! A [`Baseline`] flies alone; a [`Controller`](crate::Controller) is one
//! alone or under the MVP shield.
//!
//! ```
//! use agents::Baseline;
//! let a = scenarios::Scenario::builtin("a")?;
//! let mvp: Baseline = "mvp".parse()?;
//! assert_eq!(mvp.for_scenario(&a).make().name(), "mvp");
//! assert_eq!(Baseline::RuleShared.name(), "rule-shared");
//! assert!("tcas".parse::<Baseline>().is_err());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::mvp::MvpPolicy;
use crate::planner::{PlanCache, PlannerPolicy};
use crate::policy::{HoldPolicy, Policy, RandomPolicy, RulePolicy};
use scenarios::Scenario;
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
    }
}
