//! Density stress: one sector flown at several traffic densities, to find
//! where each policy breaks down.
//!
//! A [`Level`] is an inter-arrival window on each route and a number of
//! aircraft an episode (the paper's: 3–6 min, 50). At each level a policy's
//! figures ([`StressRow`]) are the share of the aircraft flown that reach
//! their exit without a loss of separation (the paper's score over the
//! aircraft flown), the aircraft lost per 100 flown, the losses of
//! separation per flight hour with their exact 95 % upper bound
//! ([`crate::safety`]: the density frontier, in the field's terms), and for
//! a shielded policy the share of its decisions overridden.
//!
//! ```
//! use eval::stress::Level;
//! let l: Level = "1.5-3x150".parse()?;
//! assert_eq!(l, Level { interarrival_min: 1.5, interarrival_max: 3.0, aircraft: 150 });
//! assert_eq!(l.label(), "1.5–3 min, 150 aircraft");
//! assert!("3-6".parse::<Level>().is_err());
//! # Ok::<(), eval::stress::LevelError>(())
//! ```

use crate::Evaluation;
use airspace::TrafficError;
use scenarios::Scenario;
use serde::Serialize;

/// The default densities, from the paper's to four times its traffic.
pub const DEFAULT_LEVELS: &str = "3-6x50,2-5x75,2-4x100,1.5-3x150,1-2x200";

/// One density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Level {
    /// The shortest gap between two entries on a route, min.
    pub interarrival_min: f64,
    /// The longest, min.
    pub interarrival_max: f64,
    /// Aircraft an episode.
    pub aircraft: usize,
}

/// A level that is not `MIN-MAXxAIRCRAFT` with `0 < MIN ≤ MAX` and 1 to
/// 10,000 aircraft.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not MIN-MAXxAIRCRAFT with 0 < MIN <= MAX minutes and 1 to 10,000 aircraft (e.g. 1-2x200)")]
pub struct LevelError(pub String);

impl std::str::FromStr for Level {
    type Err = LevelError;

    fn from_str(text: &str) -> Result<Self, LevelError> {
        let bad = || LevelError(text.to_owned());
        let (window, aircraft) = text.trim().split_once('x').ok_or_else(bad)?;
        let (lo, hi) = window.split_once('-').ok_or_else(bad)?;
        let (lo, hi): (f64, f64) = (lo.parse().map_err(|_| bad())?, hi.parse().map_err(|_| bad())?);
        let aircraft: usize = aircraft.parse().map_err(|_| bad())?;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi && (1..=10_000).contains(&aircraft)) {
            return Err(bad());
        }
        Ok(Level { interarrival_min: lo, interarrival_max: hi, aircraft })
    }
}

/// Levels separated by commas.
pub fn levels(text: &str) -> Result<Vec<Level>, LevelError> {
    text.split(',').map(str::parse).collect()
}

impl Level {
    /// `MIN–MAX min, N aircraft`.
    pub fn label(&self) -> String {
        format!("{}–{} min, {} aircraft", self.interarrival_min, self.interarrival_max, self.aircraft)
    }

    /// `base` with this level's traffic.
    pub fn apply(&self, base: &Scenario) -> Result<Scenario, TrafficError> {
        let mut scenario = base.clone();
        scenario.traffic.interarrival_min = self.interarrival_min * 60.0;
        scenario.traffic.interarrival_max = self.interarrival_max * 60.0;
        scenario.traffic.aircraft = self.aircraft;
        scenario.traffic.validate()?;
        Ok(scenario)
    }
}

/// One policy at one level.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StressRow {
    /// The policy's name (with its shield).
    pub policy: String,
    /// The level's window, min.
    pub interarrival_min: f64,
    /// The level's window, min.
    pub interarrival_max: f64,
    /// Aircraft an episode.
    pub aircraft: usize,
    /// Test episodes.
    pub episodes: usize,
    /// Percent of the aircraft flown that reached their exit without a LOS.
    pub reached_pct: f64,
    /// Aircraft lost to LOS per 100 flown.
    pub lost_per_100: f64,
    /// Flight hours flown (every aircraft's).
    pub flight_hours: f64,
    /// Losses of separation (pairs) per flight hour.
    pub los_per_flight_hour: f64,
    /// Its exact upper bound at 95 % ([`crate::safety::Rate`]).
    pub los_bound_per_flight_hour: f64,
    /// Percent of decisions overridden, for a shielded policy.
    pub override_pct: Option<f64>,
}

impl StressRow {
    /// The figures of `e`, an evaluation of `policy` at `level`.
    pub fn of(policy: String, level: &Level, e: &Evaluation) -> Self {
        let episodes = e.episodes.len();
        let flown = (episodes * level.aircraft) as f64;
        let safety = crate::safety::Safety::of(&e.episodes);
        StressRow {
            policy,
            interarrival_min: level.interarrival_min,
            interarrival_max: level.interarrival_max,
            aircraft: level.aircraft,
            episodes,
            reached_pct: 100.0 * e.score.mean * episodes as f64 / flown,
            lost_per_100: 100.0 * e.aircraft_lost as f64 / flown,
            flight_hours: safety.flight_hours,
            los_per_flight_hour: safety.los.per_flight_hour,
            los_bound_per_flight_hour: safety.los.upper_bound,
            override_pct: e.shield.map(|(d, o)| 100.0 * o as f64 / d.max(1) as f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_parse_and_refuse_nonsense() {
        let l = levels("3-6x50, 1.5-3x150").unwrap();
        assert_eq!(l[1], Level { interarrival_min: 1.5, interarrival_max: 3.0, aircraft: 150 });
        for bad in ["3-6", "6-3x50", "0-1x5", "1-2x0", "a-bx5", "1-2x99999", "inf-infx5"] {
            assert!(levels(bad).is_err(), "{bad}");
        }
        assert_eq!(levels(DEFAULT_LEVELS).unwrap().len(), 5);
    }

    /// By hand: 4 episodes of 50 aircraft, a mean score of 45 and 24
    /// aircraft lost: 90 % reached, 12 lost per 100; 30 overrides in 600
    /// decisions: 5 %; 2 LOS in 4 × 25 flight hours: 0.02 per flight hour,
    /// bounded at 95 % by χ²₀.₉₅(6) / (2 · 100) = 12.5916 / 200 = 0.062958.
    #[test]
    fn a_rows_figures_are_shares_of_the_aircraft_flown() {
        let hold = |_m: usize| Box::new(agents::HoldPolicy) as Box<dyn agents::Policy>;
        let mut e = crate::evaluate(&Scenario::builtin("b").unwrap(), &Default::default(), &hold, 4, 1);
        e.score.mean = 45.0;
        e.aircraft_lost = 24;
        e.shield = Some((600, 30));
        for (episode, los) in e.episodes.iter_mut().zip([0, 1, 0, 1]) {
            episode.flight_hours = 25.0;
            episode.los_events = los;
            episode.conflicts_lost = Some(los);
        }
        let level = Level { interarrival_min: 3.0, interarrival_max: 6.0, aircraft: 50 };
        let r = StressRow::of("p".into(), &level, &e);
        assert_eq!((r.episodes, r.reached_pct, r.lost_per_100, r.override_pct), (4, 90.0, 12.0, Some(5.0)));
        assert_eq!((r.flight_hours, r.los_per_flight_hour), (100.0, 0.02));
        approx::assert_relative_eq!(r.los_bound_per_flight_hour, 0.062958, max_relative = 1e-4);
    }
}
