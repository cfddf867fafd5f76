//! The geodesic oracle passes every shipped sector and catches a sector
//! whose planar geometry does not match its file.

use scenarios::oracle::{check, Disagreement, INTERSECTION_TOLERANCE_NMI};
use scenarios::Scenario;
use std::sync::Arc;

#[test]
fn every_shipped_sector_agrees_with_its_geodesics() {
    let mut worst = scenarios::oracle::Agreement::default();
    let mut keep = |name: &str, s: &Scenario| {
        let a = check(s).unwrap_or_else(|e| panic!("{name}: {e:?}"));
        worst.length_error = worst.length_error.max(a.length_error);
        worst.intersection_nmi = worst.intersection_nmi.max(a.intersection_nmi);
    };
    for name in ["a", "b", "c", "d"] {
        keep(name, &Scenario::builtin(name).unwrap());
    }
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/data/real");
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(path.to_str().unwrap()).unwrap();
            keep(&path.display().to_string(), &s);
        }
    }
    // Well inside the bounds: the oracle's tolerance is not what passes them.
    // Worst measured: 0.049 % and 0.045 nmi.
    assert!(worst.length_error < 6e-4 && worst.intersection_nmi < 0.06, "{worst:?}");
}

#[test]
fn a_sector_whose_plane_does_not_match_its_file_is_caught() {
    // Case A with one route moved 5 km east in the plane: the crossing is
    // found about 5 km from where the file's routes meet on the Earth.
    let mut s = Scenario::builtin("a").unwrap();
    let mut routes: Vec<airspace::Route> = s.sector.routes().to_vec();
    let r = &routes[0];
    let moved: Vec<_> = r.waypoints().iter().map(|&p| p + glam::DVec2::new(5e3, 0.0)).collect();
    routes[0] = airspace::Route::new(r.id(), moved).unwrap();
    s.sector = Arc::new(airspace::Sector::from_planar(routes).unwrap());
    match check(&s) {
        Err(Disagreement::Intersection { apart_nmi, .. }) => assert!(apart_nmi > INTERSECTION_TOLERANCE_NMI),
        other => panic!("expected an intersection disagreement, got {other:?}"),
    }
}

#[test]
fn the_equator_and_the_prime_meridian_cross_at_the_origin() {
    // By symmetry both geodesics cross at (0°, 0°), the middle of each
    // route, and the plane (centred on 0°) finds the crossing there too.
    let text = "name = \"origin\"\nprojection = \"centred\"\n\
        [[routes]]\nid = \"equator\"\nwaypoints = [{ lat = 0.0, lon = -1.0 }, { lat = 0.0, lon = 1.0 }]\n\
        [[routes]]\nid = \"meridian\"\nwaypoints = [{ lat = -1.0, lon = 0.0 }, { lat = 1.0, lon = 0.0 }]\n";
    let s = Scenario::from_toml(text, "origin.toml").unwrap();
    let x = &s.sector.intersections()[0];
    let half = |r: usize| s.sector.routes()[r].length() / 2.0;
    assert!((x.along[0] - half(0)).abs() < 1e-6 && (x.along[1] - half(1)).abs() < 1e-6, "{x:?}");
    let a = check(&s).unwrap();
    assert!(a.intersection_nmi < 1e-6, "{a:?}");
}
