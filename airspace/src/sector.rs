//! A sector: its routes and the places where they meet, found from the
//! geometry alone.
//!
//! Two routes meet at a **crossing** (their paths cross or touch and go on
//! apart) or at a **merge** (one joins the other and they share the path
//! after it). Where shared routes part again nothing is recorded: aircraft
//! leaving each other cannot conflict there. Routes sharing a segment flown in
//! opposite directions are refused.

use crate::error::GeometryError;
use crate::geo::{LatLon, Projection, ProjectionKind, MAX_CHORD_STRAY, MAX_SCALE_ERROR};
use crate::route::Route;
use crate::units::to_nmi;
use geographiclib_rs::{DirectGeodesic, Geodesic, InverseGeodesic};
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// Points closer than this are one point, m.
const GEOMETRY_TOLERANCE: f64 = 1.0;
/// Segments whose direction sines differ by less than this are parallel.
const PARALLEL_SINE: f64 = 1e-9;

/// How two routes meet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntersectionKind {
    /// The paths cross (or touch) and go on apart.
    Crossing,
    /// The paths join and are shared after this point.
    Merge,
}

/// A point where two routes meet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intersection {
    /// Crossing or merge.
    pub kind: IntersectionKind,
    /// Where, in the planar frame.
    pub point: DVec2,
    /// The two route indices, lower first.
    pub routes: [usize; 2],
    /// Along-track distance of the point on each of the two routes, m.
    pub along: [f64; 2],
}

/// A stretch flown by two routes together, after a merge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SharedPath {
    /// The two route indices, lower first.
    pub routes: [usize; 2],
    /// Along-track start and end of the stretch on each route, m.
    pub along: [[f64; 2]; 2],
}

/// Where two aircraft's routes meet ahead of both.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Meeting {
    /// Crossing or merge.
    pub kind: IntersectionKind,
    /// Where, in the planar frame.
    pub point: DVec2,
    /// Along-track distance still to fly to the point, for the first and the
    /// second aircraft of the query, m.
    pub distance: [f64; 2],
}

/// The routes of a sector and where they meet.
#[derive(Debug, Clone, PartialEq)]
pub struct Sector {
    projection: Option<Projection>,
    routes: Vec<Route>,
    intersections: Vec<Intersection>,
    shared: Vec<SharedPath>,
}

/// A route given in latitude and longitude.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeoRoute {
    /// Route id, unique in its sector.
    pub id: String,
    /// Waypoints, entry first.
    pub waypoints: Vec<LatLon>,
}

impl Sector {
    /// A sector from routes in latitude/longitude, projected once into the
    /// UTM zone of their centroid.
    pub fn from_geographic(routes: &[GeoRoute]) -> Result<Self, GeometryError> {
        Self::from_geographic_in(routes, ProjectionKind::UtmZone)
    }

    /// A sector from routes in latitude/longitude, projected once by a
    /// projection of `kind` ([`Projection::for_points`]). Refused when a
    /// route's projected length differs from its WGS-84 geodesic length by
    /// more than [`crate::geo::MAX_SCALE_ERROR`], or a segment's straight line
    /// strays from its geodesic by more than [`crate::geo::MAX_CHORD_STRAY`].
    pub fn from_geographic_in(routes: &[GeoRoute], kind: ProjectionKind) -> Result<Self, GeometryError> {
        for r in routes {
            for (index, p) in r.waypoints.iter().enumerate() {
                if !p.lat.is_finite() || !p.lon.is_finite() {
                    return Err(GeometryError::NonFinite { route: r.id.clone(), index });
                }
                if !p.is_valid() {
                    return Err(GeometryError::LatLonOutOfRange {
                        route: r.id.clone(),
                        index,
                        lat: p.lat,
                        lon: p.lon,
                    });
                }
            }
        }
        let projection = Projection::for_points(kind, routes.iter().flat_map(|r| &r.waypoints));
        let geodesic = Geodesic::wgs84();
        let mut planar_routes = Vec::with_capacity(routes.len());
        for r in routes {
            // Each waypoint projected once, for the checks and the route.
            let points: Vec<DVec2> = r.waypoints.iter().map(|&p| projection.project(p)).collect();
            let (mut along, mut planar) = (0.0, 0.0);
            for (index, (w, ab)) in r.waypoints.windows(2).zip(points.windows(2)).enumerate() {
                let (d, azimuth, _, _): (f64, f64, f64, f64) =
                    geodesic.inverse(w[0].lat, w[0].lon, w[1].lat, w[1].lon);
                along += d;
                planar += ab[0].distance(ab[1]);
                // The straight segment in the plane against the geodesic, at its middle.
                let (lat, lon) = geodesic.direct(w[0].lat, w[0].lon, azimuth, d / 2.0);
                let middle = projection.project(LatLon::new(lat, lon));
                let stray = distance_to_segment(middle, ab[0], ab[1]);
                if stray > MAX_CHORD_STRAY {
                    return Err(GeometryError::SegmentStrays {
                        route: r.id.clone(),
                        index,
                        stray_nmi: to_nmi(stray),
                    });
                }
            }
            // Zero-length routes are Route::new's to refuse.
            if along > 0.0 && (planar / along - 1.0).abs() > MAX_SCALE_ERROR {
                return Err(GeometryError::ProjectionScale {
                    route: r.id.clone(),
                    planar_nmi: to_nmi(planar),
                    geodesic_nmi: to_nmi(along),
                    central_meridian: projection.central_meridian(),
                });
            }
            planar_routes.push(Route::new(r.id.clone(), points)?);
        }
        let planar = planar_routes;
        let mut sector = Self::from_planar(planar)?;
        sector.projection = Some(projection);
        Ok(sector)
    }

    /// A sector from routes already in a planar metric frame.
    pub fn from_planar(routes: Vec<Route>) -> Result<Self, GeometryError> {
        if routes.is_empty() {
            return Err(GeometryError::NoRoutes);
        }
        for (i, r) in routes.iter().enumerate() {
            if routes[..i].iter().any(|o| o.id() == r.id()) {
                return Err(GeometryError::DuplicateRouteId(r.id().to_owned()));
            }
        }
        let mut intersections = Vec::new();
        let mut shared = Vec::new();
        for a in 0..routes.len() {
            for b in a + 1..routes.len() {
                meet(&routes, a, b, &mut intersections, &mut shared)?;
            }
        }
        Ok(Self { projection: None, routes, intersections, shared })
    }

    /// The projection the routes were given through, if they were geographic.
    pub fn projection(&self) -> Option<Projection> {
        self.projection
    }

    /// All routes; a route's index is its id in the simulator.
    pub fn routes(&self) -> &[Route] {
        &self.routes
    }

    /// Route `i`.
    pub fn route(&self, i: usize) -> &Route {
        &self.routes[i]
    }

    /// Every crossing and merge, grouped by route pair, each group in order
    /// along the lower-indexed route.
    pub fn intersections(&self) -> &[Intersection] {
        &self.intersections
    }

    /// Every stretch that two routes share after a merge.
    pub fn shared_paths(&self) -> &[SharedPath] {
        &self.shared
    }

    /// Where route `ra` (aircraft at along-track `sa`) and route `rb` (at
    /// `sb`) first meet ahead of both aircraft: the first intersection along
    /// `ra` that neither aircraft has passed. `None` for the same route, or
    /// when every meeting point is behind one of them.
    pub fn meeting(&self, ra: usize, sa: f64, rb: usize, sb: f64) -> Option<Meeting> {
        self.signed_meetings(ra, sa, rb, sb)
            .filter(|m| m.distance[0] >= 0.0 && m.distance[1] >= 0.0)
            .min_by(|a, b| a.distance[0].total_cmp(&b.distance[0]))
    }

    /// Every meeting point of the two routes, with the along-track distance
    /// still to fly to it for each aircraft (negative once passed).
    fn signed_meetings(&self, ra: usize, sa: f64, rb: usize, sb: f64) -> impl Iterator<Item = Meeting> + '_ {
        let (lo, hi, swap) = if ra < rb { (ra, rb, false) } else { (rb, ra, true) };
        let (s_lo, s_hi) = if swap { (sb, sa) } else { (sa, sb) };
        self.intersections.iter().filter(move |x| ra != rb && x.routes == [lo, hi]).map(move |x| {
            let d = [x.along[0] - s_lo, x.along[1] - s_hi];
            Meeting { kind: x.kind, point: x.point, distance: if swap { [d[1], d[0]] } else { d } }
        })
    }

    /// Whether two aircraft fly the same path now: the same route, or both
    /// inside a stretch their routes share.
    pub fn same_path(&self, ra: usize, sa: f64, rb: usize, sb: f64) -> bool {
        if ra == rb {
            return true;
        }
        let (lo, hi, s_lo, s_hi) = if ra < rb { (ra, rb, sa, sb) } else { (rb, ra, sb, sa) };
        self.shared.iter().any(|p| {
            p.routes == [lo, hi]
                && (p.along[0][0]..=p.along[0][1]).contains(&s_lo)
                && (p.along[1][0]..=p.along[1][1]).contains(&s_hi)
        })
    }

    /// How two aircraft's paths relate now: the one rule that makes an
    /// aircraft another's intruder (the paper: same path, or routes meeting
    /// ahead of both) and that the paper's sampled LOS check uses.
    pub fn relation(&self, ra: usize, sa: f64, rb: usize, sb: f64) -> Relation {
        if self.same_path(ra, sa, rb, sb) {
            Relation::SamePath
        } else if let Some(m) = self.meeting(ra, sa, rb, sb) {
            Relation::Ahead(m)
        } else {
            Relation::Apart
        }
    }

    /// The meeting point of the two routes nearest to the pair (by the sum of
    /// both along-track distances), with signed distances: negative for an
    /// aircraft past it. `None` when the routes never meet.
    pub fn nearest_meeting(&self, ra: usize, sa: f64, rb: usize, sb: f64) -> Option<Meeting> {
        let key = |m: &Meeting| m.distance[0].abs() + m.distance[1].abs();
        self.signed_meetings(ra, sa, rb, sb).min_by(|a, b| key(a).total_cmp(&key(b)))
    }
}

/// How two aircraft's paths relate at one instant ([`Sector::relation`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Relation {
    /// The same route, or both inside a stretch their routes share.
    SamePath,
    /// Their routes meet ahead of both.
    Ahead(Meeting),
    /// Neither: the routes never meet, or one aircraft has passed every
    /// meeting point ([`Sector::nearest_meeting`] says where it was).
    Apart,
}

impl Relation {
    /// Whether the pair are each other's intruders under the paper's rule.
    pub fn is_intruder(&self) -> bool {
        !matches!(self, Relation::Apart)
    }
}

/// 2-D cross product.
fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Finds where routes `a` and `b` meet and appends it.
fn meet(
    routes: &[Route],
    a: usize,
    b: usize,
    intersections: &mut Vec<Intersection>,
    shared: &mut Vec<SharedPath>,
) -> Result<(), GeometryError> {
    let (ra, rb) = (&routes[a], &routes[b]);
    let mut touches: Vec<(f64, f64, DVec2)> = Vec::new();
    // Same-direction collinear overlaps, as along-track ranges on a and on b.
    let mut overlaps: Vec<[[f64; 2]; 2]> = Vec::new();
    let (pa, ca) = (ra.waypoints(), ra.waypoint_distances());
    let (pb, cb) = (rb.waypoints(), rb.waypoint_distances());
    for i in 0..pa.len() - 1 {
        let (p, r, la) = (pa[i], ra.segment_direction(i), ca[i + 1] - ca[i]);
        for j in 0..pb.len() - 1 {
            let (q, s, lb) = (pb[j], rb.segment_direction(j), cb[j + 1] - cb[j]);
            let denom = cross(r, s);
            let qp = q - p;
            if denom.abs() > PARALLEL_SINE {
                let t = cross(qp, s) / denom;
                let u = cross(qp, r) / denom;
                let tol = GEOMETRY_TOLERANCE;
                if (-tol..=la + tol).contains(&t) && (-tol..=lb + tol).contains(&u) {
                    let (t, u) = (t.clamp(0.0, la), u.clamp(0.0, lb));
                    touches.push((ca[i] + t, cb[j] + u, p + r * t));
                }
            } else if cross(qp, r).abs() < GEOMETRY_TOLERANCE {
                // Collinear: overlap of b's segment, projected on a's line, with a's segment.
                let (t0, t1) = (qp.dot(r), (qp + s * lb).dot(r));
                let (lo, hi) = (t0.min(t1).max(0.0), t0.max(t1).min(la));
                if hi - lo <= GEOMETRY_TOLERANCE {
                    continue;
                }
                if r.dot(s) < 0.0 {
                    return Err(GeometryError::OpposingSharedSegment {
                        a: ra.id().to_owned(),
                        b: rb.id().to_owned(),
                    });
                }
                let on_b = |t: f64| cb[j] + (p + r * t - q).dot(s);
                overlaps.push([[ca[i] + lo, ca[i] + hi], [on_b(lo), on_b(hi)]]);
            }
        }
    }
    // Join overlaps that continue across waypoints into whole shared stretches.
    overlaps.sort_by(|x, y| x[0][0].total_cmp(&y[0][0]));
    let mut joined: Vec<[[f64; 2]; 2]> = Vec::new();
    for o in overlaps {
        match joined.last_mut() {
            Some(last) if o[0][0] - last[0][1] <= GEOMETRY_TOLERANCE => {
                last[0][1] = last[0][1].max(o[0][1]);
                last[1][1] = last[1][1].max(o[1][1]);
            }
            _ => joined.push(o),
        }
    }
    let start = intersections.len();
    for o in &joined {
        shared.push(SharedPath { routes: [a, b], along: *o });
        // A stretch both routes start on is not a meeting: its aircraft are in trail from the entry.
        if o[0][0] > GEOMETRY_TOLERANCE || o[1][0] > GEOMETRY_TOLERANCE {
            intersections.push(Intersection {
                kind: IntersectionKind::Merge,
                point: ra.position_at(o[0][0]),
                routes: [a, b],
                along: [o[0][0], o[1][0]],
            });
        }
    }
    // Touches at or inside a shared stretch are its merge or its parting; the rest cross.
    let near = |x: f64, lo: f64, hi: f64| x >= lo - GEOMETRY_TOLERANCE && x <= hi + GEOMETRY_TOLERANCE;
    for (sa, sb, point) in touches {
        if joined.iter().any(|o| near(sa, o[0][0], o[0][1])) {
            continue;
        }
        let seen = intersections[start..].iter().any(|x| x.point.distance(point) <= GEOMETRY_TOLERANCE);
        if !seen {
            intersections.push(Intersection {
                kind: IntersectionKind::Crossing,
                point,
                routes: [a, b],
                along: [sa, sb],
            });
        }
    }
    intersections[start..].sort_by(|x, y| x.along[0].total_cmp(&y.along[0]));
    Ok(())
}

/// Distance from `p` to the segment `a`–`b`.
fn distance_to_segment(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let t =
        if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    p.distance(a + ab * t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn route(id: &str, pts: &[(f64, f64)]) -> Route {
        Route::new(id, pts.iter().map(|&(x, y)| DVec2::new(x, y)).collect()).unwrap()
    }

    #[test]
    fn a_cross_is_one_crossing() {
        let s = Sector::from_planar(vec![
            route("ew", &[(0.0, 0.0), (10_000.0, 0.0)]),
            route("sn", &[(4_000.0, -5_000.0), (4_000.0, 5_000.0)]),
        ])
        .unwrap();
        assert_eq!(s.intersections().len(), 1);
        let x = s.intersections()[0];
        assert_eq!(x.kind, IntersectionKind::Crossing);
        assert_relative_eq!(x.point.x, 4_000.0);
        assert_relative_eq!(x.along[0], 4_000.0);
        assert_relative_eq!(x.along[1], 5_000.0);
        let m = s.meeting(1, 1_000.0, 0, 500.0).unwrap();
        assert_relative_eq!(m.distance[0], 4_000.0);
        assert_relative_eq!(m.distance[1], 3_500.0);
        // Once one aircraft has passed the crossing, the routes no longer meet ahead of both.
        assert!(s.meeting(0, 4_100.0, 1, 0.0).is_none());
        assert!(s.meeting(0, 0.0, 0, 10.0).is_none());
    }

    #[test]
    fn crossing_at_shared_waypoint_is_counted_once() {
        let s = Sector::from_planar(vec![
            route("a", &[(0.0, 0.0), (5_000.0, 5_000.0), (10_000.0, 10_000.0)]),
            route("b", &[(0.0, 10_000.0), (5_000.0, 5_000.0), (10_000.0, 0.0)]),
        ])
        .unwrap();
        assert_eq!(s.intersections().len(), 1);
        assert_eq!(s.intersections()[0].kind, IntersectionKind::Crossing);
    }

    #[test]
    fn a_join_is_a_merge_with_a_shared_path() {
        // b comes in from the south-west and joins a at x = 6000, then flies a's path to the exit.
        let s = Sector::from_planar(vec![
            route("a", &[(0.0, 0.0), (6_000.0, 0.0), (9_000.0, 0.0), (20_000.0, 0.0)]),
            route("b", &[(2_000.0, -4_000.0), (6_000.0, 0.0), (20_000.0, 0.0)]),
        ])
        .unwrap();
        assert_eq!(s.intersections().len(), 1, "{:?}", s.intersections());
        let x = s.intersections()[0];
        assert_eq!(x.kind, IntersectionKind::Merge);
        assert_relative_eq!(x.point.x, 6_000.0);
        assert_relative_eq!(x.along[1], 32e6f64.sqrt());
        assert_eq!(s.shared_paths().len(), 1);
        assert_relative_eq!(s.shared_paths()[0].along[0][1], 20_000.0);
        assert!(s.same_path(0, 7_000.0, 1, 32e6f64.sqrt() + 500.0));
        assert!(!s.same_path(0, 3_000.0, 1, 100.0));
    }

    #[test]
    fn a_parting_is_not_a_meeting() {
        // Shared entry stretch, then they split: nothing to record as a conflict point.
        let s = Sector::from_planar(vec![
            route("a", &[(0.0, 0.0), (5_000.0, 0.0), (10_000.0, 0.0)]),
            route("b", &[(0.0, 0.0), (5_000.0, 0.0), (9_000.0, 3_000.0)]),
        ])
        .unwrap();
        assert!(s.intersections().is_empty(), "{:?}", s.intersections());
        assert_eq!(s.shared_paths().len(), 1);
    }

    #[test]
    fn opposite_shared_segment_is_refused() {
        let err = Sector::from_planar(vec![
            route("a", &[(0.0, 0.0), (10_000.0, 0.0)]),
            route("b", &[(8_000.0, 0.0), (2_000.0, 0.0)]),
        ])
        .unwrap_err();
        assert!(matches!(err, GeometryError::OpposingSharedSegment { .. }));
    }

    #[test]
    fn duplicate_ids_are_refused() {
        let err = Sector::from_planar(vec![
            route("a", &[(0.0, 0.0), (10_000.0, 0.0)]),
            route("a", &[(0.0, 5_000.0), (10_000.0, 5_000.0)]),
        ])
        .unwrap_err();
        assert_eq!(err, GeometryError::DuplicateRouteId("a".into()));
    }

    #[test]
    fn geographic_input_is_checked() {
        let bad =
            GeoRoute { id: "x".into(), waypoints: vec![LatLon::new(95.0, 0.0), LatLon::new(41.0, -90.0)] };
        assert!(matches!(
            Sector::from_geographic(&[bad]),
            Err(GeometryError::LatLonOutOfRange { index: 0, .. })
        ));
        let nan = GeoRoute {
            id: "x".into(),
            waypoints: vec![LatLon::new(41.0, f64::NAN), LatLon::new(41.0, -90.0)],
        };
        assert!(matches!(Sector::from_geographic(&[nan]), Err(GeometryError::NonFinite { index: 0, .. })));
    }
}
