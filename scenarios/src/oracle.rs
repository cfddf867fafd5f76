//! An independent check of a loaded sector's planar geometry against the
//! WGS-84 ellipsoid (GeographicLib), for fuzzing and for users' own files.
//!
//! The simulator works in a projected plane ([`airspace::geo`]); the
//! oracle uses only the file's latitudes and longitudes and geodesics:
//!
//! - each route's projected length is within 0.1 % of its geodesic length;
//! - each intersection the sector found is within
//!   [`INTERSECTION_TOLERANCE_NMI`] of where the two routes' geodesic
//!   segments really cross on the ellipsoid. The sector's intersection is
//!   placed on each route's geodesic segment at the same fraction of the
//!   segment as in the plane; the crossing is solved from there by Newton's
//!   method on the two distances along the segments, each step a
//!   GeographicLib direct and inverse problem: with `P(s)`, `Q(t)` the
//!   points `s` and `t` along the two geodesics, `u`, `v` their forward unit
//!   directions and `r` the vector from `P` to `Q` in the local east–north
//!   plane, `(s, t) += M⁻¹ r` with `M = [u, −v]`, until `|PQ| < 1 mm`.
//!   Where the segments coincide (a stretch shared after a common fix,
//!   `det M ≈ 0`), there is no single crossing and the check is that the
//!   two placed points coincide.
//!
//! ```
//! let s = scenarios::Scenario::builtin("c")?;
//! let agreement = scenarios::oracle::check(&s).unwrap();
//! assert!(agreement.intersection_nmi < 0.1);
//! # Ok::<(), scenarios::ScenarioError>(())
//! ```

use crate::scenario::Scenario;
use airspace::geo::MAX_SCALE_ERROR;
use airspace::units::to_nmi;
use airspace::LatLon;
use geographiclib_rs::{DirectGeodesic, Geodesic, InverseGeodesic};

/// How far a sector's intersection may be from the geodesic crossing, nmi
/// (the issue's bound; the shipped sectors' worst is in `tests/oracle.rs`).
pub const INTERSECTION_TOLERANCE_NMI: f64 = 0.1;

/// Newton steps allowed before a crossing counts as not found.
const NEWTON_STEPS: usize = 30;

/// How close a sector that passed came to the bounds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Agreement {
    /// The largest relative route length error.
    pub length_error: f64,
    /// The largest distance between an intersection and the geodesic
    /// crossing (or, on a shared stretch, between the two placed points), nmi.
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
    /// An intersection away from where the two routes cross on the ellipsoid.
    Intersection {
        /// The two route ids.
        routes: [String; 2],
        /// Distance from the geodesic crossing (infinite: the geodesic
        /// segments do not cross near it), nmi.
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
        let apart = to_nmi(crossing_error(&g, s, [a, b], x.along));
        agreement.intersection_nmi = agreement.intersection_nmi.max(apart);
        if apart.is_nan() || apart > INTERSECTION_TOLERANCE_NMI {
            return Err(Disagreement::Intersection {
                routes: [s.routes[a].id.clone(), s.routes[b].id.clone()],
                apart_nmi: apart,
            });
        }
    }
    Ok(agreement)
}

/// One route's geodesic segment through an intersection: its start, forward
/// azimuth and length, and the distance along it of the sector's point.
struct Placed {
    start: LatLon,
    azimuth: f64,
    length: f64,
    along: f64,
}

impl Placed {
    fn on(g: &Geodesic, s: &Scenario, route: usize, along: f64) -> Self {
        let planar = &s.sector.routes()[route];
        let i = planar.segment_at(along);
        let d = planar.waypoint_distances();
        let fraction = (along - d[i]) / (d[i + 1] - d[i]);
        let (w0, w1) = (s.routes[route].waypoints[i], s.routes[route].waypoints[i + 1]);
        let (length, azimuth, _, _): (f64, f64, f64, f64) = g.inverse(w0.lat, w0.lon, w1.lat, w1.lon);
        Self { start: w0, azimuth, length, along: fraction * length }
    }

    /// The point `along` m from the start and the forward azimuth there.
    fn at(&self, g: &Geodesic, along: f64) -> (LatLon, f64) {
        let (lat, lon, azi2) = g.direct(self.start.lat, self.start.lon, self.azimuth, along);
        (LatLon::new(lat, lon), azi2)
    }
}

/// Metres from the sector's intersection of `routes` (at `along` on each)
/// to the geodesic crossing of their segments there (see the module docs);
/// infinite when Newton's method finds no crossing on the two segments.
fn crossing_error(g: &Geodesic, s: &Scenario, routes: [usize; 2], along: [f64; 2]) -> f64 {
    let (p, q) = (Placed::on(g, s, routes[0], along[0]), Placed::on(g, s, routes[1], along[1]));
    let (claimed_p, claimed_q) = (p.at(g, p.along).0, q.at(g, q.along).0);
    let distance = |x: LatLon, y: LatLon| -> f64 { g.inverse(x.lat, x.lon, y.lat, y.lon) };
    let (mut sp, mut sq) = (p.along, q.along);
    for _ in 0..NEWTON_STEPS {
        let ((pp, azi_p), (qq, azi_q)) = (p.at(g, sp), q.at(g, sq));
        let (d, azi_pq, _, _): (f64, f64, f64, f64) = g.inverse(pp.lat, pp.lon, qq.lat, qq.lon);
        if d < 1e-3 {
            // Off either segment by more than the tolerance: not this crossing.
            let slack = airspace::units::nmi(INTERSECTION_TOLERANCE_NMI);
            if sp < -slack || sp > p.length + slack || sq < -slack || sq > q.length + slack {
                return f64::INFINITY;
            }
            return distance(claimed_p, pp).max(distance(claimed_q, pp));
        }
        let unit = |azi: f64| {
            let a = azi.to_radians();
            (a.sin(), a.cos())
        };
        let ((ux, uy), (vx, vy), (rx, ry)) = (unit(azi_p), unit(azi_q), unit(azi_pq));
        let det = -ux * vy + uy * vx;
        if det.abs() < 1e-9 {
            // The same geodesic: a shared stretch, no single crossing.
            return distance(claimed_p, claimed_q);
        }
        // [u, −v] (ds, dt) = d·r, by Cramer's rule.
        let (rx, ry) = (d * rx, d * ry);
        sp += (-rx * vy + ry * vx) / det;
        sq += (ux * ry - uy * rx) / det;
    }
    f64::INFINITY
}

fn geodesic_length(g: &Geodesic, points: &[LatLon]) -> f64 {
    points.windows(2).map(|w| -> f64 { g.inverse(w[0].lat, w[0].lon, w[1].lat, w[1].lon) }).sum()
}
