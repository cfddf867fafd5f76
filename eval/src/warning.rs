//! Warning times: for each loss of separation, how long the pair had been
//! each other's intruders (under the intruder rule in use, as the agents saw
//! them: within the radius, among the nearest kept) before it, and how long
//! both aircraft had been airborne.
//!
//! The warning of a loss at time `t` is `t − t₀`, `t₀` the start of the
//! decision step from which, through the step of the loss, both aircraft
//! had each other in their observations at every decision; 0 when they did
//! not see each other at the last decision. Its airborne time is `t` minus
//! the later of the two entry times. A loss whose aircraft had both been
//! airborne for at least [`LATE_WARNING_S`] but with a warning under it is
//! **late**: the agents had the time but not the sight.
//!
//! ```
//! use eval::warning::{LosWarning, WarningSummary};
//!
//! let w = [
//!     LosWarning { warning_s: 30.0, airborne_s: 600.0 },  // late
//!     LosWarning { warning_s: 400.0, airborne_s: 600.0 }, // seen in time
//!     LosWarning { warning_s: 30.0, airborne_s: 60.0 },   // just entered
//! ];
//! let s = WarningSummary::of(&w);
//! assert_eq!((s.losses, s.airborne_long, s.late), (3, 2, 1));
//! ```

use agents::{Env, EpisodeObserver, StepView};
use airspace::AircraftId;
use serde::Serialize;

/// The warning under which a loss counts as late when both aircraft had
/// been airborne that long, s (3 min).
pub const LATE_WARNING_S: f64 = 180.0;

/// One loss of separation's warning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LosWarning {
    /// How long the pair had been mutual intruders, s.
    pub warning_s: f64,
    /// How long both had been airborne, s.
    pub airborne_s: f64,
}

/// Counts over many losses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct WarningSummary {
    /// Losses of separation (pairs).
    pub losses: usize,
    /// Those whose aircraft had both been airborne for at least [`LATE_WARNING_S`].
    pub airborne_long: usize,
    /// Of those, the ones with less warning than that.
    pub late: usize,
}

impl WarningSummary {
    /// The counts of `warnings`.
    pub fn of(warnings: &[LosWarning]) -> Self {
        let long = warnings.iter().filter(|w| w.airborne_s >= LATE_WARNING_S);
        Self {
            losses: warnings.len(),
            airborne_long: long.clone().count(),
            late: long.filter(|w| w.warning_s < LATE_WARNING_S).count(),
        }
    }
}

/// Watches one episode and collects each loss's [`LosWarning`].
#[derive(Debug, Clone, Default)]
pub struct WarningObserver {
    /// Pairs (lower id first) seen both ways at the last decision, with
    /// the start of their unbroken run, sorted.
    mutual: Vec<([AircraftId; 2], f64)>,
    /// Scratch: this decision's directed sightings, and the new runs.
    seen: Vec<(AircraftId, AircraftId)>,
    next: Vec<([AircraftId; 2], f64)>,
    /// Entry times by aircraft id (ids are dense from 0).
    entered: Vec<f64>,
    /// The warnings so far.
    pub warnings: Vec<LosWarning>,
}

impl EpisodeObserver for WarningObserver {
    fn before_step(&mut self, env: &Env) {
        for a in env.sim().aircraft() {
            let i = a.id.0 as usize;
            if self.entered.len() <= i {
                self.entered.resize(i + 1, f64::NAN);
            }
            self.entered[i] = a.entered;
        }
    }

    fn after_step(&mut self, step: &StepView<'_>) {
        let obs = step.observation;
        self.seen.clear();
        for g in &obs.groups {
            for (k, &own) in g.agents.iter().enumerate() {
                self.seen.extend(g.rows.intruder_range(k).map(|r| (own, g.intruder_ids[r])));
            }
        }
        self.seen.sort_unstable();
        self.next.clear();
        for &(a, b) in &self.seen {
            if a < b && self.seen.binary_search(&(b, a)).is_ok() {
                let since = match self.mutual.binary_search_by(|m| m.0.cmp(&[a, b])) {
                    Ok(i) => self.mutual[i].1,
                    Err(_) => obs.time,
                };
                self.next.push(([a, b], since));
            }
        }
        std::mem::swap(&mut self.mutual, &mut self.next);
        for l in &step.env.sim().events().losses {
            let since = self.mutual.binary_search_by(|m| m.0.cmp(&l.pair)).map(|i| self.mutual[i].1);
            let entered = |id: AircraftId| self.entered.get(id.0 as usize).copied().unwrap_or(f64::NAN);
            self.warnings.push(LosWarning {
                warning_s: since.map_or(0.0, |t| l.time - t),
                airborne_s: l.time - entered(l.pair[0]).max(entered(l.pair[1])),
            });
        }
    }
}
