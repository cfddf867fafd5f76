//! Per-episode metrics from an episode record.
//!
//! A **conflict** is a pair of aircraft whose straight-line extrapolation at
//! a decision step (each at its speed along its heading) brings them within
//! the separation distance within [`CONFLICT_LOOK_AHEAD_S`] — the state-based
//! detection of BlueSky's ASAS and of the Metropolis and Hoekstra capacity
//! studies. For relative position `d` and velocity `v`, the closest approach
//! is at `t* = clamp(−d·v / |v|², 0, T)` and the pair is in conflict when
//! `|d + v t*| < separation`. An episode counts each pair once, however many
//! steps it stays in conflict.

use agents::{AircraftState, EpisodeRecord};
use airspace::units::to_nmi;
use glam::DVec2;
use scenarios::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

/// How far ahead a conflict is predicted, s: BlueSky's default look-ahead.
pub const CONFLICT_LOOK_AHEAD_S: f64 = 300.0;

/// What one test episode measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Episode seed.
    pub seed: u64,
    /// Aircraft that reached their goal without a loss of separation.
    pub score: usize,
    /// Losses of separation (pairs).
    pub los_events: usize,
    /// Aircraft that did not reach their goal (the paper's LOS figures
    /// count these: Table VI's 32 = 200 × (50 − 49.84)).
    pub aircraft_lost: usize,
    /// Closest distance between two aircraft, nmi: exact inside steps for
    /// pairs that lost separation, else the closest at the decision steps
    /// (infinite with never two aircraft airborne; JSON `null`).
    #[serde(with = "finite_or_null")]
    pub min_separation_nmi: f64,
    /// Advisories other than hold.
    pub advisories: usize,
    /// For a shielded policy: its decisions and the advisories its shield overrode.
    pub shield: Option<(u64, u64)>,
    /// Mean delay of the aircraft that reached their goal against flying the
    /// route at the entry speed from the scheduled entry time, s (negative:
    /// early; NaN with no aircraft at its goal, JSON `null`).
    #[serde(with = "finite_or_null")]
    pub mean_delay_s: f64,
    /// Pairs that were in conflict at some decision step (module docs).
    pub conflicts: usize,
    /// Losses of separation (pairs) whose pair had been in conflict at a
    /// decision step at or before the start of the step of the loss: the
    /// losses a state-based detection saw coming; at most `los_events`.
    /// `None` in records written before it was counted.
    #[serde(default)]
    pub conflicts_lost: Option<usize>,
    /// Flight time of every aircraft, h: each aircraft airborne at a
    /// decision step counts the step's length (to the next step's start).
    pub flight_hours: f64,
}

/// A number that JSON cannot hold (NaN, infinite) written as `null`, and
/// read back as NaN.
mod finite_or_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// Whether `a` and `b`, extrapolated on straight lines, come within
/// `separation` within `look_ahead` seconds.
pub fn in_conflict(a: &AircraftState, b: &AircraftState, separation: f64, look_ahead: f64) -> bool {
    let velocity = |s: &AircraftState| DVec2::new(s.heading.sin(), s.heading.cos()) * s.speed;
    let d = DVec2::new(b.x - a.x, b.y - a.y);
    let v = velocity(b) - velocity(a);
    let t =
        if v.length_squared() > 0.0 { (-d.dot(v) / v.length_squared()).clamp(0.0, look_ahead) } else { 0.0 };
    (d + v * t).length() < separation
}

/// Measures one recorded episode of `scenario`.
pub fn measure(record: &EpisodeRecord, scenario: &Scenario) -> EpisodeMetrics {
    let mut min_sep = f64::INFINITY;
    let mut advisories = 0;
    let separation = scenario.sim.separation;
    let mut conflicts = HashSet::new();
    let mut conflicts_lost = 0;
    let mut flight_seconds = 0.0;
    for (k, step) in record.steps.iter().enumerate() {
        let next = record.steps.get(k + 1).map_or(step.time + record.decision_step, |n| n.time);
        flight_seconds += step.aircraft.len() as f64 * (next - step.time);
        for (i, a) in step.aircraft.iter().enumerate() {
            if a.advisory != airspace::SpeedAdvisory::Hold {
                advisories += 1;
            }
            for b in &step.aircraft[i + 1..] {
                min_sep = min_sep.min(((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt());
                if in_conflict(a, b, separation, CONFLICT_LOOK_AHEAD_S) {
                    conflicts.insert((a.id.min(b.id), a.id.max(b.id)));
                }
            }
        }
        for l in &step.losses {
            min_sep = min_sep.min(l.min_distance);
            if conflicts.contains(&(l.pair[0], l.pair[1])) {
                conflicts_lost += 1;
            }
        }
    }
    let speed = scenario.performance.speed_initial;
    let goal = scenario.sim.goal_distance;
    let (mut delay, mut goals) = (0.0, 0usize);
    for g in record.steps.iter().flat_map(|s| &s.goals) {
        if let Ok(f) = record.flights.binary_search_by_key(&g.id, |f| f.id).map(|i| record.flights[i]) {
            let free = (scenario.sector.route(f.route).length() - goal) / speed;
            delay += g.time - f.scheduled - free;
            goals += 1;
        }
    }
    EpisodeMetrics {
        seed: record.seed,
        score: record.score(),
        los_events: record.los_events(),
        aircraft_lost: scenario.traffic.aircraft.saturating_sub(record.score()),
        min_separation_nmi: to_nmi(min_sep),
        advisories,
        mean_delay_s: if goals > 0 { delay / goals as f64 } else { f64::NAN },
        shield: None,
        conflicts: conflicts.len(),
        conflicts_lost: Some(conflicts_lost),
        flight_hours: flight_seconds / 3600.0,
    }
}
