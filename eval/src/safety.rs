//! Safety in the field's terms: rates per flight hour with exact upper
//! confidence bounds, and the domino effect of resolutions.
//!
//! Losses of separation (or conflicts) over an exposure of `T` flight hours
//! are counted as a Poisson process. With `k` events, the exact one-sided
//! upper bound of the rate at confidence `c` (Garwood's interval, the
//! Poisson form of Clopper–Pearson's) is `λ_U = χ²_c(2k + 2) / (2T)`. With
//! `k = 0` it is `−ln(1 − c) / T`: at 95 %, 2.996 / T, so 30,000 flight hours
//! without a loss bound its rate by 1e-4 per flight hour.
//!
//! A share of trials — the losses among the conflicts — gets the exact
//! one-sided upper bound of Clopper and Pearson: with `k` of `n`, the `p_U`
//! where `P(X ≤ k | n, p_U) = 1 − c`, which is the `c` quantile of
//! `Beta(k + 1, n − k)` (1 when `k = n`). With `k = 0` it is
//! `1 − (1 − c)^(1/n)`. One minus the share is the **intrusion prevention
//! rate** of Hoekstra's BlueSky studies (conflicts not ending in a loss).
//!
//! The **domino effect parameter** (Bilimoria; the Metropolis and Hoekstra
//! capacity studies) compares the conflicts of the same traffic with
//! resolutions on and off: `DEP = C_on / C_off − 1`. Above 0, resolutions
//! create more conflicts than they remove.
//!
//! ```
//! use eval::safety::upper_bound;
//!
//! // No event in 30,000 flight hours: −ln(0.05) / 30,000.
//! approx::assert_relative_eq!(upper_bound(0, 30_000.0, 0.95), 9.9858e-5, max_relative = 1e-4);
//! // One event: χ²₀.₉₅(4) / 2 = 4.7439 events over the exposure.
//! approx::assert_relative_eq!(upper_bound(1, 1.0, 0.95), 4.7439, max_relative = 1e-4);
//!
//! use eval::safety::share_upper_bound;
//! // No loss in 30 conflicts: 1 − 0.05^(1/30).
//! approx::assert_relative_eq!(share_upper_bound(0, 30, 0.95), 0.095034, max_relative = 1e-4);
//! // 5 of 10, by bisection on the binomial distribution by hand: 0.77756.
//! approx::assert_relative_eq!(share_upper_bound(5, 10, 0.95), 0.77756, max_relative = 1e-4);
//! ```

use crate::EpisodeMetrics;
use serde::{Deserialize, Serialize};
use statrs::distribution::{Beta, ChiSquared, ContinuousCDF};

/// The confidence of every bound this module reports.
pub const CONFIDENCE: f64 = 0.95;

/// The exact one-sided upper bound of a Poisson rate (module docs): events
/// per unit of `exposure`; infinite for no exposure.
pub fn upper_bound(events: u64, exposure: f64, confidence: f64) -> f64 {
    if exposure.is_nan() || exposure <= 0.0 {
        return f64::INFINITY;
    }
    let dof = 2.0 * events as f64 + 2.0;
    let chi2 = ChiSquared::new(dof).expect("a positive number of degrees of freedom");
    chi2.inverse_cdf(confidence) / (2.0 * exposure)
}

/// The exact one-sided upper bound of a share, `events` of `trials`, at
/// `confidence` (Clopper–Pearson, module docs); 1 with every trial an
/// event, or none.
pub fn share_upper_bound(events: u64, trials: u64, confidence: f64) -> f64 {
    if events >= trials {
        return 1.0;
    }
    let beta = Beta::new(events as f64 + 1.0, (trials - events) as f64).expect("positive shape parameters");
    beta.inverse_cdf(confidence)
}

/// Events among trials: the share and its upper bound at [`CONFIDENCE`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Share {
    /// Trials that were events.
    pub events: u64,
    /// Trials.
    pub trials: u64,
    /// `events / trials` (NaN with no trial; JSON `null`).
    pub share: f64,
    /// Its exact upper bound at [`CONFIDENCE`].
    pub upper_bound: f64,
}

impl Share {
    /// `events` of `trials`.
    pub fn of(events: u64, trials: u64) -> Self {
        let share = if trials > 0 { events as f64 / trials as f64 } else { f64::NAN };
        Self { events, trials, share, upper_bound: share_upper_bound(events, trials, CONFIDENCE) }
    }
}

/// Events over flight hours: the rate and its upper bound at [`CONFIDENCE`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    /// Events counted.
    pub events: u64,
    /// Events per flight hour.
    pub per_flight_hour: f64,
    /// Its exact upper bound per flight hour at [`CONFIDENCE`].
    pub upper_bound: f64,
}

impl Rate {
    /// `events` over `flight_hours`.
    pub fn of(events: u64, flight_hours: f64) -> Self {
        let per_flight_hour = if flight_hours > 0.0 { events as f64 / flight_hours } else { f64::NAN };
        Self { events, per_flight_hour, upper_bound: upper_bound(events, flight_hours, CONFIDENCE) }
    }
}

/// A policy's safety over a set of test episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Safety {
    /// Test episodes flown.
    pub episodes: usize,
    /// Their flight hours (every aircraft's).
    pub flight_hours: f64,
    /// Losses of separation (pairs).
    pub los: Rate,
    /// Aircraft lost to a loss of separation.
    pub aircraft_lost: Rate,
    /// Conflicts (pairs predicted within the look-ahead, [`crate::CONFLICT_LOOK_AHEAD_S`]).
    pub conflicts: Rate,
    /// The conflicts that ended in a loss of separation (one minus its
    /// share: the intrusion prevention rate); `None` where an episode's
    /// record predates the count.
    pub conflicts_lost: Option<Share>,
    /// Losses of separation whose pair was never predicted in conflict at
    /// a decision step before: the losses no state-based detection warned
    /// of (`None` as above).
    pub unpredicted_los: Option<u64>,
    /// Quantiles (0, 1, 5, 50 %) of each episode's closest approach, nmi.
    pub closest_approach_nmi: [f64; 4],
    /// Mean delay of the aircraft at their goal, s.
    pub mean_delay_s: f64,
}

impl Safety {
    /// Over `episodes`.
    pub fn of(episodes: &[EpisodeMetrics]) -> Self {
        let hours: f64 = episodes.iter().map(|e| e.flight_hours).sum();
        let sum = |f: fn(&EpisodeMetrics) -> usize| episodes.iter().map(f).sum::<usize>() as u64;
        // An episode that never had two aircraft airborne has no closest approach.
        let mut closest: Vec<f64> =
            episodes.iter().map(|e| e.min_separation_nmi).filter(|d| d.is_finite()).collect();
        closest.sort_by(f64::total_cmp);
        // The nearest rank: q in [0, 1] of a non-empty list.
        let quantile = |q: f64| {
            let last = closest.len().saturating_sub(1);
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let i = (last as f64 * q).round() as usize;
            closest.get(i).copied().unwrap_or(f64::NAN)
        };
        let lost: Option<u64> = episodes.iter().map(|e| e.conflicts_lost.map(|c| c as u64)).sum();
        let delays: Vec<f64> = episodes.iter().map(|e| e.mean_delay_s).filter(|d| d.is_finite()).collect();
        Self {
            episodes: episodes.len(),
            flight_hours: hours,
            los: Rate::of(sum(|e| e.los_events), hours),
            aircraft_lost: Rate::of(sum(|e| e.aircraft_lost), hours),
            conflicts: Rate::of(sum(|e| e.conflicts), hours),
            conflicts_lost: lost.map(|lost| Share::of(lost, sum(|e| e.conflicts))),
            unpredicted_los: lost.map(|lost| sum(|e| e.los_events) - lost),
            closest_approach_nmi: [quantile(0.0), quantile(0.01), quantile(0.05), quantile(0.5)],
            mean_delay_s: delays.iter().sum::<f64>() / delays.len().max(1) as f64,
        }
    }
}

/// The domino effect parameter, `C_on / C_off − 1`, from the conflicts of
/// the same episodes with resolutions on and off; `None` without conflicts off.
pub fn domino_effect(conflicts_on: u64, conflicts_off: u64) -> Option<f64> {
    (conflicts_off > 0).then(|| conflicts_on as f64 / conflicts_off as f64 - 1.0)
}
