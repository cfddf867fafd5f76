//! The physical world of en route separation assurance: routes and
//! intersections in a planar metric frame, the aircraft performance envelope,
//! kinematics, arrivals, exact loss-of-separation detection and the
//! simulator step.
//!
//! Units are SI throughout (metres, seconds, m/s); [`units`] converts at the
//! edges. Geography is projected once, at load, into UTM ([`geo`]).
//!
//! ```
//! use airspace::{arrivals, Arrival, GeoRoute, LatLon, Performance, Sector, SimConfig, Simulator, SpeedAdvisory, TrafficConfig};
//! use rand::SeedableRng;
//! use std::sync::Arc;
//!
//! // Case study A: two routes that cross once.
//! let sector = Sector::from_geographic(&[
//!     GeoRoute { id: "west-east".into(), waypoints: vec![LatLon::new(41.0144, -95.0246), LatLon::new(41.5919, -90.1034)] },
//!     GeoRoute { id: "east-west".into(), waypoints: vec![LatLon::new(41.5919, -95.0246), LatLon::new(41.0144, -90.1034)] },
//! ])?;
//! assert_eq!(sector.intersections().len(), 1);
//!
//! let mut rng = rand::rngs::StdRng::seed_from_u64(1);
//! let plan = arrivals::schedule(2, &TrafficConfig::default(), Performance::a320(), &mut rng)?;
//! let mut sim = Simulator::new(Arc::new(sector), SimConfig::default())?;
//! sim.reset(plan)?;
//! let (mut goals, mut lost) = (0, 0);
//! while !sim.is_done() {
//!     for i in 0..sim.aircraft().len() {
//!         sim.advise(i, SpeedAdvisory::Hold);
//!     }
//!     let events = sim.step();
//!     goals += events.goals.len();
//!     lost += events.aircraft_lost();
//! }
//! assert_eq!(goals + lost, 50);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod arrivals;
pub mod atmosphere;
pub mod broadphase;
mod error;
pub mod geo;
pub mod performance;
pub mod route;
pub mod sector;
pub mod self_approach;
pub mod separation;
pub mod sim;
pub mod units;
pub mod zones;

pub use arrivals::{Arrival, TrafficConfig};
pub use broadphase::BroadPhase;
pub use error::{GeometryError, PerformanceError, SimError, TrafficError};
pub use geo::{LatLon, Projection, ProjectionKind};
pub use performance::{AircraftType, Performance, SpeedAdvisory};
pub use route::Route;
pub use sector::{GeoRoute, Intersection, IntersectionKind, Meeting, Relation, Sector, SharedPath};
pub use sim::{Aircraft, AircraftId, Goal, LosDetection, LossOfSeparation, SimConfig, Simulator, StepEvents};
