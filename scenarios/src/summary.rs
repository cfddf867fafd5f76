//! What `scenario info` shows: routes, intersections, lengths, density.

use crate::scenario::Scenario;
use airspace::units::to_nmi;
use airspace::IntersectionKind;
use geographiclib_rs::{Geodesic, InverseGeodesic};
use serde::Serialize;

impl Scenario {
    /// A description for people and scripts: routes, intersections, lengths, density.
    pub fn summary(&self) -> Summary {
        let geodesic = Geodesic::wgs84();
        let route_details = self
            .sector
            .routes()
            .iter()
            .zip(&self.routes)
            .map(|(r, g)| {
                let great_circle: f64 = g
                    .waypoints
                    .windows(2)
                    .map(|w| -> f64 { geodesic.inverse(w[0].lat, w[0].lon, w[1].lat, w[1].lon) })
                    .sum();
                RouteSummary {
                    id: r.id().to_owned(),
                    waypoints: g.waypoints.len(),
                    length_nmi: to_nmi(r.length()),
                    great_circle_nmi: to_nmi(great_circle),
                    transit_minutes: (r.length() - self.sim.goal_distance)
                        / self.performance.speed_initial
                        / 60.0,
                }
            })
            .collect();
        let intersection_details = self
            .sector
            .intersections()
            .iter()
            .map(|x| IntersectionSummary {
                kind: x.kind,
                routes: [
                    self.sector.route(x.routes[0]).id().to_owned(),
                    self.sector.route(x.routes[1]).id().to_owned(),
                ],
                along_nmi: [to_nmi(x.along[0]), to_nmi(x.along[1])],
            })
            .collect::<Vec<_>>();
        let count = |k| self.sector.intersections().iter().filter(|x| x.kind == k).count();
        Summary {
            name: self.name.clone(),
            description: self.description.clone(),
            source: self.source.clone(),
            routes: self.sector.routes().len(),
            intersections: self.sector.intersections().len(),
            crossings: count(IntersectionKind::Crossing),
            merges: count(IntersectionKind::Merge),
            aircraft_per_episode: self.traffic.aircraft,
            interarrival_minutes: [
                self.traffic.interarrival_min / 60.0,
                self.traffic.interarrival_max / 60.0,
            ],
            expected_peak_airborne: self.expected_peak_airborne(),
            route_details,
            intersection_details,
        }
    }

    /// The mean, over 64 fixed seeds, of the most aircraft airborne at once
    /// if every aircraft flew its route at the entry speed (no conflicts
    /// removed): how dense the sector is (the paper's Fig. 4).
    pub fn expected_peak_airborne(&self) -> f64 {
        const SEEDS: u64 = 64;
        let transit: Vec<f64> = self
            .sector
            .routes()
            .iter()
            .map(|r| (r.length() - self.sim.goal_distance).max(0.0) / self.performance.speed_initial)
            .collect();
        let mut total = 0usize;
        let mut events: Vec<(f64, i32)> = Vec::new();
        for seed in 0..SEEDS {
            events.clear();
            for a in self.arrivals(seed) {
                events.push((a.time, 1));
                events.push((a.time + transit[a.route], -1));
            }
            // Leaving before entering at equal times: an instant is not an overlap.
            events.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            let (mut now, mut peak) = (0i32, 0i32);
            for &(_, d) in &events {
                now += d;
                peak = peak.max(now);
            }
            total += peak as usize;
        }
        total as f64 / SEEDS as f64
    }
}

/// What `scenario info` shows.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Where it came from.
    pub source: String,
    /// Number of routes.
    pub routes: usize,
    /// Number of intersections (crossings and merges).
    pub intersections: usize,
    /// Number of crossings.
    pub crossings: usize,
    /// Number of merges.
    pub merges: usize,
    /// Aircraft per episode.
    pub aircraft_per_episode: usize,
    /// Inter-arrival window per route, minutes.
    pub interarrival_minutes: [f64; 2],
    /// See [`Scenario::expected_peak_airborne`].
    pub expected_peak_airborne: f64,
    /// Each route.
    pub route_details: Vec<RouteSummary>,
    /// Each intersection.
    pub intersection_details: Vec<IntersectionSummary>,
}

/// One route in a [`Summary`].
#[derive(Debug, Clone, Serialize)]
pub struct RouteSummary {
    /// Route id.
    pub id: String,
    /// Number of waypoints.
    pub waypoints: usize,
    /// Length in the projected frame, nmi.
    pub length_nmi: f64,
    /// Length along geodesics between the waypoints, nmi.
    pub great_circle_nmi: f64,
    /// Minutes from entry to goal at the entry speed.
    pub transit_minutes: f64,
}

/// One intersection in a [`Summary`].
#[derive(Debug, Clone, Serialize)]
pub struct IntersectionSummary {
    /// Crossing or merge.
    pub kind: IntersectionKind,
    /// The two route ids.
    pub routes: [String; 2],
    /// Distance from each route's entry, nmi.
    pub along_nmi: [f64; 2],
}
