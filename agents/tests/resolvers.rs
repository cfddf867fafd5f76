//! The speed-only MVP resolver, the rule and the shield on hand-built encounters.
// Hand-built features and small test sizes: narrowing casts here are exact or intended.
#![allow(clippy::cast_possible_truncation)]

use agents::{
    HoldPolicy, ModelBatch, MvpPolicy, Normalisation, Policy, Resolver, RulePolicy, Sequencing, Shield,
    Substitution, INTRUDER_FEATURES,
};
use airspace::{Performance, SpeedAdvisory};
use glam::DVec2;
use std::f64::consts::{FRAC_PI_2, TAU};

fn norm() -> Normalisation {
    Normalisation {
        centre: DVec2::ZERO,
        half_size: 100_000.0,
        max_route_length: 200_000.0,
        performance: Performance::a320(),
        intruder_radius: 92_600.0,
        separation: 5_556.0,
        models: 1,
    }
}

/// The kinematic features of an aircraft at `p` (m), `heading` (rad), `speed` (m/s).
fn row(n: &Normalisation, p: DVec2, heading: f64, speed: f64) -> [f32; 6] {
    let perf = n.performance;
    [
        (p.x / n.half_size) as f32,
        (p.y / n.half_size) as f32,
        0.5,
        ((speed - perf.speed_min) / (perf.speed_max - perf.speed_min)) as f32,
        0.0,
        (heading / TAU) as f32,
    ]
}

/// One agent with one intruder.
fn encounter(own: [f32; 6], intruder: [f32; 6], n: &Normalisation) -> ModelBatch {
    let mut b = ModelBatch::default();
    b.agents.push(airspace::AircraftId(0));
    b.sim_index.push(0);
    let own_row: Vec<f32> = own.iter().copied().chain([0.06, 0.0]).collect();
    let d = (DVec2::new(intruder[0] as f64, intruder[1] as f64) - DVec2::new(own[0] as f64, own[1] as f64))
        * n.half_size;
    let mut r = intruder.to_vec();
    r.extend_from_slice(&[0.0, (d.length() / n.intruder_radius) as f32, 0.1, 0.1]);
    assert_eq!(r.len(), INTRUDER_FEATURES);
    b.rows.push(&own_row, &r);
    b.intruder_ids.push(airspace::AircraftId(1));
    b.intruder_sim_index.push(1);
    b
}

fn advise(b: &ModelBatch, n: &Normalisation, v: f64) -> SpeedAdvisory {
    let mut actions = [SpeedAdvisory::Hold];
    let mut rng = rand::rngs::mock::StepRng::new(0, 1);
    MvpPolicy::new(v).act(b, n, &mut rng, &mut actions, None);
    actions[0]
}

#[test]
fn at_a_90_degree_crossing_the_later_aircraft_slows_and_the_earlier_speeds_up() {
    let n = norm();
    let v = n.performance.speed_initial;
    // North-bound 20 km before the crossing, east-bound 19 km before it: 500 m apart at CPA.
    let north = row(&n, DVec2::new(0.0, -20_000.0), 0.0, v);
    let east = row(&n, DVec2::new(-19_000.0, 0.0), FRAC_PI_2, v);
    let later = MvpPolicy::new(v).speed_change(&encounter(north, east, &n), &n, 0).unwrap();
    // By hand: t = 39,000 / (2v), miss (500, 500), Δv·ĥ = −(R − 707.1) / t · 0.7071, R = 1.05 · 5,556.
    let t = 39_000.0 / (2.0 * v);
    let want = -(1.05 * 5_556.0 - 500.0 * 2f64.sqrt()) / t * 0.5f64.sqrt();
    approx::assert_relative_eq!(later, want, max_relative = 1e-4);
    assert_eq!(advise(&encounter(north, east, &n), &n, v), SpeedAdvisory::Decelerate);
    assert_eq!(advise(&encounter(east, north, &n), &n, v), SpeedAdvisory::Accelerate);
}

#[test]
fn in_trail_the_faster_follower_slows() {
    let n = norm();
    let (slow, fast) = (n.performance.speed_min + 5.0, n.performance.speed_max - 5.0);
    let leader = row(&n, DVec2::new(0.0, 10_000.0), 0.0, slow);
    let follower = row(&n, DVec2::new(0.0, 0.0), 0.0, fast);
    assert_eq!(advise(&encounter(follower, leader, &n), &n, fast), SpeedAdvisory::Decelerate);
    assert_eq!(advise(&encounter(leader, follower, &n), &n, slow), SpeedAdvisory::Accelerate);
}

#[test]
fn with_no_conflict_it_returns_to_its_nominal_speed() {
    let n = norm();
    let v = n.performance.speed_initial;
    // Diverging: the intruder is behind and flies away from the ownship's path.
    let own = row(&n, DVec2::new(0.0, 0.0), 0.0, v);
    let away = row(&n, DVec2::new(-30_000.0, -30_000.0), 1.5 * FRAC_PI_2 * 2.0, v);
    assert_eq!(MvpPolicy::new(v).speed_change(&encounter(own, away, &n), &n, 0), None);
    assert_eq!(advise(&encounter(own, away, &n), &n, v), SpeedAdvisory::Hold);
    assert_eq!(advise(&encounter(own, away, &n), &n, v + 20.0), SpeedAdvisory::Accelerate);
}

/// The rule's advisory for an ownship north-bound at the nominal speed,
/// `own_m` m from the meeting point of each intruder, the intruders
/// east-bound at the same speed, each `(own_m, intruder_m)` from it.
fn rule_at_crossings(rule: RulePolicy, meetings: &[(f64, f64)]) -> SpeedAdvisory {
    let n = norm();
    let v = n.performance.speed_initial;
    let mut b = ModelBatch::default();
    b.agents.push(airspace::AircraftId(0));
    b.sim_index.push(0);
    let own: Vec<f32> = row(&n, DVec2::new(0.0, -20_000.0), 0.0, v).into_iter().chain([0.06, 0.0]).collect();
    let mut intruders = Vec::new();
    for (i, &(own_m, intruder_m)) in meetings.iter().enumerate() {
        intruders.extend(row(&n, DVec2::new(-intruder_m, -20_000.0 + own_m), FRAC_PI_2, v));
        let to_meeting = |m: f64| (m / n.max_route_length) as f32;
        intruders.extend([0.0, 0.3, to_meeting(own_m), to_meeting(intruder_m)]);
        b.intruder_ids.push(airspace::AircraftId(i as u32 + 1));
        b.intruder_sim_index.push(i as u32 + 1);
    }
    b.rows.push(&own, &intruders);
    rule.decide(&b, &n, 0)
}

#[test]
fn at_a_90_degree_crossing_the_rule_slows_the_later_and_shared_speeds_the_earlier() {
    let v = norm().performance.speed_initial;
    let (later_slows, shared) = (RulePolicy::new(v), RulePolicy::shared(v));
    assert_eq!(later_slows.sequencing, Sequencing::LaterSlows);
    // By hand: the pair needs a time gap of 1.3 · 5,556 / (v cos 45°), so
    // at one speed an along-track gap of 7,222.8 / 0.70711 = 10,214.6 m.
    for rule in [later_slows, shared] {
        // 20 km against 19 km: 1 km apart, short; the ownship is later.
        assert_eq!(rule_at_crossings(rule, &[(20_000.0, 19_000.0)]), SpeedAdvisory::Decelerate);
        // 10,000 m apart: short; 11,000 m: enough, so both hold.
        assert_eq!(rule_at_crossings(rule, &[(29_000.0, 19_000.0)]), SpeedAdvisory::Decelerate);
        assert_eq!(rule_at_crossings(rule, &[(30_000.0, 19_000.0)]), SpeedAdvisory::Hold);
        assert_eq!(rule_at_crossings(rule, &[(19_000.0, 30_000.0)]), SpeedAdvisory::Hold);
    }
    // The ownship is the earlier one, 10 km ahead: it keeps its speed, or
    // under shared sequencing speeds up.
    assert_eq!(rule_at_crossings(later_slows, &[(19_000.0, 29_000.0)]), SpeedAdvisory::Hold);
    assert_eq!(rule_at_crossings(shared, &[(19_000.0, 29_000.0)]), SpeedAdvisory::Accelerate);
    // Earlier of one short pair and later of another: slowing wins, in either order.
    for pairs in [[(19_000.0, 25_000.0), (30_000.0, 25_000.0)], [(30_000.0, 25_000.0), (19_000.0, 25_000.0)]]
    {
        assert_eq!(rule_at_crossings(shared, &pairs), SpeedAdvisory::Decelerate);
    }
    assert_eq!(Resolver::name(&shared), "rule-shared");
}

/// A 90° crossing at the nominal speed: the ownship north-bound `own_out`
/// m before the crossing, the intruder east-bound `intruder_out` m before it.
fn crossing(n: &Normalisation, own_out: f64, intruder_out: f64) -> ModelBatch {
    let v = n.performance.speed_initial;
    encounter(
        row(n, DVec2::new(0.0, -own_out), 0.0, v),
        row(n, DVec2::new(-intruder_out, 0.0), FRAC_PI_2, v),
        n,
    )
}

/// Hold under an MVP shield, one decision: (advisory flown, overrides).
fn shielded_hold(b: &ModelBatch, n: &Normalisation) -> (SpeedAdvisory, u64) {
    shielded_hold_by(b, n, Substitution::Always)
}

/// [`shielded_hold`] under substitution rule `rule`.
fn shielded_hold_by(b: &ModelBatch, n: &Normalisation, rule: Substitution) -> (SpeedAdvisory, u64) {
    let v = n.performance.speed_initial;
    let mut shield = Shield::new(Box::new(HoldPolicy), Box::new(MvpPolicy::new(v))).with_substitution(rule);
    let mut actions = [SpeedAdvisory::Hold];
    let mut rng = rand::rngs::mock::StepRng::new(0, 1);
    shield.act(b, n, &mut rng, &mut actions, None);
    let (decisions, overrides) = shield.take_shield_counts().unwrap();
    assert_eq!(decisions, 1);
    assert_eq!(shield.overrides().len() as u64, overrides);
    (actions[0], overrides)
}

#[test]
fn the_shield_overrides_exactly_when_a_loss_is_predicted_within_its_lookahead() {
    let n = norm();
    // A collision course under Hold: 500 m apart at the crossing, reached in 85 s (inside the 300 s lookahead).
    let near = crossing(&n, 20_000.0, 19_000.0);
    assert_eq!(shielded_hold(&near, &n), (SpeedAdvisory::Decelerate, 1));
    // The same geometry 80 km out: the crossing is 340 s away, beyond the lookahead.
    let far = crossing(&n, 80_000.0, 79_000.0);
    assert_eq!(shielded_hold(&far, &n), (SpeedAdvisory::Hold, 0));
    // A 10 km passage gap: no loss predicted, no override.
    let clear = crossing(&n, 20_000.0, 30_000.0);
    assert_eq!(shielded_hold(&clear, &n), (SpeedAdvisory::Hold, 0));
}

#[test]
fn the_substitution_rules_decide_on_the_two_predicted_losses() {
    use Substitution::*;
    // (rule, fallback's first predicted loss, substitutes?) for a proposal losing separation at 60 s.
    let cases = [
        (Always, Some(30.0), true),
        (Always, None, true),
        (FallbackSafe, None, true),
        (FallbackSafe, Some(90.0), false),
        (LaterLoss, None, true),
        (LaterLoss, Some(90.0), true),
        (LaterLoss, Some(60.0), false),
        (LaterLoss, Some(30.0), false),
    ];
    for (rule, fallback, want) in cases {
        assert_eq!(rule.substitutes(60.0, || fallback), want, "{rule:?} {fallback:?}");
    }
    // Always does not ask for the fallback's prediction.
    assert!(Always.substitutes(60.0, || unreachable!()));
    for (name, rule) in Substitution::ALL {
        assert_eq!(name.parse::<Substitution>(), Ok(rule));
        assert_eq!(rule.name(), name);
    }
}

#[test]
fn too_late_to_resolve_only_the_rule_always_and_later_loss_substitute() {
    let n = norm();
    let v = n.performance.speed_initial;
    // 90° crossing, 500 m apart at the crossing, 85 s away: slowing down (MVP's advice to the
    // later aircraft, held to the envelope's minimum) is predicted to lose separation too.
    let b = crossing(&n, 20_000.0, 19_500.0);
    let shield = Shield::new(Box::new(HoldPolicy), Box::new(MvpPolicy::new(v)));
    let hold = shield.predicted_loss(&b, &n, 0, SpeedAdvisory::Hold).expect("a loss under Hold");
    let slow = shield.predicted_loss(&b, &n, 0, SpeedAdvisory::Decelerate).expect("a loss slowing down");
    assert!(slow > hold, "slowing puts the loss later: {slow} vs {hold}");
    assert_eq!(shielded_hold_by(&b, &n, Substitution::Always), (SpeedAdvisory::Decelerate, 1));
    assert_eq!(shielded_hold_by(&b, &n, Substitution::LaterLoss), (SpeedAdvisory::Decelerate, 1));
    assert_eq!(shielded_hold_by(&b, &n, Substitution::FallbackSafe), (SpeedAdvisory::Hold, 0));
    // The same 190 s away: slowing down keeps separation, and every rule substitutes.
    let resolvable = crossing(&n, 40_000.0, 39_500.0);
    assert_eq!(shield.predicted_loss(&resolvable, &n, 0, SpeedAdvisory::Decelerate), None);
    for (_, rule) in Substitution::ALL {
        assert_eq!(shielded_hold_by(&resolvable, &n, rule), (SpeedAdvisory::Decelerate, 1), "{rule:?}");
    }
}

#[test]
fn an_episode_record_marks_every_override() {
    let scenario = scenarios::Scenario::builtin("c").unwrap();
    let v = scenario.performance.speed_initial;
    let config = agents::EnvConfig { reward_functions: agents::RewardParams::first(1), ..Default::default() };
    let mut env = agents::Env::new(scenario, config).unwrap();
    let mut policies: Vec<Box<dyn Policy>> =
        vec![Box::new(Shield::new(Box::new(HoldPolicy), Box::new(MvpPolicy::new(v))))];
    let record = agents::record_episode(&mut env, &mut policies, 11);
    let marked = record.steps.iter().flat_map(|s| &s.aircraft).filter(|a| a.overridden).count() as u64;
    let (_, overrides) = policies[0].take_shield_counts().unwrap();
    assert!(overrides > 0, "Hold on C needs the shield");
    assert_eq!(marked, overrides);
}

/// With a hold, an aircraft handed to the fallback keeps flying it until the
/// hold ends, even where the policy's own advisory is no longer predicted to
/// lose separation; a new episode (whose ids start again) holds nobody.
#[test]
fn a_held_override_keeps_the_fallback_until_the_hold_ends() {
    let n = norm();
    let v = n.performance.speed_initial;
    let at = |mut b: ModelBatch, episode: u64, time: f64| {
        b.episode = episode;
        b.time = time;
        b
    };
    // Slower than nominal, nobody near: MVP returns to its nominal speed
    // (accelerate); Hold keeps the speed and is predicted to keep separation.
    let slow_clear = encounter(
        row(&n, DVec2::new(0.0, -20_000.0), 0.0, v - 10.0),
        row(&n, DVec2::new(-30_000.0, 0.0), FRAC_PI_2, v),
        &n,
    );
    let fly = |shield: &mut Shield, b: &ModelBatch| {
        let mut actions = [SpeedAdvisory::Hold];
        let mut rng = rand::rngs::mock::StepRng::new(0, 1);
        shield.act(b, &n, &mut rng, &mut actions, None);
        actions[0]
    };
    let mut held = Shield::new(Box::new(HoldPolicy), Box::new(MvpPolicy::new(v)));
    held.hold_s = 60.0;
    assert_eq!(fly(&mut held, &at(crossing(&n, 20_000.0, 19_000.0), 0, 0.0)), SpeedAdvisory::Decelerate);
    assert_eq!(fly(&mut held, &at(slow_clear.clone(), 0, 12.0)), SpeedAdvisory::Accelerate);
    assert_eq!(fly(&mut held, &at(slow_clear.clone(), 0, 60.0)), SpeedAdvisory::Hold);
    assert_eq!(held.take_shield_counts(), Some((3, 2)));
    // Held in episode 1 from t = 0; episode 2's aircraft 0 is another aircraft.
    fly(&mut held, &at(crossing(&n, 20_000.0, 19_000.0), 1, 0.0));
    assert_eq!(fly(&mut held, &at(slow_clear.clone(), 2, 12.0)), SpeedAdvisory::Hold);
    // Without a hold the same decision is Hold's.
    let mut afresh = Shield::new(Box::new(HoldPolicy), Box::new(MvpPolicy::new(v)));
    fly(&mut afresh, &at(crossing(&n, 20_000.0, 19_000.0), 0, 0.0));
    assert_eq!(fly(&mut afresh, &at(slow_clear, 0, 12.0)), SpeedAdvisory::Hold);
}
