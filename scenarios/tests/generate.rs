//! The procedural generator: every generated sector loads, and its
//! intersections (found by the sector's own geometry, in the projected
//! frame) are the ones the generator built (placed on the ellipsoid).

use proptest::prelude::*;
use scenarios::generate::{generate, Family};
use scenarios::Scenario;

/// Distances agree within the projection's scale (≤ 0.1 % in a UTM zone's
/// middle) plus a little for the slight bend at a fix in the projected frame.
fn close(projected: f64, geodesic: f64) -> bool {
    (projected - geodesic).abs() <= 0.002 * geodesic + 0.2
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn generated_sectors_load_with_the_intersections_they_were_built_with(
        family in proptest::sample::select(Family::ALL.to_vec()),
        seed in any::<u64>(),
    ) {
        let g = generate(family, seed);
        prop_assert_eq!(&g, &generate(family, seed), "the same seed gives the same sector");
        let s = Scenario::from_toml(&g.text, "generated").map_err(|e| TestCaseError::fail(e.to_string()))?.summary();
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
