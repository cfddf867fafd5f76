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
    assert!(worst.length_error < 6e-4 && worst.intersection_nmi < 0.1, "{worst:?}");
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
