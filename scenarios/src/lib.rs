//! Sectors as data: the paper's case studies A–D and any user sector, as
//! TOML files parsed and validated into `airspace` types, with errors that
//! name the file, the line and the field. Also a map of a sector as SVG
//! ([`draw_svg`]) and one episode's traffic as a BlueSky scenario
//! ([`bluesky_scenario`]).
//!
//! The file format is documented in [`file`](mod@file).
//!
//! ```
//! use scenarios::Scenario;
//!
//! let a = Scenario::builtin("a")?;
//! assert_eq!(a.sector.intersections().len(), 1);
//! let arrivals = a.arrivals(7);
//! assert_eq!(arrivals.len(), 50);
//!
//! let mut sim = a.simulator();
//! sim.reset(arrivals)?;
//! assert_eq!(sim.aircraft().len(), 2, "one aircraft enters each route at time 0");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod airways;
mod bluesky;
mod draw;
mod error;
pub mod file;
pub mod generate;
pub mod oracle;

pub use bluesky::{bluesky_scenario, EntryTimes};
pub use draw::{draw_svg, draw_svg_with, MapFrame};
pub use error::{Problem, ScenarioError};

use airspace::units::to_nmi;
use airspace::{
    AircraftType, Arrival, GeoRoute, IntersectionKind, Performance, Sector, SimConfig, Simulator,
    TrafficConfig,
};
use geographiclib_rs::{Geodesic, InverseGeodesic};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;

/// The built-in case studies: name and file text.
const BUILTIN: [(&str, &str); 4] = [
    ("a", include_str!("../data/a.toml")),
    ("b", include_str!("../data/b.toml")),
    ("c", include_str!("../data/c.toml")),
    ("d", include_str!("../data/d.toml")),
];

/// The real-airspace suite (`data/real/`, built from X-Plane airway data by
/// `data/real/build.sh`; sources and licence in `data/real/README.md`).
const SUITE: [(&str, &str); 15] = [
    ("benelux", include_str!("../data/real/benelux.toml")),
    ("cn-east", include_str!("../data/real/cn-east.toml")),
    ("de-south", include_str!("../data/real/de-south.toml")),
    ("de-south-shared", include_str!("../data/real/de-south-shared.toml")),
    ("es-central", include_str!("../data/real/es-central.toml")),
    ("fr-paris", include_str!("../data/real/fr-paris.toml")),
    ("it-north", include_str!("../data/real/it-north.toml")),
    ("jp-central", include_str!("../data/real/jp-central.toml")),
    ("uk-midlands", include_str!("../data/real/uk-midlands.toml")),
    ("us-florida", include_str!("../data/real/us-florida.toml")),
    ("us-midwest", include_str!("../data/real/us-midwest.toml")),
    ("us-midwest-shared", include_str!("../data/real/us-midwest-shared.toml")),
    ("us-northeast", include_str!("../data/real/us-northeast.toml")),
    ("us-southwest", include_str!("../data/real/us-southwest.toml")),
    ("us-texas", include_str!("../data/real/us-texas.toml")),
];

/// A loaded, valid sector with its traffic, aircraft and simulation settings.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name (`A`, or the file's `name`).
    pub name: String,
    /// One line of description.
    pub description: String,
    /// Where it came from: a path or `builtin:NAME`.
    pub source: String,
    /// The routes as given, in latitude/longitude.
    pub routes: Vec<GeoRoute>,
    /// The projected sector.
    pub sector: Arc<Sector>,
    /// The aircraft type flown.
    pub aircraft_type: AircraftType,
    /// Its true-airspeed envelope.
    pub performance: Performance,
    /// Aircraft per episode and inter-arrival window.
    pub traffic: TrafficConfig,
    /// Decision step, separation and goal distances.
    pub sim: SimConfig,
}

impl Scenario {
    /// Names of the built-in case studies.
    pub fn builtin_names() -> impl Iterator<Item = &'static str> {
        BUILTIN.iter().map(|(n, _)| *n)
    }

    /// A built-in case study by name (`a`–`d`, any case, optionally `case-a`).
    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        let key = name.to_ascii_lowercase();
        let key = key.strip_prefix("case-").unwrap_or(&key);
        let (n, text) =
            BUILTIN.iter().find(|(n, _)| *n == key).ok_or_else(|| ScenarioError::Unknown(name.into()))?;
        file::parse(text, &format!("builtin:{n}"))
    }

    /// The names of the real-airspace suite's sectors, in name order.
    pub fn suite_names() -> impl Iterator<Item = &'static str> {
        SUITE.iter().map(|(n, _)| *n)
    }

    /// A sector of the real-airspace suite by name (`jp-central`, ...).
    ///
    /// ```
    /// let s = scenarios::Scenario::suite("jp-central")?;
    /// assert_eq!((s.name.as_str(), s.sector.routes().len()), ("jp-central", 6));
    /// assert!(scenarios::Scenario::suite("atlantis").is_err());
    /// # Ok::<(), scenarios::ScenarioError>(())
    /// ```
    pub fn suite(name: &str) -> Result<Self, ScenarioError> {
        let (n, text) =
            SUITE.iter().find(|(n, _)| *n == name).ok_or_else(|| ScenarioError::Unknown(name.into()))?;
        file::parse(text, &format!("suite:{n}"))
    }

    /// A sector from TOML text; `source_name` names it in errors.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        file::parse(text, source_name)
    }

    /// A sector file.
    pub fn from_path(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ScenarioError::Read { path: path.to_owned(), source })?;
        file::parse(&text, &path.display().to_string())
    }

    /// A built-in name or else a path to a sector file.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        match Self::builtin(name_or_path) {
            Err(ScenarioError::Unknown(_)) => {
                let path = Path::new(name_or_path);
                if path.exists() {
                    Self::from_path(path)
                } else {
                    Err(ScenarioError::Unknown(name_or_path.into()))
                }
            }
            other => other,
        }
    }

    /// The arrivals of the episode with this seed. Every part of the
    /// framework (environment, BlueSky export, replay) derives an episode's
    /// traffic from its seed through this one function.
    pub fn arrivals(&self, seed: u64) -> Vec<Arrival> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        airspace::arrivals::schedule(self.sector.routes().len(), &self.traffic, self.performance, &mut rng)
            .expect("traffic was validated at load")
    }

    /// A simulator over this sector with its settings.
    pub fn simulator(&self) -> Simulator {
        Simulator::new(self.sector.clone(), self.sim).expect("settings were validated at load")
    }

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
