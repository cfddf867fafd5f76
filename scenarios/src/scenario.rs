//! The loaded sector: what every other part of the crate builds on (the
//! loaders in [`crate::file`] and [`crate::shipped`], the map, the BlueSky
//! export, the summary), and one episode's traffic from its seed.

use airspace::{AircraftType, Arrival, GeoRoute, Performance, Sector, SimConfig, Simulator, TrafficConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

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
}
