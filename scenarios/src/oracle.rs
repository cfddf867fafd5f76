//! An independent check of a loaded sector's planar geometry against the
//! WGS-84 ellipsoid (GeographicLib), for fuzzing and for users' own files.
//!
//! The simulator works in a projected plane ([`airspace::geo`]); the
//! oracle uses only the file's latitudes and longitudes and geodesics:
//!
//! - each route's projected length is within 0.1 % of its geodesic length;
//! - each intersection the sector found, placed on the ellipsoid by walking
//!   each route's geodesic segments to the same fraction of its length, gives
//!   two points (one per route) within [`INTERSECTION_TOLERANCE_NMI`] of each
//!   other: the routes do meet there on the Earth.
//!
//! ```
//! let s = scenarios::Scenario::builtin("c")?;
//! let agreement = scenarios::oracle::check(&s).unwrap();
//! assert!(agreement.intersection_nmi < 0.1);
//! # Ok::<(), scenarios::ScenarioError>(())
//! ```

use crate::Scenario;
use airspace::geo::MAX_SCALE_ERROR;
use airspace::units::to_nmi;
use airspace::LatLon;
use geographiclib_rs::{DirectGeodesic, Geodesic, InverseGeodesic};

/// How far apart the two routes' points of one intersection may be on the
/// ellipsoid, nmi: straight planar segments stray from their geodesics,
/// and the projection's scale varies along a route, by up to 0.09 nmi over
/// the shipped sectors' intersections.
pub const INTERSECTION_TOLERANCE_NMI: f64 = 0.2;

/// How close a sector that passed came to the bounds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Agreement {
    /// The largest relative route length error.
    pub length_error: f64,
    /// The largest distance between two routes' points of one intersection, nmi.
    pub intersection_nmi: f64,
}

/// What the oracle found wrong.
#[derive(Debug, Clone, PartialEq)]
pub enum Disagreement {
    /// A route whose projected length is not its geodesic length.
    Length {
        /// Route id.
        route: String,
        /// Projected length, nmi.
        planar_nmi: f64,
        /// Geodesic length, nmi.
        geodesic_nmi: f64,
    },
    /// An intersection the two routes do not share on the ellipsoid.
    Intersection {
        /// The two route ids.
        routes: [String; 2],
        /// Distance between the two routes' points, nmi.
        apart_nmi: f64,
    },
}

/// Checks `s` against geodesics (see the module docs).
pub fn check(s: &Scenario) -> Result<Agreement, Disagreement> {
    let mut agreement = Agreement::default();
    let g = Geodesic::wgs84();
    let lengths: Vec<f64> = s.routes.iter().map(|r| geodesic_length(&g, &r.waypoints)).collect();
    for ((planar, geo), along) in s.sector.routes().iter().zip(&s.routes).zip(&lengths) {
        let error = if *along > 0.0 { (planar.length() / along - 1.0).abs() } else { 0.0 };
        agreement.length_error = agreement.length_error.max(error);
        if error > MAX_SCALE_ERROR {
            return Err(Disagreement::Length {
                route: geo.id.clone(),
                planar_nmi: to_nmi(planar.length()),
                geodesic_nmi: to_nmi(*along),
            });
        }
    }
    for x in s.sector.intersections() {
        let [a, b] = x.routes;
        let point = |r: usize, along: f64| {
            let fraction = along / s.sector.routes()[r].length();
            walk(&g, &s.routes[r].waypoints, fraction * lengths[r])
        };
        let (p, q) = (point(a, x.along[0]), point(b, x.along[1]));
        let apart: f64 = g.inverse(p.lat, p.lon, q.lat, q.lon);
        agreement.intersection_nmi = agreement.intersection_nmi.max(to_nmi(apart));
        if to_nmi(apart) > INTERSECTION_TOLERANCE_NMI {
            return Err(Disagreement::Intersection {
                routes: [s.routes[a].id.clone(), s.routes[b].id.clone()],
                apart_nmi: to_nmi(apart),
            });
        }
    }
    Ok(agreement)
}

fn geodesic_length(g: &Geodesic, points: &[LatLon]) -> f64 {
    points.windows(2).map(|w| -> f64 { g.inverse(w[0].lat, w[0].lon, w[1].lat, w[1].lon) }).sum()
}

/// The point `distance` m along the geodesic segments through `points`.
fn walk(g: &Geodesic, points: &[LatLon], distance: f64) -> LatLon {
    let mut left = distance.max(0.0);
    for w in points.windows(2) {
        let (s12, azi1, _, _): (f64, f64, f64, f64) = g.inverse(w[0].lat, w[0].lon, w[1].lat, w[1].lon);
        if left <= s12 {
            let (lat, lon) = g.direct(w[0].lat, w[0].lon, azi1, left);
            return LatLon::new(lat, lon);
        }
        left -= s12;
    }
    points[points.len() - 1]
}
