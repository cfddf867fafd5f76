//! How close a route comes to itself: the least distance between two of its
//! points that are at least `gap` apart along it.
//!
//! Aircraft on one route are spaced along it; if the route doubles back,
//! two of them far apart along it can be close in the plane, which no
//! along-track reasoning sees. With points `p(s)` at along-track distance
//! `s`, the query is
//!
//! ```text
//! min { |p(s) − p(t)| : t − s ≥ gap }
//! ```
//!
//! A stretch whose direction turns by at most `θ` in all has
//! `|p(s) − p(t)| ≥ (t − s)·cos(θ/2)` (every direction lies within `θ/2` of
//! the stretch's mean one), so with `gap = 2·d` a stretch turning by at most
//! 120° never comes within `d` of itself: a route has to turn back on itself.
//!
//! For segments `i < j`, with `u`, `v` the distances along each, the
//! difference `p_i(u) − p_j(v)` is affine in `(u, v)`, and the feasible set
//! (the two lengths' box cut by `t − s ≥ gap`) is a convex polygon; its image
//! is a convex polygon in the plane, whose nearest point to the origin is
//! the answer for that pair.
//!
//! ```
//! use airspace::self_approach::closest_self_approach;
//! use airspace::Route;
//! use glam::DVec2;
//! // Out 10 km east, 1 km north, back 10 km west: 1 km from itself.
//! let r = Route::new("u", vec![DVec2::ZERO, DVec2::new(10e3, 0.0), DVec2::new(10e3, 1e3), DVec2::new(0.0, 1e3)])?;
//! let a = closest_self_approach(&r, 3e3).unwrap();
//! assert!((a.distance - 1e3).abs() < 1e-9);
//! // A route with no turn never comes back.
//! let straight = Route::new("s", vec![DVec2::ZERO, DVec2::new(5e3, 0.0), DVec2::new(9e3, 0.0)])?;
//! assert!(closest_self_approach(&straight, 1e3).unwrap().distance >= 1e3);
//! # Ok::<(), airspace::GeometryError>(())
//! ```

use crate::Route;
use glam::DVec2;

/// Where a route comes closest to itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelfApproach {
    /// The distance between the two points, m.
    pub distance: f64,
    /// Their along-track distances from the entry, m (`along[1] − along[0] ≥ gap`).
    pub along: [f64; 2],
}

/// The closest approach of `route` to itself between points at least `gap`
/// (m) apart along it; `None` when the route is shorter than `gap`.
pub fn closest_self_approach(route: &Route, gap: f64) -> Option<SelfApproach> {
    let (points, starts) = (route.waypoints(), route.waypoint_distances());
    let mut best: Option<SelfApproach> = None;
    for i in 0..points.len() - 1 {
        for j in i..points.len() - 1 {
            let (li, lj) = (starts[i + 1] - starts[i], starts[j + 1] - starts[j]);
            // Feasible (u, v): 0 ≤ u ≤ li, 0 ≤ v ≤ lj, (starts[j] + v) − (starts[i] + u) ≥ gap.
            let slack = |q: DVec2| starts[j] + q.y - starts[i] - q.x - gap;
            let corners = [DVec2::ZERO, DVec2::new(li, 0.0), DVec2::new(li, lj), DVec2::new(0.0, lj)];
            let polygon = clip(&corners, slack);
            if polygon.is_empty() {
                continue;
            }
            let (di, dj) = (route.segment_direction(i), route.segment_direction(j));
            // p_i(u) − p_j(v) = (points[i] − points[j]) + u·di − v·dj.
            let (distance, q) = nearest_to_origin(&polygon, points[i] - points[j], di, -dj);
            if best.is_none_or(|b| distance < b.distance) {
                best = Some(SelfApproach { distance, along: [starts[i] + q.x, starts[j] + q.y] });
            }
        }
    }
    best
}

/// The part of a convex polygon where `slack ≥ 0` (`slack` affine), in order.
fn clip(polygon: &[DVec2], slack: impl Fn(DVec2) -> f64) -> Vec<DVec2> {
    let mut out = Vec::with_capacity(polygon.len() + 1);
    for (k, &a) in polygon.iter().enumerate() {
        let b = polygon[(k + 1) % polygon.len()];
        let (sa, sb) = (slack(a), slack(b));
        if sa >= 0.0 {
            out.push(a);
        }
        if (sa >= 0.0) != (sb >= 0.0) {
            out.push(a + (b - a) * (sa / (sa - sb)));
        }
    }
    out
}

/// The least `|c + u·a + v·b|` over a convex polygon of `q = (u, v)`, and where.
fn nearest_to_origin(polygon: &[DVec2], c: DVec2, a: DVec2, b: DVec2) -> (f64, DVec2) {
    let f = |q: DVec2| c + a * q.x + b * q.y;
    // Where the map reaches 0, if it is invertible and that is inside.
    let det = a.perp_dot(b);
    if det.abs() > 1e-12 {
        let q = DVec2::new((-c).perp_dot(b), a.perp_dot(-c)) / det;
        let n = polygon.len();
        let mut sides = (0..n).map(|k| (polygon[(k + 1) % n] - polygon[k]).perp_dot(q - polygon[k]));
        if n >= 3 && (sides.clone().all(|x| x >= 0.0) || sides.all(|x| x <= 0.0)) {
            return (0.0, q);
        }
    }
    // Otherwise on the boundary: the nearest point of each edge's image.
    let mut best = (f64::INFINITY, polygon[0]);
    for (k, &p) in polygon.iter().enumerate() {
        let e = polygon[(k + 1) % polygon.len()] - p;
        let (fp, fe) = (f(p), f(p + e) - f(p));
        let w =
            if fe.length_squared() > 0.0 { (-fp.dot(fe) / fe.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
        let d = (fp + fe * w).length();
        if d < best.0 {
            best = (d, p + e * w);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn a_hairpin_of_two_segments_is_found_beyond_the_gap() {
        // Out 10 km along x, back at a 175° turn: the legs are 5° apart, so
        // points a and b from the turn are √(a² + b² − 2ab·cos 5°) apart;
        // with a + b ≥ 4 km that is least at a = b = 2 km: 4000·sin 2.5° =
        // 174.5 m.
        let back = DVec2::new(10e3, 0.0) + DVec2::from_angle(175f64.to_radians()) * 10e3;
        let r = Route::new("h", vec![DVec2::ZERO, DVec2::new(10e3, 0.0), back]).unwrap();
        let a = closest_self_approach(&r, 4e3).unwrap();
        assert_relative_eq!(a.distance, 4000.0 * 2.5f64.to_radians().sin(), max_relative = 1e-9);
        assert_relative_eq!(a.along[0], 8e3, epsilon = 1e-6);
        assert_relative_eq!(a.along[1], 12e3, epsilon = 1e-6);
    }

    #[test]
    fn a_right_angle_never_comes_within_gap_over_root_two() {
        // Legs of 10 km at 90°: the nearest pair t − s = 3√2 km apart is
        // symmetric about the corner, (3√2/2)·√2 = 3 km apart.
        let r = Route::new("l", vec![DVec2::ZERO, DVec2::new(10e3, 0.0), DVec2::new(10e3, 10e3)]).unwrap();
        let a = closest_self_approach(&r, 3e3 * 2f64.sqrt()).unwrap();
        assert_relative_eq!(a.distance, 3e3, max_relative = 1e-9);
    }

    #[test]
    fn a_route_crossing_itself_is_at_distance_zero_where_it_crosses() {
        // A figure with segment 0 along x from 0 to 10 km and segment 2 back
        // down through (5 km, 0).
        let pts = vec![DVec2::ZERO, DVec2::new(10e3, 0.0), DVec2::new(5e3, 5e3), DVec2::new(5e3, -5e3)];
        let r = Route::new("x", pts).unwrap();
        let a = closest_self_approach(&r, 1e3).unwrap();
        assert!(a.distance < 1e-6, "{a:?}");
        assert_relative_eq!(a.along[0], 5e3, epsilon = 1e-6);
        // 10 km + 5√2 km + 5 km.
        assert_relative_eq!(a.along[1], 15e3 + 5e3 * 2f64.sqrt(), epsilon = 1e-6);
    }

    #[test]
    fn a_route_shorter_than_the_gap_has_no_pair() {
        let r = Route::new("s", vec![DVec2::ZERO, DVec2::new(1e3, 0.0)]).unwrap();
        assert_eq!(closest_self_approach(&r, 2e3), None);
    }
}
