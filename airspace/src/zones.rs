//! Conflict zones: where two routes come within a distance `R` of each
//! other, as an along-track interval on each route.
//!
//! A crossing point says where two routes meet; real route networks also
//! converge at shallow angles, run side by side without touching, and share
//! stretches. What matters for separation is where the *paths* are close: a
//! zone of routes `a` and `b` is a pair of intervals `[a₀, a₁]` on `a` and
//! `[b₀, b₁]` on `b` such that every point of `a` in `[a₀, a₁]` is within `R`
//! of `b` (and the other way), and no point outside is.
//!
//! # The maths
//!
//! For a point moving along segment `i` of `a`, `p + r·t` (`r` a unit
//! vector, `t ∈ [0, ℓ]`), its distance to segment `j` of `b` is convex in
//! `t`, so the set where it is at most `R` is one interval: the line's
//! intersection with the *stadium* around segment `j` (the segment swept by a
//! disk of radius `R`). The stadium is the union of a rectangle and two end
//! disks; the interval is the hull of the line's intervals in each. Each
//! segment pair with a non-empty interval gives a piece (an interval on each
//! route); pieces whose intervals overlap on both routes are one zone.
//!
//! For two straight routes crossing at an angle `θ` far from their ends, the
//! zone is `±R / sin θ` around the crossing on each route:
//!
//! ```
//! use airspace::{Route, zones::ConflictZones};
//! use glam::DVec2;
//!
//! let ew = Route::new("ew", vec![DVec2::new(-50e3, 0.0), DVec2::new(50e3, 0.0)])?;
//! // 30° from east–west, through the origin.
//! let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
//! let slant = Route::new("slant", vec![DVec2::new(-50e3 * c, -50e3 * s), DVec2::new(50e3 * c, 50e3 * s)])?;
//! let zones = ConflictZones::new(&[ew, slant], 5_000.0);
//! let z = zones.between(0, 1)[0];
//! // 5 km / sin 30° = 10 km either side of the crossing, 50 km from each entry.
//! assert!((z.along[0][0] - 40e3).abs() < 1e-6 && (z.along[0][1] - 60e3).abs() < 1e-6);
//! assert!((z.along[1][0] - 40e3).abs() < 1e-6 && (z.along[1][1] - 60e3).abs() < 1e-6);
//! # Ok::<(), airspace::GeometryError>(())
//! ```

use crate::route::Route;
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// Pieces closer than this along a route, m, are one zone.
const JOIN_TOLERANCE: f64 = 1.0;

/// Where two routes are within the zone distance of each other.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConflictZone {
    /// The two route indices, in the order of the query that returned it.
    pub routes: [usize; 2],
    /// Along-track start and end of the zone on each route, m.
    pub along: [[f64; 2]; 2],
}

impl ConflictZone {
    fn swapped(self) -> Self {
        Self { routes: [self.routes[1], self.routes[0]], along: [self.along[1], self.along[0]] }
    }

    /// Whether aircraft at `sa` on the first route and `sb` on the second
    /// have not both passed the zone: neither has flown beyond its end.
    pub fn ahead_or_in(&self, sa: f64, sb: f64) -> bool {
        sa <= self.along[0][1] && sb <= self.along[1][1]
    }
}

/// Every conflict zone of a set of routes for one distance `R`, indexed by
/// route pair.
#[derive(Debug, Clone, PartialEq)]
pub struct ConflictZones {
    distance: f64,
    routes: usize,
    /// Zones of pair (a, b), `a < b`, oriented (a, b), in order along `a`;
    /// then the same oriented (b, a), in order along `b`.
    zones: Vec<ConflictZone>,
    /// Per ordered pair `a * routes + b`: its range in `zones`.
    ranges: Vec<(u32, u32)>,
}

impl ConflictZones {
    /// The zones of every pair of distinct routes at distance `distance`, m.
    pub fn new(routes: &[Route], distance: f64) -> Self {
        let n = routes.len();
        let mut zones = Vec::new();
        let mut ranges = vec![(0u32, 0u32); n * n];
        let index = |len: usize| u32::try_from(len).expect("zones fit in u32");
        for a in 0..n {
            for b in 0..n {
                if a == b {
                    continue;
                }
                let start = zones.len();
                if a < b {
                    zones.extend(
                        pair_zones(&routes[a], &routes[b], distance)
                            .into_iter()
                            .map(|along| ConflictZone { routes: [a, b], along }),
                    );
                } else {
                    let (s, e) = ranges[b * n + a];
                    let mut mirrored: Vec<ConflictZone> =
                        zones[s as usize..e as usize].iter().map(|z| z.swapped()).collect();
                    mirrored.sort_by(|x, y| x.along[0][0].total_cmp(&y.along[0][0]));
                    zones.extend(mirrored);
                }
                ranges[a * n + b] = (index(start), index(zones.len()));
            }
        }
        Self { distance, routes: n, zones, ranges }
    }

    /// The distance `R` the zones were built for, m.
    pub fn distance(&self) -> f64 {
        self.distance
    }

    /// The zones of routes `a` and `b` (distinct), oriented `[a, b]`, in
    /// order along `a`. Empty for the same route.
    pub fn between(&self, a: usize, b: usize) -> &[ConflictZone] {
        if a == b || a >= self.routes || b >= self.routes {
            return &[];
        }
        let (s, e) = self.ranges[a * self.routes + b];
        &self.zones[s as usize..e as usize]
    }

    /// The first zone along `a` that aircraft at `sa` on `a` and `sb` on
    /// `b` have not both passed ([`ConflictZone::ahead_or_in`]).
    pub fn ahead(&self, a: usize, sa: f64, b: usize, sb: f64) -> Option<&ConflictZone> {
        self.between(a, b).iter().find(|z| z.ahead_or_in(sa, sb))
    }
}

/// The zones of two routes: along-track intervals on `a` and on `b`.
fn pair_zones(a: &Route, b: &Route, distance: f64) -> Vec<[[f64; 2]; 2]> {
    let (pa, ca) = (a.waypoints(), a.waypoint_distances());
    let (pb, cb) = (b.waypoints(), b.waypoint_distances());
    let mut pieces: Vec<[[f64; 2]; 2]> = Vec::new();
    for i in 0..pa.len() - 1 {
        for j in 0..pb.len() - 1 {
            let on_a = near_interval(pa[i], pa[i + 1], pb[j], pb[j + 1], distance);
            let on_b = near_interval(pb[j], pb[j + 1], pa[i], pa[i + 1], distance);
            if let (Some(ia), Some(ib)) = (on_a, on_b) {
                pieces.push([[ca[i] + ia[0], ca[i] + ia[1]], [cb[j] + ib[0], cb[j] + ib[1]]]);
            }
        }
    }
    // Join pieces that overlap on both routes until none do.
    let overlaps = |x: [f64; 2], y: [f64; 2]| x[0] <= y[1] + JOIN_TOLERANCE && y[0] <= x[1] + JOIN_TOLERANCE;
    let mut zones: Vec<[[f64; 2]; 2]> = Vec::new();
    for p in pieces {
        let mut merged = p;
        while let Some(k) = zones.iter().position(|z| overlaps(z[0], merged[0]) && overlaps(z[1], merged[1]))
        {
            let z = zones.swap_remove(k);
            merged = [
                [z[0][0].min(merged[0][0]), z[0][1].max(merged[0][1])],
                [z[1][0].min(merged[1][0]), z[1][1].max(merged[1][1])],
            ];
        }
        zones.push(merged);
    }
    zones.sort_by(|x, y| x[0][0].total_cmp(&y[0][0]));
    zones
}

/// The along-track interval of segment `p0`–`p1` (measured from `p0`) within
/// `r` of segment `q0`–`q1`, or `None`.
fn near_interval(p0: DVec2, p1: DVec2, q0: DVec2, q1: DVec2, r: f64) -> Option<[f64; 2]> {
    let len = p0.distance(p1);
    let dir = (p1 - p0) / len;
    let (q_len, q_dir) = (q0.distance(q1), (q1 - q0) / q0.distance(q1));
    let mut hull: Option<[f64; 2]> = None;
    let mut add = |iv: Option<[f64; 2]>| {
        if let Some([lo, hi]) = iv {
            let (lo, hi) = (lo.max(0.0), hi.min(len));
            if lo <= hi {
                hull = Some(hull.map_or([lo, hi], |h| [h[0].min(lo), h[1].max(hi)]));
            }
        }
    };
    // The two end disks: |p0 + dir·t − c|² ≤ r².
    for c in [q0, q1] {
        let w = p0 - c;
        let (half_b, cc) = (dir.dot(w), w.length_squared() - r * r);
        let disc = half_b * half_b - cc;
        add((disc >= 0.0).then(|| [-half_b - disc.sqrt(), -half_b + disc.sqrt()]));
    }
    // The rectangle: projection on q's line in [0, q_len], offset from it in [−r, r].
    let w = p0 - q0;
    let along = slab(w.dot(q_dir), dir.dot(q_dir), 0.0, q_len);
    let across = slab(cross(q_dir, w), cross(q_dir, dir), -r, r);
    add(match (along, across) {
        (Some(x), Some(y)) => Some([x[0].max(y[0]), x[1].min(y[1])]),
        _ => None,
    });
    hull
}

/// The `t` with `lo ≤ value + slope·t ≤ hi`: an interval, the whole line, or `None`.
fn slab(value: f64, slope: f64, lo: f64, hi: f64) -> Option<[f64; 2]> {
    if slope.abs() < 1e-12 {
        return (lo..=hi).contains(&value).then_some([f64::NEG_INFINITY, f64::INFINITY]);
    }
    let (t0, t1) = ((lo - value) / slope, (hi - value) / slope);
    Some([t0.min(t1), t0.max(t1)])
}

fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const NMI: f64 = 1852.0;

    fn route(id: &str, pts: &[(f64, f64)]) -> Route {
        Route::new(id, pts.iter().map(|&(x, y)| DVec2::new(x * NMI, y * NMI)).collect()).unwrap()
    }

    #[test]
    fn a_right_angle_crossing_is_plus_minus_the_distance() {
        let zones = ConflictZones::new(
            &[route("ew", &[(-40.0, 0.0), (60.0, 0.0)]), route("sn", &[(0.0, -30.0), (0.0, 70.0)])],
            3.0 * NMI,
        );
        let z = zones.between(0, 1);
        assert_eq!(z.len(), 1);
        // On ew the crossing is 40 nmi from the entry, on sn 30 nmi.
        assert_relative_eq!(z[0].along[0][0] / NMI, 37.0, epsilon = 1e-9);
        assert_relative_eq!(z[0].along[0][1] / NMI, 43.0, epsilon = 1e-9);
        assert_relative_eq!(z[0].along[1][0] / NMI, 27.0, epsilon = 1e-9);
        assert_relative_eq!(z[0].along[1][1] / NMI, 33.0, epsilon = 1e-9);
        // The other orientation is the same zone, swapped.
        assert_eq!(zones.between(1, 0)[0].along, [z[0].along[1], z[0].along[0]]);
        // Passed by one aircraft: no longer ahead.
        assert!(zones.ahead(0, 42.0 * NMI, 1, 0.0).is_some());
        assert!(zones.ahead(0, 43.5 * NMI, 1, 0.0).is_none());
        assert!(zones.ahead(0, 0.0, 0, 0.0).is_none(), "a route has no zone with itself");
    }

    #[test]
    fn a_twenty_degree_convergence_at_a_shared_fix() {
        // Both routes pass through the fix at (0, 0) and go on apart, 20°
        // between them: on each, R / sin 20° either side (8.771 nmi for 3 nmi).
        let (c, s) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
        let zones = ConflictZones::new(
            &[
                route("a", &[(-50.0, 0.0), (0.0, 0.0), (50.0, 0.0)]),
                route("b", &[(-50.0 * c, -50.0 * s), (0.0, 0.0), (50.0 * c, 50.0 * s)]),
            ],
            3.0 * NMI,
        );
        let z = zones.between(0, 1);
        assert_eq!(z.len(), 1, "{z:?}");
        let half = 3.0 / s;
        assert_relative_eq!(half, 8.7714, epsilon = 1e-4);
        for k in 0..2 {
            assert_relative_eq!(z[0].along[k][0] / NMI, 50.0 - half, epsilon = 1e-9);
            assert_relative_eq!(z[0].along[k][1] / NMI, 50.0 + half, epsilon = 1e-9);
        }
    }

    #[test]
    fn parallel_routes_two_nmi_apart_are_one_zone_of_their_whole_length() {
        let zones = ConflictZones::new(
            &[route("a", &[(0.0, 0.0), (40.0, 0.0), (100.0, 0.0)]), route("b", &[(0.0, 2.0), (100.0, 2.0)])],
            3.0 * NMI,
        );
        let z = zones.between(0, 1);
        assert_eq!(z.len(), 1, "{z:?}");
        assert_relative_eq!(z[0].along[0][0], 0.0);
        assert_relative_eq!(z[0].along[0][1] / NMI, 100.0, epsilon = 1e-9);
        assert_relative_eq!(z[0].along[1][1] / NMI, 100.0, epsilon = 1e-9);
        // 4 nmi apart they are never within 3 nmi.
        let apart = ConflictZones::new(
            &[route("a", &[(0.0, 0.0), (100.0, 0.0)]), route("b", &[(0.0, 4.0), (100.0, 4.0)])],
            3.0 * NMI,
        );
        assert!(apart.between(0, 1).is_empty());
    }

    #[test]
    fn a_fix_shared_by_three_routes_gives_three_zones() {
        // Through the origin at 0°, 60° and 120°: each pair crosses at 60°,
        // a zone of R / sin 60° = 3.4641 nmi either side.
        let line = |deg: f64| {
            let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
            vec![(-50.0 * c, -50.0 * s), (50.0 * c, 50.0 * s)]
        };
        let routes: Vec<Route> =
            [0.0, 60.0, 120.0].iter().enumerate().map(|(i, &d)| route(&i.to_string(), &line(d))).collect();
        let zones = ConflictZones::new(&routes, 3.0 * NMI);
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            let z = zones.between(a, b);
            assert_eq!(z.len(), 1);
            assert_relative_eq!(
                z[0].along[0][0] / NMI,
                50.0 - 3.0 / 60f64.to_radians().sin(),
                epsilon = 1e-9
            );
            assert_relative_eq!(
                z[0].along[1][1] / NMI,
                50.0 + 3.0 / 60f64.to_radians().sin(),
                epsilon = 1e-9
            );
        }
    }

    #[test]
    fn a_merge_is_one_zone_from_before_the_join_to_the_shared_end() {
        // b joins a at (60, 0) from 30° to its left and flies a's path to the exit.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let zones = ConflictZones::new(
            &[
                route("a", &[(0.0, 0.0), (100.0, 0.0)]),
                route("b", &[(60.0 - 40.0 * c, 40.0 * s), (60.0, 0.0), (100.0, 0.0)]),
            ],
            3.0 * NMI,
        );
        let z = zones.between(0, 1);
        assert_eq!(z.len(), 1, "{z:?}");
        // On a: from where b's inbound leg comes within 3 nmi (3 / sin 30° = 6 nmi before the join).
        assert_relative_eq!(z[0].along[0][0] / NMI, 54.0, epsilon = 1e-9);
        assert_relative_eq!(z[0].along[0][1] / NMI, 100.0, epsilon = 1e-9);
        assert_relative_eq!(z[0].along[1][0] / NMI, 34.0, epsilon = 1e-9);
        assert_relative_eq!(z[0].along[1][1] / NMI, 80.0, epsilon = 1e-9);
    }
}
