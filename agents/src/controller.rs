//! A controller by name: a [`Baseline`] alone or under the MVP shield
//! ([`Controller`], `shielded-NAME`), and a shield by name
//! ([`ShieldSpec`], `FALLBACK[:RULE[:HOLD]]`, its fallback any controller).
//! The names are what flags and files hold; `for_scenario` turns one into
//! the maker of the policies that fly a scenario.
//!
//! ```
//! use agents::{Baseline, Controller};
//! let a = scenarios::Scenario::builtin("a")?;
//! let taught: Controller = "shielded-rule-shared".parse()?;
//! assert_eq!(taught, Controller::shielded(Baseline::RuleShared));
//! assert_eq!(taught.for_scenario(&a).make().name(), "rule-shared+shield(mvp)");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::baseline::{Baseline, Baselines};
use crate::policy::Policy;
use crate::shield::{Shield, Substitution};
use scenarios::Scenario;
use serde::{Deserialize, Serialize};

/// A baseline alone, or under the MVP shield with its default settings
/// ([`ShieldSpec::default`]: the baseline's advisory, MVP's where the shield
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
            shield: self.shielded.then(|| Box::new(ShieldSpec::default().for_scenario(scenario))),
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
    /// The MVP shield, if shielded.
    shield: Option<Box<Shields>>,
}

impl Controllers {
    /// One more policy of this controller.
    pub fn make(&self) -> Box<dyn Policy> {
        match &self.shield {
            None => self.baseline.make(),
            Some(shield) => Box::new(shield.wrap(self.baseline.make())),
        }
    }
}

/// A shield by name, as command lines and the Python binding take it:
/// `FALLBACK[:RULE[:HOLD]]`, the fallback a [`Controller`] by its name (a
/// baseline, or one under the MVP shield: `shielded-rule-shared`), the
/// [`Substitution`] by its name (default `later-loss`) and the hold after
/// an override in whole seconds (default 0).
///
/// ```
/// use agents::{Baseline, Controller, ShieldSpec, Substitution};
/// let spec: ShieldSpec = "mvp:always".parse().unwrap();
/// let mvp = Controller::alone(Baseline::Mvp);
/// assert_eq!(spec, ShieldSpec { fallback: mvp, substitution: Substitution::Always, hold_s: 0 });
/// assert_eq!("rule".parse::<ShieldSpec>().unwrap().substitution, Substitution::LaterLoss);
/// assert_eq!("planner".parse::<ShieldSpec>().unwrap().fallback, Controller::alone(Baseline::Planner));
/// let taught = "shielded-rule-shared".parse::<ShieldSpec>().unwrap().fallback;
/// assert_eq!(taught, Controller::shielded(Baseline::RuleShared));
/// assert_eq!("mvp:later-loss:120".parse::<ShieldSpec>().unwrap().hold_s, 120);
/// assert!("mvp:sometimes".parse::<ShieldSpec>().is_err());
/// assert!("mvp:always:-5".parse::<ShieldSpec>().is_err());
/// assert_eq!("mvp".parse::<ShieldSpec>(), Ok(ShieldSpec::default()));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShieldSpec {
    /// What flies where the proposal is predicted unsafe.
    pub fallback: Controller,
    /// When it does.
    pub substitution: Substitution,
    /// How long an aircraft keeps flying the fallback after an override, s.
    pub hold_s: u32,
}

impl ShieldSpec {
    /// This shield for the policies flying `scenario` (a planner fallback
    /// plans each episode once for all of them).
    pub fn for_scenario(self, scenario: &Scenario) -> Shields {
        Shields {
            fallback: self.fallback.for_scenario(scenario),
            substitution: self.substitution,
            hold_s: self.hold_s,
        }
    }
}

/// The MVP shield with the default rule and no hold: `mvp`.
impl Default for ShieldSpec {
    fn default() -> Self {
        Self { fallback: Controller::alone(Baseline::Mvp), substitution: Substitution::default(), hold_s: 0 }
    }
}

/// A [`ShieldSpec`] for one scenario's policies ([`ShieldSpec::for_scenario`]).
#[derive(Clone)]
pub struct Shields {
    fallback: Controllers,
    substitution: Substitution,
    hold_s: u32,
}

impl Shields {
    /// `inner` under the shield.
    pub fn wrap(&self, inner: Box<dyn Policy>) -> Shield {
        let mut shield = Shield::new(inner, self.fallback.make()).with_substitution(self.substitution);
        shield.hold_s = f64::from(self.hold_s);
        shield
    }
}

impl std::str::FromStr for ShieldSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let mut parts = s.splitn(3, ':');
        let fallback = parts.next().unwrap_or_default();
        let rule = parts.next().unwrap_or(Substitution::default().name());
        let hold_s = match parts.next() {
            None => 0,
            Some(h) => h.parse::<u32>().map_err(|_| {
                format!(
                    "shield `{s}`: the hold after an override must be whole seconds, 0 or more (not `{h}`)"
                )
            })?,
        };
        let fallback = fallback
            .parse::<Controller>()
            .map_err(|e| format!("unknown shield `{s}`: expected FALLBACK[:RULE[:HOLD]]; {e}"))?;
        Ok(Self { fallback, substitution: rule.parse()?, hold_s })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_controller_parses_back_from_its_name() {
        for c in Controller::all() {
            let name = c.to_string();
            assert_eq!(name.parse(), Ok(c), "{name}");
        }
    }
}
