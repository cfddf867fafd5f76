//! Simulator cases small enough to solve by hand.

use airspace::units::nmi;
use airspace::{Arrival, Performance, Route, Sector, SimConfig, Simulator, SpeedAdvisory};
use approx::assert_relative_eq;
use glam::DVec2;
use std::sync::Arc;

const D: f64 = 3.0 * 1852.0;

fn sim(routes: &[(&str, &[(f64, f64)])]) -> Simulator {
    let routes = routes
        .iter()
        .map(|(id, pts)| Route::new(*id, pts.iter().map(|&(x, y)| DVec2::new(x, y)).collect()).unwrap())
        .collect();
    Simulator::new(Arc::new(Sector::from_planar(routes).unwrap()), SimConfig::default()).unwrap()
}

fn cross_sim() -> Simulator {
    sim(&[("ew", &[(-100_000.0, 0.0), (100_000.0, 0.0)]), ("sn", &[(0.0, -100_000.0), (0.0, 100_000.0)])])
}

#[test]
fn head_on_on_parallel_tracks() {
    // Eastbound at y = 0 and westbound at y = 1 nmi, both at 200 m/s, 60 km apart along x.
    let mut s = sim(&[("e", &[(0.0, 0.0), (200_000.0, 0.0)]), ("w", &[(200_000.0, 1852.0), (0.0, 1852.0)])]);
    let p = Performance::a320();
    let a = s.spawn(0, 70_000.0, 200.0, p).unwrap();
    let b = s.spawn(1, 70_000.0, 200.0, p).unwrap(); // at x = 130 km
                                                     // LOS once the along-x gap is below sqrt(D² − 1852²); closing at 400 m/s.
    let expected = (60_000.0 - (D * D - 1852.0f64.powi(2)).sqrt()) / 400.0;
    let mut loss = None;
    while loss.is_none() && s.time() < 600.0 {
        loss = s.step().losses.first().copied();
    }
    let loss = loss.expect("head-on must lose separation");
    assert_eq!(loss.pair, [a, b]);
    assert_relative_eq!(loss.time, expected, epsilon = 1e-6);
    assert!(s.aircraft().is_empty(), "both aircraft end at a loss of separation");
}

#[test]
fn ninety_degree_crossing() {
    // A 20 km before the crossing, B 22 km before it, both at 200 m/s.
    // |r|² = (u − 20000)² + (u − 22000)² with u = 200 t; LOS at the smaller root of |r|² = D².
    let mut s = cross_sim();
    let p = Performance::a320();
    s.spawn(0, 80_000.0, 200.0, p).unwrap();
    s.spawn(1, 78_000.0, 200.0, p).unwrap();
    let (qa, qb, qc) = (2.0, -84_000.0, 20_000.0f64.powi(2) + 22_000.0f64.powi(2) - D * D);
    let u = (-qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    let expected = u / 200.0;
    let mut loss = None;
    while loss.is_none() && s.time() < 600.0 {
        loss = s.step().losses.first().copied();
    }
    let loss = loss.unwrap();
    assert_relative_eq!(loss.time, expected, epsilon = 1e-6);
    // By hand: u = (84000 − √230953088)/4 = 17200.7 m, t = 86.0 s.
    assert_relative_eq!(loss.time, 86.0036, epsilon = 1e-4);
    // Still closing at the end of that step.
    assert_relative_eq!(loss.min_time, 96.0, epsilon = 1e-9);
}

#[test]
fn in_trail_overtaking_with_acceleration() {
    // Leader 8 km ahead holds the envelope minimum; follower at the minimum is told to accelerate.
    let mut s = sim(&[("r", &[(0.0, 0.0), (300_000.0, 0.0)])]);
    let p = Performance::a320();
    let (v, a) = (p.speed_min, p.acceleration);
    s.spawn(0, 10_000.0, v, p).unwrap();
    s.spawn(0, 18_000.0, v, p).unwrap();
    s.advise(0, SpeedAdvisory::Accelerate);
    // Gap closes by a·t²/2 while accelerating (full speed takes (vmax − vmin)/a ≈ 270 s).
    let expected = (2.0 * (8_000.0 - D) / a).sqrt();
    let mut loss = None;
    while loss.is_none() && s.time() < 600.0 {
        loss = s.step().losses.first().copied();
    }
    assert_relative_eq!(loss.unwrap().time, expected, epsilon = 1e-6);
}

#[test]
fn fast_crossing_inside_one_step_is_caught() {
    // Both at the envelope maximum on crossing routes, A a before and B b before the crossing:
    // |r|² = (vt − a)² + (vt − b)², least at vt = (a + b)/2 with miss distance |a − b|/√2.
    // Choose it 5400 m < D at t = 6 s; at t = 0 and t = 12 s they are 5812 m apart, so a
    // once-a-step check sees nothing.
    let mut s = cross_sim();
    let p = Performance::a320();
    let v = p.speed_max;
    let sum = 12.0 * v; // a + b, for the closest approach at t = 6 s
    let diff = 5_400.0 * 2f64.sqrt();
    let (a, b) = ((sum + diff) / 2.0, (sum - diff) / 2.0);
    s.spawn(0, 100_000.0 - a, v, p).unwrap();
    s.spawn(1, 100_000.0 - b, v, p).unwrap();
    let start = s.position(0).distance(s.position(1));
    assert!(start > D, "{start}");
    // Where they would be at the end of the step, sampled.
    let end_gap = DVec2::new(-a + 12.0 * v, 0.0).distance(DVec2::new(0.0, -b + 12.0 * v));
    assert!(end_gap > D, "{end_gap}");
    let loss = s.step().losses.first().copied().expect("the exact detector must see it");
    assert_relative_eq!(loss.min_distance, 5_400.0, epsilon = 1e-6);
    assert_relative_eq!(loss.min_time, 6.0, epsilon = 1e-9);
    assert!(loss.time > 0.0 && loss.time < 6.0);
}

#[test]
fn goal_is_reached_at_the_exact_time() {
    let mut s = sim(&[("r", &[(0.0, 0.0), (100_000.0, 0.0)])]);
    let p = Performance::a320();
    let id = s.spawn(0, 100_000.0 - nmi(5.0) - 1_000.0, 200.0, p).unwrap();
    let events = s.step().clone();
    assert_eq!(events.goals.len(), 1);
    assert_eq!(events.goals[0].id, id);
    assert_relative_eq!(events.goals[0].time, 5.0, epsilon = 1e-9);
    assert!(s.aircraft().is_empty());
}

#[test]
fn turn_at_a_waypoint_is_flown_exactly() {
    // 1000 m east then north; at 200 m/s the turn is passed at 5 s, 1400 m north after 12 s.
    let mut s = sim(&[("r", &[(0.0, 0.0), (1_000.0, 0.0), (1_000.0, 100_000.0)])]);
    s.spawn(0, 0.0, 200.0, Performance::a320()).unwrap();
    s.step();
    assert_relative_eq!(s.position(0).x, 1_000.0);
    assert_relative_eq!(s.position(0).y, 1_400.0, epsilon = 1e-9);
    assert_relative_eq!(s.heading(0), 0.0);
}

#[test]
fn a_loss_ends_an_aircraft_before_its_later_encounters() {
    // Three in trail, 6 km apart: the fast rear one catches the middle one within the step,
    // which ends both; the front one is never in conflict.
    let mut s = sim(&[("r", &[(0.0, 0.0), (300_000.0, 0.0)])]);
    let p = Performance::a320();
    s.spawn(0, 10_000.0, p.speed_max, p).unwrap(); // rear, fast
    s.spawn(0, 16_000.0, p.speed_min, p).unwrap(); // middle, slow: rear reaches it at ~3.3 s
    s.spawn(0, 22_000.0, p.speed_min, p).unwrap(); // front: never closer than 6 km to the middle
    let events = s.step().clone();
    assert_eq!(events.losses.len(), 1);
    assert_eq!(events.losses[0].pair[0].0, 0);
    assert_eq!(events.losses[0].pair[1].0, 1);
    assert_eq!(s.aircraft().len(), 1);
}

#[test]
fn speed_changes_at_the_acceleration_limit_and_stops_at_the_envelope() {
    let mut s = sim(&[("r", &[(0.0, 0.0), (900_000.0, 0.0)])]);
    let p = Performance::a320();
    s.spawn(0, 0.0, p.speed_initial, p).unwrap();
    s.advise(0, SpeedAdvisory::Decelerate);
    s.step();
    assert_relative_eq!(s.aircraft()[0].speed, p.speed_initial - 6.0, epsilon = 1e-9);
    assert_relative_eq!(s.aircraft()[0].acceleration(), -0.5);
    for _ in 0..40 {
        s.step();
    }
    assert_eq!(s.aircraft()[0].speed, p.speed_min);
    assert_eq!(s.aircraft()[0].acceleration(), 0.0);
    // Hold keeps the current speed.
    s.advise(0, SpeedAdvisory::Accelerate);
    s.step();
    s.advise(0, SpeedAdvisory::Hold);
    s.step();
    assert_relative_eq!(s.aircraft()[0].speed, p.speed_min + 6.0, epsilon = 1e-9);
}

#[test]
fn an_arrival_waits_until_its_entry_is_clear() {
    // Route b starts 2 km beside route a's entry region: an aircraft on a blocks b's entry.
    let mut s =
        sim(&[("a", &[(0.0, 0.0), (300_000.0, 0.0)]), ("b", &[(3_000.0, 2_000.0), (3_000.0, 300_000.0)])]);
    let p = Performance::a320();
    let arrivals = vec![
        Arrival { time: 0.0, route: 0, performance: p },
        Arrival { time: 0.0, route: 1, performance: p },
    ];
    let entered = s.reset(arrivals).unwrap().entered.clone();
    assert_eq!(entered.len(), 1, "b's entry is 3.6 km from a's aircraft");
    assert_eq!(s.pending().len(), 1);
    let mut waited = 0;
    while s.pending().len() == 1 {
        s.step();
        waited += 1;
    }
    let b = s.aircraft().iter().find(|a| a.route == 1).unwrap();
    assert!(b.entered > b.scheduled);
    assert_relative_eq!(b.entered, 12.0 * waited as f64);
    // It entered clear of the other aircraft.
    assert!(s.position(0).distance(s.position(1)) >= D);
}

#[test]
fn bad_placements_and_settings_are_refused() {
    let mut s = cross_sim();
    let p = Performance::a320();
    assert!(s.spawn(5, 0.0, 200.0, p).is_err());
    assert!(s.spawn(0, -1.0, 200.0, p).is_err());
    assert!(s.spawn(0, 0.0, 500.0, p).is_err());
    assert!(s.spawn(0, f64::NAN, 200.0, p).is_err());
    let bad = SimConfig { decision_step: 0.0, ..SimConfig::default() };
    assert!(Simulator::new(s.sector_arc().clone(), bad).is_err());
    assert!(s.reset(vec![Arrival { time: 0.0, route: 9, performance: p }]).is_err());
}

/// A 90° crossing flown at equal speeds with a 3.5 nmi passage gap: the pair
/// come within 3.5/√2 = 2.47 nmi, after the first has passed the crossing.
fn passage(detection: airspace::LosDetection) -> Vec<airspace::LossOfSeparation> {
    let mut s = cross_sim();
    let config = SimConfig { los_detection: detection, ..SimConfig::default() };
    s = Simulator::new(s.sector_arc().clone(), config).unwrap();
    let p = Performance::a320();
    s.spawn(0, 80_000.0, 200.0, p).unwrap();
    s.spawn(1, 80_000.0 - nmi(3.5), 200.0, p).unwrap();
    let mut losses = Vec::new();
    while s.time() < 600.0 && !s.aircraft().is_empty() {
        losses.extend(s.step().losses.iter().copied());
    }
    losses
}

#[test]
fn exact_detection_counts_a_passage_the_papers_check_misses() {
    let exact = passage(airspace::LosDetection::Exact);
    assert_eq!(exact.len(), 1, "exact detection: the pair dip to 2.47 nmi");
    // |r|² = (a − u)² + (b − u)², a = 20 km, b = a + 3.5 nmi, u = 200 t:
    // separation is first lost at the smaller root of |r|² = D².
    let (a, b) = (20_000.0, 20_000.0 + nmi(3.5));
    let (qa, qb, qc) = (2.0, -2.0 * (a + b), a * a + b * b - D * D);
    let u = (-qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    assert_relative_eq!(exact[0].time, u / 200.0, epsilon = 1e-6);
    assert!(u > a, "the first aircraft has passed the crossing when separation is lost");
    assert!(exact[0].min_distance < D && exact[0].min_distance >= nmi(3.5) / 2f64.sqrt());
    // Under the paper's check the pair are intruders only while both are
    // before the crossing, and then at least 3.5 nmi apart.
    assert!(passage(airspace::LosDetection::IntrudersAtSteps).is_empty());
}

#[test]
fn papers_check_counts_intruders_at_decision_instants() {
    // In trail on one route, the follower 1 nmi faster closing from 4 nmi:
    // both rules count the loss; the paper's at a decision instant.
    let mut s = cross_sim();
    let config =
        SimConfig { los_detection: airspace::LosDetection::IntrudersAtSteps, ..SimConfig::default() };
    s = Simulator::new(s.sector_arc().clone(), config).unwrap();
    let p = Performance::a320();
    s.spawn(0, 50_000.0 + nmi(4.0), 150.0, p).unwrap();
    s.spawn(0, 50_000.0, 200.0, p).unwrap();
    let mut loss = None;
    while loss.is_none() && s.time() < 600.0 {
        loss = s.step().losses.first().copied();
    }
    let loss = loss.expect("a closing pair in trail loses separation");
    // Separation is lost at (4 − 3) nmi / 50 m/s = 37.04 s: counted at the 48 s instant.
    assert_relative_eq!(loss.time, 48.0, epsilon = 1e-9);
    assert_relative_eq!(loss.min_distance, nmi(4.0) - 48.0 * 50.0, epsilon = 1e-6);
}

/// Three aircraft in trail 2 nmi apart (the two outer pairs 2 nmi, the end
/// pair 4 nmi): a three-way loss at one instant ends all three aircraft,
/// under exact detection (at the first instant, 0) and under the paper's
/// check (at the step's end), in two pairs.
#[test]
fn a_three_way_loss_at_one_instant_ends_all_three() {
    for detection in [airspace::LosDetection::Exact, airspace::LosDetection::IntrudersAtSteps] {
        let config = SimConfig { los_detection: detection, ..SimConfig::default() };
        let mut s = Simulator::new(cross_sim().sector_arc().clone(), config).unwrap();
        let p = Performance::a320();
        for k in 0..3 {
            s.spawn(0, 50_000.0 + nmi(2.0) * k as f64, 200.0, p).unwrap();
        }
        let events = s.step();
        assert_eq!(events.losses.len(), 2, "{detection:?}: {:?}", events.losses);
        assert_eq!(events.aircraft_lost(), 3, "{detection:?}");
        assert!(s.aircraft().is_empty(), "{detection:?}");
    }
}
