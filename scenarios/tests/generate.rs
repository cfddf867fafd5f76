//! The procedural generator: every generated sector loads, wherever it is
//! placed (across the 180° meridian, near either pole), with its routes'
//! geodesic lengths, and its intersections (found by the sector's own
//! geometry, in the projected frame) are the ones the generator built
//! (placed on the ellipsoid).

use airspace::LatLon;
use proptest::prelude::*;
use scenarios::generate::{generate, generate_at, Family};
use scenarios::Scenario;
use strum::VariantArray;

/// Distances agree within the projection's scale (the 0.1 % a sector is
/// refused beyond) plus 0.1 nmi.
fn close(projected: f64, geodesic: f64) -> bool {
    (projected - geodesic).abs() <= 1e-3 * geodesic + 0.1
}

/// Centres anywhere the generated sectors fit the format, half of them
/// within 2° of the 180° meridian.
fn centre() -> impl Strategy<Value = LatLon> {
    let lon = prop_oneof![-180.0..180.0, 178.0..180.0, -180.0..-178.0];
    (-75.0..79.0, lon).prop_map(|(lat, lon)| LatLon::new(lat, lon))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn generated_sectors_load_with_the_intersections_they_were_built_with(
        family in proptest::sample::select(Family::VARIANTS.to_vec()),
        seed in any::<u64>(),
        centre in centre(),
    ) {
        prop_assert_eq!(&generate(family, seed), &generate(family, seed), "the same seed gives the same sector");
        let g = generate_at(family, seed, centre);
        let scenario = Scenario::from_toml(&g.text, "generated").map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(scenarios::oracle::check(&scenario).is_ok(), "{:?}", scenarios::oracle::check(&scenario));
        let s = scenario.summary();
        for r in &s.route_details {
            prop_assert!((r.length_nmi / r.great_circle_nmi - 1.0).abs() <= 1e-3, "{r:?}");
        }
        let ids: Vec<&str> = s.route_details.iter().map(|r| r.id.as_str()).collect();
        prop_assert_eq!(s.intersection_details.len(), g.expected.len(), "{:#?}", s.intersection_details);
        for e in &g.expected {
            let names = [ids[e.routes[0]], ids[e.routes[1]]];
            let found = s.intersection_details.iter().find(|x| {
                x.kind == e.kind
                    && ((x.routes == [names[0].to_string(), names[1].to_string()]
                        && close(x.along_nmi[0], e.along_nmi[0])
                        && close(x.along_nmi[1], e.along_nmi[1]))
                        || (x.routes == [names[1].to_string(), names[0].to_string()]
                            && close(x.along_nmi[0], e.along_nmi[1])
                            && close(x.along_nmi[1], e.along_nmi[0])))
            });
            prop_assert!(found.is_some(), "{e:?} not among {:#?}", s.intersection_details);
        }
    }
}

/// What each family is for, on a few seeds: the feature it promises.
#[test]
fn each_family_has_its_feature() {
    for seed in 0..8 {
        let summary = |f| Scenario::from_toml(&generate(f, seed).text, "generated").unwrap().summary();
        let s = summary(Family::SharedFix);
        assert_eq!((s.routes, s.crossings, s.merges), (3, 3, 0), "three routes through one fix");
        let s = summary(Family::ShallowMerge);
        assert_eq!((s.routes, s.crossings, s.merges), (3, 2, 1), "a merge, a crossing on the shared stretch");
        let s = summary(Family::Parallel);
        assert_eq!((s.routes, s.intersections), (2, 0), "corridors side by side never meet");
        let s = summary(Family::EntryCrossing);
        let along = s.intersection_details[0].along_nmi[1];
        assert!((10.0 - 0.2..=30.0 + 0.2).contains(&along), "a crossing {along} nmi after an entry");
    }
}
