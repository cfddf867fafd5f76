//! Per-episode metrics from an episode record.

use agents::EpisodeRecord;
use airspace::units::to_nmi;
use scenarios::Scenario;
use serde::Serialize;

/// What one test episode measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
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
    /// pairs that lost separation, else the closest at the decision steps.
    pub min_separation_nmi: f64,
    /// Advisories other than hold.
    pub advisories: usize,
    /// For a shielded policy: its decisions and the advisories its shield overrode.
    pub shield: Option<(u64, u64)>,
    /// Mean delay of the aircraft that reached their goal against flying the
    /// route at the entry speed from the scheduled entry time, s (negative: early).
    pub mean_delay_s: f64,
}

/// Measures one recorded episode of `scenario`.
pub fn measure(record: &EpisodeRecord, scenario: &Scenario) -> EpisodeMetrics {
    let mut min_sep = f64::INFINITY;
    let mut advisories = 0;
    for step in &record.steps {
        for (i, a) in step.aircraft.iter().enumerate() {
            if a.advisory != airspace::SpeedAdvisory::Hold {
                advisories += 1;
            }
            for b in &step.aircraft[i + 1..] {
                min_sep = min_sep.min(((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt());
            }
        }
        for l in &step.losses {
            min_sep = min_sep.min(l.min_distance);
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
    }
}
