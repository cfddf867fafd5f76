//! Loading, validation, drawing and export of sectors.
// Hand-built features and small test sizes: narrowing casts here are exact or intended.
#![allow(clippy::cast_possible_truncation)]

use approx::assert_relative_eq;
use proptest::prelude::*;
use scenarios::{bluesky_scenario, draw_svg, EntryTimes, Scenario, ScenarioError};

const VALID: &str = include_str!("../data/a.toml");

#[test]
fn shipped_cases_load_with_the_papers_counts() {
    for (name, routes, intersections) in [("a", 2, 1), ("b", 3, 2), ("c", 3, 3), ("d", 7, 8)] {
        let s = Scenario::builtin(name).unwrap();
        assert_eq!(s.sector.routes().len(), routes, "{name}");
        assert_eq!(s.sector.intersections().len(), intersections, "{name}");
    }
    let d = Scenario::builtin("D").unwrap().summary();
    assert_eq!((d.crossings, d.merges), (6, 2));
    assert!(d.expected_peak_airborne > 42.0, "D must be dense: {}", d.expected_peak_airborne);
}

#[test]
fn case_a_routes_are_225_nmi() {
    let s = Scenario::builtin("case-a").unwrap().summary();
    for r in &s.route_details {
        assert_relative_eq!(r.length_nmi, 225.0, epsilon = 1.0);
        assert_relative_eq!(r.length_nmi, r.great_circle_nmi, max_relative = 4e-4);
    }
}

#[test]
fn defaults_fill_omitted_fields() {
    let text = "name = \"t\"\n[[routes]]\nid = \"x\"\nwaypoints = [{ lat = 41.0, lon = -95.0 }, { lat = 41.0, lon = -92.0 }]\n";
    let s = Scenario::from_toml(text, "t.toml").unwrap();
    let a = Scenario::builtin("a").unwrap();
    assert_eq!(s.traffic, a.traffic);
    assert_eq!(s.sim, a.sim);
    assert_eq!(s.aircraft_type, a.aircraft_type);
}

/// Loads `text` expecting failure; returns the rendered message.
fn error(text: &str) -> String {
    match Scenario::from_toml(text, "bad.toml") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e @ ScenarioError::Invalid { .. }) => e.to_string(),
        Err(e) => panic!("unexpected error kind: {e}"),
    }
}

fn with_routes(routes: &str) -> String {
    format!("name = \"t\"\n{routes}")
}

const R1: &str =
    "[[routes]]\nid = \"1\"\nwaypoints = [{ lat = 41.0, lon = -95.0 }, { lat = 41.5, lon = -90.0 }]\n";

#[test]
fn too_few_waypoints() {
    let m = error(&with_routes("[[routes]]\nid = \"1\"\nwaypoints = [{ lat = 41.0, lon = -95.0 }]\n"));
    assert!(m.contains("`routes[0].waypoints`") && m.contains("at least 2"), "{m}");
    assert!(m.contains("bad.toml"), "{m}");
}

#[test]
fn duplicate_ids() {
    let second =
        "[[routes]]\nid = \"1\"\nwaypoints = [{ lat = 42.0, lon = -95.0 }, { lat = 42.5, lon = -90.0 }]\n";
    let m = error(&with_routes(&format!("{R1}{second}")));
    assert!(m.contains("`routes[1].id`") && m.contains("already used"), "{m}");
    // Line of the second route table.
    assert!(m.contains("bad.toml: invalid sector file:\n  5:"), "{m}");
}

#[test]
fn zero_length_segment() {
    let m = error(&with_routes(
        "[[routes]]\nid = \"1\"\nwaypoints = [{ lat = 41.0, lon = -95.0 }, { lat = 41.0, lon = -95.0 }, { lat = 41.0, lon = -92.0 }]\n",
    ));
    assert!(m.contains("`routes[0].waypoints[1]`") && m.contains("zero length"), "{m}");
}

#[test]
fn latitude_and_longitude_out_of_range() {
    let m = error(&with_routes(
        "[[routes]]\nid = \"1\"\nwaypoints = [{ lat = 91.0, lon = -95.0 }, { lat = 41.0, lon = -195.0 }]\n",
    ));
    assert!(m.contains("`routes[0].waypoints[0].lat`"), "{m}");
    assert!(m.contains("`routes[0].waypoints[1].lon`"), "{m}");
    // Line 4, column of the waypoint table.
    assert!(m.contains("4:14:"), "{m}");
}

#[test]
fn nan_coordinate() {
    let m = error(&with_routes(
        "[[routes]]\nid = \"1\"\nwaypoints = [{ lat = nan, lon = -95.0 }, { lat = 41.0, lon = -92.0 }]\n",
    ));
    assert!(m.contains("`routes[0].waypoints[0].lat`") && m.contains("NaN"), "{m}");
}

#[test]
fn empty_and_inverted_windows() {
    let m = error(&format!("name = \"t\"\n[traffic]\ninterarrival_minutes = [6.0, 3.0]\n{R1}"));
    assert!(m.contains("`traffic.interarrival_minutes`") && m.contains("inverted"), "{m}");
    let m = error(&format!("name = \"t\"\n[traffic]\ninterarrival_minutes = [0.0, 0.0]\n{R1}"));
    assert!(m.contains("`traffic.interarrival_minutes`") && m.contains("empty"), "{m}");
    let m = error(&format!("name = \"t\"\n[traffic]\ninterarrival_minutes = [3.0]\n{R1}"));
    assert!(m.contains("`traffic.interarrival_minutes`"), "{m}");
}

#[test]
fn zero_aircraft() {
    let m = error(&format!("name = \"t\"\n[traffic]\naircraft = 0\n{R1}"));
    assert!(m.contains("`traffic.aircraft`") && m.contains("must be 1 to"), "{m}");
}

#[test]
fn entries_closer_than_separation() {
    let second =
        "[[routes]]\nid = \"2\"\nwaypoints = [{ lat = 41.02, lon = -95.0 }, { lat = 43.0, lon = -92.0 }]\n";
    let m = error(&with_routes(&format!("{R1}{second}")));
    assert!(m.contains("`routes[1].waypoints[0]`") && m.contains("separation"), "{m}");
}

#[test]
fn no_routes_unknown_fields_and_syntax() {
    let m = error("name = \"t\"\nroutes = []\n");
    assert!(m.contains("`routes`"), "{m}");
    let m = error(&format!("name = \"t\"\nspeed = 3\n{R1}"));
    assert!(m.contains("`speed`") && m.contains("unknown field"), "{m}");
    let m = error(&format!("name = \"t\"\n[traffic]\naircarft = 50\n{R1}"));
    assert!(m.contains("`aircarft`"), "{m}");
    let m = error("name = \"t\"\n[[routes]\n");
    assert!(m.contains("2:"), "syntax errors carry their line: {m}");
    let m = error(R1);
    assert!(m.contains("`name`") && m.contains("missing"), "{m}");
}

#[test]
fn bad_settings_and_aircraft() {
    let m = error(&format!("name = \"t\"\n[simulation]\nseparation_nmi = -3.0\n{R1}"));
    assert!(m.contains("`simulation.separation_nmi`"), "{m}");
    let m = error(&format!("name = \"t\"\n[aircraft_type]\ncas_min_kt = 400.0\n{R1}"));
    assert!(m.contains("`aircraft_type.cas_min_kt`"), "{m}");
    let m = error(&format!("name = \"t\"\n[aircraft_type]\nacceleration = 0.0\n{R1}"));
    assert!(m.contains("`aircraft_type.acceleration`"), "{m}");
}

#[test]
fn every_problem_is_reported_at_once() {
    let m = error(
        "name = \"t\"\n[traffic]\naircraft = 0\n[[routes]]\nid = \"1\"\nwaypoints = [{ lat = 99.0, lon = 0.0 }]\n",
    );
    assert!(
        m.contains("traffic.aircraft") && m.contains("waypoints[0].lat") && m.contains("at least 2"),
        "{m}"
    );
}

#[test]
fn unknown_name_and_missing_file() {
    assert!(matches!(Scenario::load("no-such-sector"), Err(ScenarioError::Unknown(_))));
    let m = Scenario::from_path(std::path::Path::new("/nonexistent/x.toml")).unwrap_err().to_string();
    assert!(m.contains("/nonexistent/x.toml"), "{m}");
}

#[test]
fn svg_has_one_path_per_route_and_every_intersection() {
    for name in ["a", "b", "c", "d"] {
        let s = Scenario::builtin(name).unwrap();
        let svg = draw_svg(&s);
        assert!(svg.starts_with("<svg"), "{name}");
        assert_eq!(svg.matches("class=\"route\"").count(), s.sector.routes().len(), "{name}");
        assert_eq!(svg.matches("<path").count(), s.sector.routes().len(), "{name}: only routes are paths");
        assert_eq!(svg.matches("class=\"arrow\"").count(), s.sector.routes().len(), "{name}");
        assert_eq!(svg.matches("class=\"intersection").count(), s.sector.intersections().len(), "{name}");
        assert_eq!(svg.matches("class=\"route-label\"").count(), s.sector.routes().len(), "{name}");
        assert!(svg.contains("id=\"scale-bar\"") && svg.contains(" nmi\n</text>"), "{name}");
    }
}

#[test]
fn bluesky_export_has_one_cre_per_aircraft_in_time_order() {
    let s = Scenario::builtin("c").unwrap();
    let scn = bluesky_scenario(&s, 42, EntryTimes::Flown);
    let cre: Vec<&str> = scn.lines().filter(|l| l.contains(">CRE ")).collect();
    assert_eq!(cre.len(), 50);
    let times: Vec<&str> =
        scn.lines().filter(|l| !l.starts_with('#')).map(|l| l.split('>').next().unwrap()).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "timestamps must not go back");
    assert_eq!(scn.lines().filter(|l| l.contains(">ADDWPT ")).count(), 50);
    // The same seed is the same traffic as the simulator's.
    let arrivals = s.arrivals(42);
    assert!(cre[0].starts_with("00:00:00.00>CRE AC000,A320,"));
    assert_eq!(
        cre.iter().filter(|l| l.contains(",40.514400,-95.024600,")).count(),
        arrivals.iter().filter(|a| a.route == 0).count()
    );
    assert_ne!(scn, bluesky_scenario(&s, 43, EntryTimes::Flown));

    // Flown entry times are the first decision step at or after the schedule (or later, held).
    let scheduled = bluesky_scenario(&s, 42, EntryTimes::Scheduled);
    let seconds = |scn: &str| -> Vec<f64> {
        scn.lines()
            .filter(|l| l.contains(">CRE "))
            .map(|l| {
                let t: Vec<f64> =
                    l.split('>').next().unwrap().split(':').map(|x| x.parse().unwrap()).collect();
                t[0] * 3600.0 + t[1] * 60.0 + t[2]
            })
            .collect()
    };
    let (flown, drawn) = (seconds(&scn), seconds(&scheduled));
    let step = s.sim.decision_step;
    for (f, d) in flown.iter().zip(&drawn) {
        assert!(
            *f >= *d - 0.01 && (f / step - (f / step).round()).abs() < 1e-6,
            "flown {f} s, scheduled {d} s"
        );
    }
    assert!(flown.iter().zip(&drawn).any(|(f, d)| f - d > 0.5), "some arrivals wait for the next step");
}

/// Mutations of a valid file: a byte range replaced by arbitrary text.
fn mutated() -> impl Strategy<Value = String> {
    (0..VALID.len(), 0..40usize, ".{0,12}").prop_map(|(at, len, with)| {
        let mut bytes = VALID.as_bytes().to_vec();
        let end = (at + len).min(bytes.len());
        bytes.splice(at..end, with.bytes());
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = Scenario::from_toml(&text, "fuzz.toml");
    }

    #[test]
    fn mutated_files_never_panic(text in mutated()) {
        if let Err(e) = Scenario::from_toml(&text, "fuzz.toml") {
            prop_assert!(!e.to_string().is_empty());
        }
    }

    #[test]
    fn numbers_anywhere_never_panic(v in prop::num::f64::ANY, which in 0..6usize) {
        let fields = ["lat = 41.0144", "lon = -95.0246", "aircraft = 50", "separation_nmi = 3.0", "cas_min_kt = 156.0", "decision_step_s = 12.0"];
        let key = fields[which].split(" = ").next().unwrap();
        let value = if key == "aircraft" { format!("{}", v as i64) } else if v.is_nan() { "nan".into() } else if v.is_infinite() { if v > 0.0 { "inf".into() } else { "-inf".into() } } else { format!("{v:?}") };
        let text = VALID.replacen(fields[which], &format!("{key} = {value}"), 1);
        let _ = Scenario::from_toml(&text, "fuzz.toml");
    }
}

/// The reliability probe's reproducers (shared/reliability): each is refused
/// with the field named, where it used to panic, abort or take seconds.
#[test]
fn sizes_and_overflows_are_refused_with_the_field_named() {
    let route =
        "[[routes]]\nid = \"1\"\nwaypoints = [{ lat = 41.0, lon = -95.0 }, { lat = 41.5, lon = -90.0 }]\n";
    for (head, field) in [
        ("[traffic]\ninterarrival_minutes = [3.0, 1e307]\n", "traffic.interarrival_minutes"),
        ("[traffic]\ninterarrival_minutes = [1e307, 1e307]\n", "traffic.interarrival_minutes"),
        ("[traffic]\naircraft = 9223372036854775807\n", "traffic.aircraft"),
        ("[traffic]\naircraft = 1000000000\n", "traffic.aircraft"),
        ("[traffic]\naircraft = 10001\n", "traffic.aircraft"),
        ("[simulation]\nseparation_nmi = 1e306\n", "simulation"),
        ("[simulation]\ngoal_nmi = 1e307\n", "simulation"),
    ] {
        let e = error(&format!("name = \"X\"\n{head}{route}"));
        assert!(e.contains(field), "{head}: {e}");
    }
    let zigzag: Vec<String> = (0..65)
        .map(|i| format!("{{ lat = {}, lon = {} }}", 41.0 + 0.01 * (i % 2) as f64, -95.0 + 0.05 * i as f64))
        .collect();
    let e = error(&with_routes(&format!("[[routes]]\nid = \"z\"\nwaypoints = [{}]\n", zigzag.join(", "))));
    assert!(e.contains("routes[0].waypoints") && e.contains("at most 64"), "{e}");
    let many: String = (0..101).map(|i| format!("[[routes]]\nid = \"r{i}\"\nwaypoints = [{{ lat = 41.0, lon = -95.0 }}, {{ lat = 41.5, lon = -90.0 }}]\n")).collect();
    assert!(error(&with_routes(&many)).contains("at most 100 routes"));
    // The largest accepted traffic loads.
    let ok = format!("name = \"X\"\n[traffic]\naircraft = 10000\n{route}");
    assert_eq!(Scenario::from_toml(&ok, "ok.toml").unwrap().traffic.aircraft, 10_000);
}

#[test]
fn a_sector_too_wide_for_its_projection_or_an_unknown_projection_is_refused() {
    let wide = "[[routes]]\nid = \"wide\"\nwaypoints = [{ lat = 41.0, lon = -100.0 }, { lat = 41.0, lon = -80.0 }]\n";
    for projection in ["", "projection = \"centred\"\n"] {
        let m = error(&with_routes(&format!("{projection}{R1}{wide}")));
        assert!(m.contains("`routes[1].waypoints`") && m.contains("route `wide` projects to"), "{m}");
    }
    let m = error(&with_routes(&format!("projection = \"lambert\"\n{R1}")));
    assert!(m.contains("`projection`") && m.contains("expected utm-zone or centred"), "{m}");
}

#[test]
fn a_sector_across_the_antimeridian_keeps_its_geodesic_lengths() {
    let text = "name = \"t\"\n[[routes]]\nid = \"1\"\nwaypoints = [{ lat = 52.0, lon = 179.2 }, { lat = 52.4, lon = -179.0 }]\n\
                [[routes]]\nid = \"2\"\nwaypoints = [{ lat = 51.6, lon = 179.9 }, { lat = 52.8, lon = -179.6 }]\n";
    let s = Scenario::from_toml(text, "t.toml").unwrap().summary();
    assert_eq!(s.crossings, 1);
    for r in &s.route_details {
        assert!((r.length_nmi / r.great_circle_nmi - 1.0).abs() < 1e-3, "{r:?}");
        assert!(r.length_nmi < 100.0, "{r:?}");
    }
}

#[test]
fn a_route_that_doubles_back_on_itself_is_refused_naming_it() {
    // Out about 92 nmi east along 41° N, 0.0001° (11 m) north, and back.
    let back =
        "[[routes]]\nid = \"back\"\nwaypoints = [{ lat = 41.0, lon = -95.0 }, { lat = 41.0, lon = -93.0 }, \
                { lat = 41.0001, lon = -93.0 }, { lat = 41.0001, lon = -95.0 }]\n";
    let other =
        "[[routes]]\nid = \"2\"\nwaypoints = [{ lat = 42.0, lon = -95.0 }, { lat = 42.5, lon = -90.0 }]\n";
    let m = error(&with_routes(&format!("{other}{back}")));
    assert!(
        m.contains("`routes[1].waypoints`") && m.contains("route `back` comes within 0.01 nmi of itself"),
        "{m}"
    );
    // A right-angle turn is not a doubling back.
    let corner = "[[routes]]\nid = \"corner\"\nwaypoints = [{ lat = 41.0, lon = -95.0 }, { lat = 41.0, lon = -93.0 }, \
                  { lat = 40.0, lon = -93.0 }]\n";
    assert!(Scenario::from_toml(&with_routes(&format!("{other}{corner}")), "ok.toml").is_ok());
}
