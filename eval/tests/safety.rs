//! Conflicts, flight hours and safety rates against hand-computed cases.

use agents::{AircraftState, HoldPolicy, Outcome, Policy};
use airspace::units::nmi;
use airspace::{AircraftId, SpeedAdvisory};
use eval::safety::{domino_effect, Safety};
use eval::{evaluate, in_conflict, CONFLICT_LOOK_AHEAD_S, TEST_SEED_BASE};
use std::f64::consts::FRAC_PI_2;

fn aircraft(x: f64, y: f64, heading: f64, speed: f64) -> AircraftState {
    AircraftState {
        id: AircraftId(0),
        route: 0,
        model: 0,
        x,
        y,
        along: 0.0,
        speed,
        acceleration: 0.0,
        heading,
        advisory: SpeedAdvisory::Hold,
        reward: 0.0,
        outcome: Outcome::Flying,
        overridden: false,
    }
}

#[test]
fn conflicts_are_predicted_on_straight_lines_within_the_look_ahead() {
    let (sep, t) = (nmi(3.0), CONFLICT_LOOK_AHEAD_S);
    let east = aircraft(0.0, 0.0, FRAC_PI_2, 200.0);
    // Head-on 20 nmi apart, closing at 400 m/s: they meet after 92.6 s.
    assert!(in_conflict(&east, &aircraft(nmi(20.0), 0.0, 3.0 * FRAC_PI_2, 200.0), sep, t));
    // The same 200 nmi apart: 926 s away; at 300 s still 135 nmi apart.
    assert!(!in_conflict(&east, &aircraft(nmi(200.0), 0.0, 3.0 * FRAC_PI_2, 200.0), sep, t));
    // In trail 5 nmi apart at one speed: never closer than 5 nmi.
    assert!(!in_conflict(&east, &aircraft(nmi(5.0), 0.0, FRAC_PI_2, 200.0), sep, t));
    // Catching up 5 nmi behind at 20 m/s more: 463 s to close, beyond 300 s;
    // at 300 s the gap is 9,260 − 6,000 = 3,260 m < 3 nmi (5,556 m): a conflict.
    assert!(in_conflict(&aircraft(-nmi(5.0), 0.0, FRAC_PI_2, 220.0), &east, sep, t));
    // Crossing at 90°, both 10 nmi from the crossing point at 200 m/s: they meet there.
    let north = aircraft(nmi(10.0), -nmi(10.0), 0.0, 200.0);
    assert!(in_conflict(&aircraft(0.0, 0.0, FRAC_PI_2, 200.0), &north, sep, t));
    // Already within separation: a conflict now.
    assert!(in_conflict(&east, &aircraft(nmi(1.0), nmi(1.0), 0.0, 200.0), sep, t));
}

#[test]
fn flight_hours_rates_and_the_domino_effect_add_up() {
    let s = scenarios::Scenario::builtin("a").unwrap();
    let e = evaluate(
        &s,
        &agents::EnvConfig::default(),
        &|_| Box::new(HoldPolicy) as Box<dyn Policy>,
        4,
        TEST_SEED_BASE,
    );
    let safety = Safety::of(&e.episodes);
    // Case A's routes are about 200 nmi at 251 kt CAS (about 370 kt true at
    // FL250): some 30 min an aircraft, 50 aircraft an episode, less those lost early.
    let per_episode = safety.flight_hours / 4.0;
    assert!((15.0..30.0).contains(&per_episode), "{per_episode} flight hours an episode");
    assert_eq!(safety.los.events, e.los_events as u64);
    assert_eq!(safety.aircraft_lost.events, e.aircraft_lost as u64);
    approx::assert_relative_eq!(safety.los.per_flight_hour, e.los_events as f64 / safety.flight_hours);
    assert!(safety.los.upper_bound > safety.los.per_flight_hour);
    // Hold on case A: straight routes entered far from their one crossing,
    // constant speeds, so every loss was predicted as a conflict first.
    assert!(safety.conflicts.events >= safety.los.events, "{safety:?}");
    let lost = safety.conflicts_lost.unwrap();
    assert_eq!(
        (lost.events, lost.trials, safety.unpredicted_los),
        (safety.los.events, safety.conflicts.events, Some(0))
    );
    assert_eq!(domino_effect(30, 20), Some(0.5));
    assert_eq!(domino_effect(3, 0), None);
}

/// By hand: two steps of 12 s. At the first, aircraft 0 and 1 fly head-on
/// 20 nmi apart at 200 m/s each (closing at 400 m/s: within 3 nmi after
/// 125 s, inside the 300 s look-ahead: a conflict); 2 and 3 are 100 nmi
/// apart on parallel tracks (no conflict). Inside the second step both
/// pairs lose separation: one loss was predicted, the other was not.
#[test]
fn a_loss_counts_as_predicted_only_when_its_pair_was_a_conflict_before() {
    let scenario = scenarios::Scenario::builtin("a").unwrap();
    let with_id = |id: u32, a: AircraftState| AircraftState { id: AircraftId(id), ..a };
    let first = vec![
        with_id(0, aircraft(0.0, 0.0, FRAC_PI_2, 200.0)),
        with_id(1, aircraft(nmi(20.0), 0.0, 3.0 * FRAC_PI_2, 200.0)),
        with_id(2, aircraft(0.0, nmi(50.0), 0.0, 200.0)),
        with_id(3, aircraft(nmi(100.0), nmi(50.0), 0.0, 200.0)),
    ];
    let loss = |a: u32, b: u32| airspace::LossOfSeparation {
        pair: [AircraftId(a), AircraftId(b)],
        time: 20.0,
        min_distance: nmi(2.0),
        min_time: 20.0,
    };
    let step = |time: f64, aircraft: Vec<AircraftState>, losses| agents::StepRecord {
        time,
        aircraft,
        losses,
        goals: Vec::new(),
    };
    let record = agents::EpisodeRecord {
        scenario: "A".into(),
        seed: 1,
        decision_step: 12.0,
        policies: vec!["hold".into()],
        aircraft: 4,
        flights: Vec::new(),
        steps: vec![step(0.0, first.clone(), Vec::new()), step(12.0, first, vec![loss(0, 1), loss(2, 3)])],
    };
    let m = eval::measure(&record, &scenario);
    assert_eq!((m.los_events, m.conflicts, m.conflicts_lost), (2, 1, Some(1)));
    let safety = Safety::of(&[m]);
    let lost = safety.conflicts_lost.unwrap();
    assert_eq!((lost.events, lost.trials, safety.unpredicted_los), (1, 1, Some(1)));
    approx::assert_relative_eq!(lost.share, 1.0);
    // A record from before the count: no share, rather than a wrong one.
    let old = eval::EpisodeMetrics { conflicts_lost: None, ..m };
    assert_eq!((Safety::of(&[m, old]).conflicts_lost, Safety::of(&[old]).unpredicted_los), (None, None));
}

#[test]
fn the_share_bound_is_clopper_pearsons() {
    use eval::safety::share_upper_bound;
    // By bisection on the binomial distribution, by hand (P(X <= k) = 0.05).
    for (k, n, bound) in [(1, 10, 0.394163), (2, 100, 0.061619), (0, 30, 0.095034)] {
        approx::assert_relative_eq!(share_upper_bound(k, n, 0.95), bound, max_relative = 1e-4);
    }
    assert_eq!(share_upper_bound(3, 3, 0.95), 1.0);
    assert_eq!(share_upper_bound(0, 0, 0.95), 1.0);
}
