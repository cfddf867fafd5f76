//! The planar frame is right or the sector is refused: across the 180°
//! meridian, near the pole, and for sectors too large for a transverse
//! Mercator (hand-computed lengths and GeographicLib's geodesics).

use airspace::units::to_nmi;
use airspace::{GeoRoute, GeometryError, IntersectionKind, LatLon, ProjectionKind, Sector};
use approx::assert_relative_eq;
use geographiclib_rs::{Geodesic, InverseGeodesic};

fn route(id: &str, points: &[(f64, f64)]) -> GeoRoute {
    GeoRoute { id: id.into(), waypoints: points.iter().map(|&(lat, lon)| LatLon::new(lat, lon)).collect() }
}

fn geodesic_nmi(r: &GeoRoute) -> f64 {
    let g = Geodesic::wgs84();
    r.waypoints.windows(2).map(|w| -> f64 { to_nmi(g.inverse(w[0].lat, w[0].lon, w[1].lat, w[1].lon)) }).sum()
}

const KINDS: [ProjectionKind; 2] = [ProjectionKind::UtmZone, ProjectionKind::Centred];

#[test]
fn a_sector_across_the_antimeridian_projects_as_one_piece() {
    // Along 52° N from 179° E to 179° W: 2° of a parallel of radius
    // a·cos φ / √(1 − e² sin² φ) on WGS-84, 74.166 nmi (the geodesic between
    // the ends is a little shorter); and a route crossing it.
    let routes =
        [route("east", &[(52.0, 179.0), (52.0, -179.0)]), route("north", &[(51.5, 179.9), (52.5, -179.9)])];
    for kind in KINDS {
        let sector = Sector::from_geographic_in(&routes, kind).unwrap();
        let east = sector.routes()[0].length();
        assert_relative_eq!(to_nmi(east), 74.166, max_relative = 1e-3);
        for (r, g) in sector.routes().iter().zip(&routes) {
            assert_relative_eq!(to_nmi(r.length()), geodesic_nmi(g), max_relative = 1e-3);
        }
        let [x] = sector.intersections() else { panic!("one crossing, got {:?}", sector.intersections()) };
        assert_eq!(x.kind, IntersectionKind::Crossing);
        // The crossing is at 180°: 1° of the parallel from the first entry.
        assert_relative_eq!(to_nmi(x.along[0]), 74.166 / 2.0, epsilon = 0.3);
    }
}

#[test]
fn a_sector_near_the_pole_is_accepted_with_its_geodesic_lengths() {
    // 83° N, the format's northern edge less a degree: 40° of longitude is
    // about 290 nmi there.
    let routes = [
        route("west-east", &[(83.0, -20.0), (83.2, 20.0)]),
        route("south-north", &[(82.0, 0.0), (83.9, 2.0)]),
    ];
    for kind in KINDS {
        let sector = Sector::from_geographic_in(&routes, kind).unwrap();
        for (r, g) in sector.routes().iter().zip(&routes) {
            assert_relative_eq!(to_nmi(r.length()), geodesic_nmi(g), max_relative = 1e-3);
        }
        assert_eq!(sector.intersections().len(), 1);
    }
}

#[test]
fn a_sector_too_wide_for_its_frame_is_refused_naming_the_route() {
    // 41° N from 100° W to 80° W: 907 nmi, up to 450 nmi from any central
    // meridian the sector could have, where the scale error is about 0.3 %.
    let routes =
        [route("short", &[(40.0, -91.0), (40.0, -90.0)]), route("wide", &[(41.0, -100.0), (41.0, -80.0)])];
    for kind in KINDS {
        match Sector::from_geographic_in(&routes, kind) {
            Err(e @ GeometryError::ProjectionScale { .. }) => {
                let GeometryError::ProjectionScale { ref route, planar_nmi, geodesic_nmi, .. } = e else {
                    unreachable!()
                };
                assert_eq!(route, "wide");
                assert!(planar_nmi / geodesic_nmi - 1.0 > 1e-3, "{e}");
                assert!(e.to_string().contains("route `wide`"), "{e}");
            }
            other => panic!("{kind:?}: expected a refusal, got {other:?}"),
        }
    }
}

#[test]
fn the_centred_frame_accepts_a_sector_its_utm_zone_cannot() {
    // At 31.6° N from 116° E to 121° E, with a route along 121.6° E: the
    // mean longitude, 120.05° E, is in zone 51, whose central meridian
    // (123° E) is 2–7° from the first route (a mean scale error of about
    // +0.2 %); a meridian at the mean is 1–4° from it (about +0.01 %).
    let routes = [route("a", &[(31.6, 116.0), (31.6, 121.0)]), route("b", &[(30.5, 121.6), (32.5, 121.6)])];
    assert!(matches!(
        Sector::from_geographic_in(&routes, ProjectionKind::UtmZone),
        Err(GeometryError::ProjectionScale { .. })
    ));
    let sector = Sector::from_geographic_in(&routes, ProjectionKind::Centred).unwrap();
    assert_relative_eq!(to_nmi(sector.routes()[0].length()), geodesic_nmi(&routes[0]), max_relative = 1e-3);
}

#[test]
fn a_segment_whose_straight_line_strays_from_its_geodesic_is_refused_and_split_it_loads() {
    // 2,580 nmi from the equator to 43° N (a fuzzed case that was accepted
    // with its crossings 0.2 nmi or more from where the routes meet on the
    // Earth): one straight segment in the plane is not the geodesic.
    let (from, to) = ((0.0, -90.5), (43.0, -91.8));
    let crossing = route("w", &[(41.0, -95.0), (41.5, -88.0)]);
    let long = [crossing.clone(), route("long", &[from, to])];
    assert!(matches!(
        Sector::from_geographic_in(&long, ProjectionKind::UtmZone),
        Err(GeometryError::SegmentStrays { ref route, index: 0, stray_nmi }) if route == "long" && stray_nmi > 0.05
    ));
    // The same geodesic with a waypoint every 1/40 of it.
    let g = Geodesic::wgs84();
    let (s12, azi1, _, _): (f64, f64, f64, f64) = g.inverse(from.0, from.1, to.0, to.1);
    let points: Vec<(f64, f64)> = (0..=40)
        .map(|k| {
            geographiclib_rs::DirectGeodesic::direct(&g, from.0, from.1, azi1, s12 * f64::from(k) / 40.0)
        })
        .collect();
    let split = [crossing, route("long", &points)];
    let sector = Sector::from_geographic_in(&split, ProjectionKind::UtmZone).unwrap();
    assert_relative_eq!(to_nmi(sector.routes()[1].length()), to_nmi(s12), max_relative = 1e-3);
}
