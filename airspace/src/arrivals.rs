//! Arrivals: when and on which route each aircraft of an episode enters.
//!
//! Every route is its own renewal process, its first aircraft at time 0 and
//! each next one a uniform draw from the inter-arrival window later (the
//! paper's BlueSky set-up). The streams of all routes are merged in time
//! order and the first `aircraft` arrivals make the episode, so the total is
//! split over the routes about evenly, by the traffic itself.

use crate::error::TrafficError;
use crate::performance::Performance;
use crate::units::minutes;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The most aircraft an episode may send: far above any real sector's
/// traffic (the paper's is 50), and small enough that an episode's buffers
/// and its quadratic pair checks stay within a laptop's memory and seconds.
pub const MAX_AIRCRAFT: usize = 10_000;

/// The traffic of one episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrafficConfig {
    /// Aircraft per episode (the paper: 50).
    pub aircraft: usize,
    /// Shortest time between two arrivals on one route, s (the paper: 3 min).
    pub interarrival_min: f64,
    /// Longest time between two arrivals on one route, s (the paper: 6 min).
    pub interarrival_max: f64,
}

impl Default for TrafficConfig {
    fn default() -> Self {
        Self { aircraft: 50, interarrival_min: minutes(3.0), interarrival_max: minutes(6.0) }
    }
}

impl TrafficConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), TrafficError> {
        if self.aircraft == 0 {
            return Err(TrafficError::NoAircraft);
        }
        if self.aircraft > MAX_AIRCRAFT {
            return Err(TrafficError::TooManyAircraft { got: self.aircraft, max: MAX_AIRCRAFT });
        }
        let (min, max) = (self.interarrival_min, self.interarrival_max);
        if !(min.is_finite() && max.is_finite() && min > 0.0 && min <= max) {
            return Err(TrafficError::Window { min, max });
        }
        Ok(())
    }
}

/// One scheduled arrival.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Arrival {
    /// Scheduled entry time from the episode start, s.
    pub time: f64,
    /// Route index.
    pub route: usize,
    /// The aircraft's envelope.
    pub performance: Performance,
}

/// Draws an episode's arrivals over `routes` routes, in time order (ties by
/// route index), every aircraft of type `performance`.
pub fn schedule(
    routes: usize,
    traffic: &TrafficConfig,
    performance: Performance,
    rng: &mut impl Rng,
) -> Result<Vec<Arrival>, TrafficError> {
    traffic.validate()?;
    if routes == 0 {
        return Err(TrafficError::NoRoutes);
    }
    let mut next = vec![0.0_f64; routes];
    let mut out = Vec::with_capacity(traffic.aircraft);
    while out.len() < traffic.aircraft {
        let (route, &time) =
            next.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).expect("at least one route");
        out.push(Arrival { time, route, performance });
        // `gen_range` refuses an empty range; a window of one value is a fixed gap.
        let gap = if traffic.interarrival_min < traffic.interarrival_max {
            rng.gen_range(traffic.interarrival_min..=traffic.interarrival_max)
        } else {
            traffic.interarrival_min
        };
        next[route] = time + gap;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn split_over_routes_within_window() {
        let cfg = TrafficConfig::default();
        let arrivals = schedule(3, &cfg, Performance::a320(), &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        assert_eq!(arrivals.len(), 50);
        assert!(arrivals.windows(2).all(|w| w[0].time <= w[1].time));
        for r in 0..3 {
            let times: Vec<f64> = arrivals.iter().filter(|a| a.route == r).map(|a| a.time).collect();
            assert_eq!(times[0], 0.0);
            assert!((15..=19).contains(&times.len()), "route {r}: {}", times.len());
            for w in times.windows(2) {
                let gap = w[1] - w[0];
                assert!((180.0..=360.0).contains(&gap), "gap {gap}");
            }
        }
    }

    #[test]
    fn same_seed_same_schedule() {
        let cfg = TrafficConfig::default();
        let a = schedule(2, &cfg, Performance::a320(), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let b = schedule(2, &cfg, Performance::a320(), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let c = schedule(2, &cfg, Performance::a320(), &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn bad_traffic_is_refused() {
        let p = Performance::a320();
        let rng = &mut ChaCha8Rng::seed_from_u64(0);
        let inverted =
            TrafficConfig { interarrival_min: 400.0, interarrival_max: 300.0, ..Default::default() };
        assert!(matches!(schedule(1, &inverted, p, rng), Err(TrafficError::Window { .. })));
        let none = TrafficConfig { aircraft: 0, ..Default::default() };
        assert_eq!(schedule(1, &none, p, rng), Err(TrafficError::NoAircraft));
        assert_eq!(schedule(0, &TrafficConfig::default(), p, rng), Err(TrafficError::NoRoutes));
        let nan = TrafficConfig { interarrival_min: f64::NAN, ..Default::default() };
        assert!(schedule(1, &nan, p, rng).is_err());
    }
}
