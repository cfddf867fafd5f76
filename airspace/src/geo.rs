//! Geography: latitude/longitude waypoints and their projection, once, into
//! the planar metric frame in which the simulator works.
//!
//! The frame is a transverse Mercator on WGS-84 with UTM's scale factor
//! (0.9996) and false easting: `x` is easting and `y` northing, in metres.
//! Headings are grid headings: radians clockwise from grid north. Its central
//! meridian is a named setting, [`ProjectionKind`]:
//!
//! - `utm-zone` (the paper's): the Universal Transverse Mercator zone of the
//!   sector's centroid. One zone serves the whole sector, so that the frame is
//!   continuous even when a sector reaches into the next zone.
//! - `centred`: the sector's own mean longitude, for sectors that reach too
//!   far from their zone's central meridian.
//!
//! Longitudes are taken on the sector's side of the antimeridian (a point at
//! 179° W in a sector centred at 179.5° E is at 181° E), so a sector across
//! the 180° meridian projects as one piece.
//!
//! # Error bound
//!
//! The projection is conformal, with a point scale factor
//! `k ≈ 0.9996 · (1 + (x/R)²/2)` at a distance `x` east or west of the central
//! meridian (`R` the Earth's radius). Over the case-study region (40–43.5° N,
//! 95.1–90.1° W, zone 15, central meridian 93° W) `k` stays within
//! 0.9996–1.0004, so a planar distance differs from the geodesic one by at
//! most 0.04 % (0.09 nmi over a 225 nmi route, 2.2 m over the 3 nmi
//! separation). `k` reaches 1.001 (0.1 %) at `x ≈ 337 km` (182 nmi): a sector
//! with a route whose length is off by more is refused ([`MAX_SCALE_ERROR`], checked in
//! [`crate::Sector::from_geographic_in`] against GeographicLib's geodesics).

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// A point on the WGS-84 ellipsoid, in decimal degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatLon {
    /// Latitude, degrees north, in [−90, 90].
    pub lat: f64,
    /// Longitude, degrees east, in [−180, 180].
    pub lon: f64,
}

impl LatLon {
    /// A point from latitude and longitude in degrees.
    pub const fn new(lat: f64, lon: f64) -> Self {
        Self { lat, lon }
    }

    /// Whether both coordinates are finite and in range. UTM is defined
    /// between 80° S and 84° N; beyond that this projection is refused.
    pub fn is_valid(&self) -> bool {
        self.lat.is_finite()
            && self.lon.is_finite()
            && (-80.0..=84.0).contains(&self.lat)
            && (-180.0..=180.0).contains(&self.lon)
    }
}

/// Where a sector's projection has its central meridian (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProjectionKind {
    /// The UTM zone of the sector's centroid (the paper's frame).
    #[default]
    UtmZone,
    /// The sector's mean longitude.
    Centred,
}

/// The largest relative difference between a route's projected length and
/// its WGS-84 geodesic length that a sector may have: 0.1 %.
pub const MAX_SCALE_ERROR: f64 = 1e-3;

/// The farthest a segment's straight line in the plane may stray from its
/// geodesic (checked at the geodesic's middle), m: 0.05 nmi. A segment is
/// flown as the straight line, so a longer one must be split by waypoints.
pub const MAX_CHORD_STRAY: f64 = 92.6;

/// A transverse Mercator projection fixed to one central meridian and hemisphere.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Projection {
    /// The UTM zone whose formulas are used, 1–60.
    zone: u8,
    /// Degrees added to a longitude before projecting in `zone`: 0 for a UTM
    /// zone, the zone's central meridian minus the sector's when centred.
    shift: f64,
    /// The central meridian, degrees east.
    central_meridian: f64,
    /// Whether northings carry the southern hemisphere's false northing.
    south: bool,
}

/// The false northing of the southern hemisphere, m.
const SOUTH_FALSE_NORTHING: f64 = 10_000_000.0;

/// `lon` on the side of the antimeridian nearest `reference`, degrees:
/// unchanged (bit for bit) when already within 180° of it.
fn unwrap_lon(lon: f64, reference: f64) -> f64 {
    let d = lon - reference;
    if d > 180.0 {
        lon - 360.0
    } else if d < -180.0 {
        lon + 360.0
    } else {
        lon
    }
}

impl Projection {
    /// UTM zone `zone` (1–60) of the given hemisphere.
    pub fn utm_zone(zone: u8, south: bool) -> Self {
        Self { zone, shift: 0.0, central_meridian: f64::from(zone) * 6.0 - 183.0, south }
    }

    /// The projection of `kind` for a set of points: the hemisphere of their
    /// centroid, and the UTM zone of the centroid or its longitude as the
    /// central meridian (an empty set gets zone 31 north).
    pub fn for_points<'a>(kind: ProjectionKind, points: impl IntoIterator<Item = &'a LatLon>) -> Self {
        let (mut lat, mut lon, mut n) = (0.0, 0.0, 0usize);
        let mut first = None;
        for p in points {
            let reference = *first.get_or_insert(p.lon);
            lat += p.lat;
            lon += unwrap_lon(p.lon, reference);
            n += 1;
        }
        let n = n.max(1) as f64;
        let (lat, lon) = (lat / n, unwrap_lon(lon / n, 0.0));
        let south = lat < 0.0;
        match kind {
            ProjectionKind::UtmZone => {
                Self::utm_zone(utm::lat_lon_to_zone_number(lat, lon.min(179.999_999)), south)
            }
            // Zone 31's formulas (central meridian 3° E), longitudes shifted.
            ProjectionKind::Centred => Self { zone: 31, shift: 3.0 - lon, central_meridian: lon, south },
        }
    }

    /// The central meridian, degrees east.
    pub fn central_meridian(&self) -> f64 {
        self.central_meridian
    }

    /// Projects a point into this frame: (easting, northing) in metres.
    pub fn project(&self, p: LatLon) -> DVec2 {
        let lon = unwrap_lon(p.lon, self.central_meridian);
        let lon = if self.shift == 0.0 { lon } else { lon + self.shift };
        let (northing, easting, _) = utm::to_utm_wgs84(p.lat, lon, self.zone);
        // The crate adds the false northing by the point's own hemisphere;
        // use the sector's instead, so the frame has no jump at the equator.
        let own = if p.lat > 0.0 { 0.0 } else { SOUTH_FALSE_NORTHING };
        let ours = if self.south { SOUTH_FALSE_NORTHING } else { 0.0 };
        DVec2::new(easting, northing - own + ours)
    }
}

/// Grid heading of a direction vector: radians clockwise from grid north, in [0, 2π).
pub fn heading_of(direction: DVec2) -> f64 {
    direction.x.atan2(direction.y).rem_euclid(std::f64::consts::TAU)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::to_nmi;
    use approx::assert_relative_eq;
    use geographiclib_rs::{Geodesic, InverseGeodesic};

    fn geodesic_m(a: LatLon, b: LatLon) -> f64 {
        Geodesic::wgs84().inverse(a.lat, a.lon, b.lat, b.lon)
    }

    #[test]
    fn case_region_is_zone_15_north() {
        let pts = [LatLon::new(41.0144, -95.0246), LatLon::new(41.5919, -90.1034)];
        let p = Projection::for_points(ProjectionKind::UtmZone, &pts);
        assert_eq!(p, Projection::utm_zone(15, false));
        // On the central meridian at the equator easting is exactly 500 km.
        assert_relative_eq!(p.project(LatLon::new(0.0, -93.0)).x, 500_000.0, epsilon = 1e-6);
    }

    #[test]
    fn projection_error_over_case_region_is_below_bound() {
        let proj = Projection::utm_zone(15, false);
        let mut worst: f64 = 0.0;
        // A grid of pairs over 40–43.5 N, 95.1–90.1 W.
        let lats = [40.0, 40.9, 41.8, 42.6, 43.5];
        let lons = [-95.1, -93.9, -92.6, -91.4, -90.1];
        for &la in &lats {
            for &lo in &lons {
                for &lb in &lats {
                    for &lob in &lons {
                        let (a, b) = (LatLon::new(la, lo), LatLon::new(lb, lob));
                        let g = geodesic_m(a, b);
                        if g < 1_000.0 {
                            continue;
                        }
                        let planar = proj.project(a).distance(proj.project(b));
                        worst = worst.max((planar - g).abs() / g);
                    }
                }
            }
        }
        assert!(worst < 4.0e-4, "worst relative error {worst}");
    }

    #[test]
    fn case_a_route_is_about_225_nmi() {
        let a = LatLon::new(41.0144, -95.0246);
        let b = LatLon::new(41.5919, -90.1034);
        let proj = Projection::for_points(ProjectionKind::UtmZone, &[a, b]);
        let planar = to_nmi(proj.project(a).distance(proj.project(b)));
        let great_circle = to_nmi(geodesic_m(a, b));
        assert_relative_eq!(planar, great_circle, max_relative = 4e-4);
        assert!((220.0..230.0).contains(&planar), "{planar}");
    }

    #[test]
    fn southern_sector_has_no_jump_at_equator() {
        let proj = Projection::utm_zone(31, true);
        let n = proj.project(LatLon::new(0.001, 3.0)).y;
        let s = proj.project(LatLon::new(-0.001, 3.0)).y;
        assert_relative_eq!(n - s, 221.0, epsilon = 1.0);
    }

    #[test]
    fn headings_are_clockwise_from_north() {
        assert_relative_eq!(heading_of(DVec2::Y), 0.0);
        assert_relative_eq!(heading_of(DVec2::X), std::f64::consts::FRAC_PI_2);
        assert_relative_eq!(heading_of(-DVec2::Y), std::f64::consts::PI);
        assert_relative_eq!(heading_of(-DVec2::X), 1.5 * std::f64::consts::PI);
    }
}
