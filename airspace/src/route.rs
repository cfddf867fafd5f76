//! Routes: polylines from entry to exit in the planar frame, parametrised by
//! along-track distance `s` in metres (0 at the entry, `length()` at the exit).

use crate::error::GeometryError;
use crate::geo::heading_of;
use glam::DVec2;

/// Segments shorter than this are treated as zero length, m.
pub const MIN_SEGMENT_LENGTH: f64 = 1.0;

/// One route of a sector: an entry, optional turn points, an exit.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    id: String,
    points: Vec<DVec2>,
    /// Along-track distance of each waypoint; `cum[0] == 0`.
    cum: Vec<f64>,
    /// Unit direction of each segment.
    dirs: Vec<DVec2>,
}

impl Route {
    /// A route through planar waypoints (metres), entry first.
    pub fn new(id: impl Into<String>, points: Vec<DVec2>) -> Result<Self, GeometryError> {
        let id = id.into();
        if points.len() < 2 {
            return Err(GeometryError::TooFewWaypoints { route: id, count: points.len() });
        }
        if let Some(index) = points.iter().position(|p| !p.is_finite()) {
            return Err(GeometryError::NonFinite { route: id, index });
        }
        let mut cum = Vec::with_capacity(points.len());
        let mut dirs = Vec::with_capacity(points.len() - 1);
        cum.push(0.0);
        for (index, w) in points.windows(2).enumerate() {
            let d = w[1] - w[0];
            let len = d.length();
            if len < MIN_SEGMENT_LENGTH {
                return Err(GeometryError::ZeroLengthSegment { route: id, index });
            }
            dirs.push(d / len);
            cum.push(cum[index] + len);
        }
        Ok(Self { id, points, cum, dirs })
    }

    /// The route's id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// Waypoints, entry first, in the planar frame.
    pub fn waypoints(&self) -> &[DVec2] {
        &self.points
    }

    /// Along-track distance of each waypoint, m.
    pub fn waypoint_distances(&self) -> &[f64] {
        &self.cum
    }

    /// Total length, entry to exit, m.
    pub fn length(&self) -> f64 {
        *self.cum.last().expect("a route has two waypoints")
    }

    /// The entry point.
    pub fn entry(&self) -> DVec2 {
        self.points[0]
    }

    /// The exit point.
    pub fn exit(&self) -> DVec2 {
        *self.points.last().expect("a route has two waypoints")
    }

    /// Distance left to the exit from along-track `s`, m (never negative).
    pub fn remaining(&self, s: f64) -> f64 {
        (self.length() - s).max(0.0)
    }

    /// The segment that along-track `s` lies on: the last segment whose start
    /// is at or before `s` (clamped to the route).
    pub fn segment_at(&self, s: f64) -> usize {
        // cum[1..] are segment ends; the first end strictly after s names the segment.
        let i = self.cum[1..].partition_point(|&end| end <= s);
        i.min(self.dirs.len() - 1)
    }

    /// Unit direction of segment `i`.
    pub fn segment_direction(&self, i: usize) -> DVec2 {
        self.dirs[i]
    }

    /// Position on segment `i` at along-track `s` (extrapolating off its ends).
    pub fn position_on(&self, i: usize, s: f64) -> DVec2 {
        self.points[i] + self.dirs[i] * (s - self.cum[i])
    }

    /// Position at along-track `s`, clamped to the route.
    pub fn position_at(&self, s: f64) -> DVec2 {
        let s = s.clamp(0.0, self.length());
        self.position_on(self.segment_at(s), s)
    }

    /// Unit direction of flight at along-track `s` (at a waypoint: the
    /// outgoing segment's).
    pub fn direction_at(&self, s: f64) -> DVec2 {
        self.dirs[self.segment_at(s)]
    }

    /// Grid heading at along-track `s`: radians clockwise from grid north.
    pub fn heading_at(&self, s: f64) -> f64 {
        heading_of(self.direction_at(s))
    }

    /// The point of the route nearest to `p`: its along-track distance and
    /// how far `p` is from it, m.
    pub fn project(&self, p: DVec2) -> (f64, f64) {
        let mut best = (0.0, f64::INFINITY);
        for (i, d) in self.dirs.iter().enumerate() {
            let seg_len = self.cum[i + 1] - self.cum[i];
            let t = (p - self.points[i]).dot(*d).clamp(0.0, seg_len);
            let dist = (self.points[i] + *d * t).distance(p);
            if dist < best.1 {
                best = (self.cum[i] + t, dist);
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::FRAC_PI_2;

    fn dogleg() -> Route {
        // East 3000 m, then north 4000 m.
        Route::new("r", vec![DVec2::ZERO, DVec2::new(3000.0, 0.0), DVec2::new(3000.0, 4000.0)]).unwrap()
    }

    #[test]
    fn along_track_geometry() {
        let r = dogleg();
        assert_relative_eq!(r.length(), 7000.0);
        assert_relative_eq!(r.remaining(2500.0), 4500.0);
        assert_relative_eq!(r.remaining(8000.0), 0.0);
        assert_eq!(r.position_at(1500.0), DVec2::new(1500.0, 0.0));
        assert_eq!(r.position_at(5000.0), DVec2::new(3000.0, 2000.0));
        assert_relative_eq!(r.heading_at(10.0), FRAC_PI_2);
        // At the turn point the outgoing segment counts.
        assert_relative_eq!(r.heading_at(3000.0), 0.0);
        assert_eq!(r.segment_at(2999.9), 0);
        assert_eq!(r.segment_at(3000.0), 1);
        assert_eq!(r.segment_at(7000.0), 1);
        assert_eq!(r.position_at(-5.0), DVec2::ZERO);
        assert_eq!(r.position_at(1e9), DVec2::new(3000.0, 4000.0));
    }

    #[test]
    fn projection_onto_route() {
        let r = dogleg();
        let (s, d) = r.project(DVec2::new(1000.0, 250.0));
        assert_relative_eq!(s, 1000.0);
        assert_relative_eq!(d, 250.0);
        let (s, d) = r.project(DVec2::new(3100.0, 1000.0));
        assert_relative_eq!(s, 4000.0);
        assert_relative_eq!(d, 100.0);
    }

    #[test]
    fn rejects_bad_routes() {
        assert!(matches!(
            Route::new("a", vec![DVec2::ZERO]),
            Err(GeometryError::TooFewWaypoints { count: 1, .. })
        ));
        assert!(matches!(
            Route::new("a", vec![DVec2::ZERO, DVec2::new(0.2, 0.0)]),
            Err(GeometryError::ZeroLengthSegment { index: 0, .. })
        ));
        assert!(matches!(
            Route::new("a", vec![DVec2::ZERO, DVec2::new(f64::NAN, 0.0)]),
            Err(GeometryError::NonFinite { index: 1, .. })
        ));
    }
}
