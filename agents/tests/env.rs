//! The environment: observations, rewards, termination, intent labels.
// Hand-built features and small test sizes: narrowing casts here are exact or intended.
#![allow(clippy::cast_possible_truncation)]

use agents::obs::SAME_PATH;
use agents::{
    record_episode, Decisions, Env, EnvConfig, HoldPolicy, Outcome, Policy, RandomPolicy, RewardParams,
    RulePolicy, INTRUDER_FEATURES, OWNSHIP_FEATURES,
};
use airspace::{LatLon, Projection, SpeedAdvisory};
use approx::assert_relative_eq;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scenarios::Scenario;

const PAIR: &str = r#"
name = "pair"
[traffic]
aircraft = 2
[[routes]]
id = "south"
waypoints = [{ lat = 41.5, lon = -93.0 }, { lat = 40.5, lon = -93.0 }]
[[routes]]
id = "east"
waypoints = [{ lat = 41.0, lon = -93.4 }, { lat = 41.0, lon = -92.6 }]
"#;

#[test]
fn observation_of_a_placed_pair_by_hand() {
    let scenario = Scenario::from_toml(PAIR, "pair.toml").unwrap();
    let mut env =
        Env::new(scenario, EnvConfig { reward_functions: RewardParams::first(2), ..EnvConfig::default() })
            .unwrap();
    let obs = env.reset(3).clone();
    assert_eq!(obs.agents(), 2);
    let proj = Projection::utm_zone(15, false);
    let s0 = proj.project(LatLon::new(41.5, -93.0));
    let s1 = proj.project(LatLon::new(40.5, -93.0));
    let e0 = proj.project(LatLon::new(41.0, -93.4));
    let e1 = proj.project(LatLon::new(41.0, -92.6));
    let (len_s, len_e) = (s0.distance(s1), e0.distance(e1));
    let longest = len_s.max(len_e);
    let (lo, hi) = (s0.min(s1).min(e0).min(e1), s0.max(s1).max(e0).max(e1));
    let (centre, half) = ((lo + hi) / 2.0, (hi - lo).max_element() / 2.0);
    let p = airspace::Performance::a320();
    let speed = ((p.speed_initial - p.speed_min) / (p.speed_max - p.speed_min)) as f32;
    let model = |id: u32| env.model_of(airspace::AircraftId(id));
    let norm_model = |m: usize| m as f32; // two models: m / (2 − 1)

    // Aircraft 0 flies "south" (route 0): down the zone's central meridian, heading exactly π.
    let g = &obs.groups[model(0)];
    let k = g.agents.iter().position(|a| a.0 == 0).unwrap();
    let own = g.rows.own_row(k);
    let expect_own = [
        ((s0.x - centre.x) / half) as f32,
        ((s0.y - centre.y) / half) as f32,
        (len_s / longest) as f32,
        speed,
        0.0,
        0.5,
        (3.0 / 50.0) as f32,
        norm_model(model(0)),
    ];
    for (f, (a, b)) in own.iter().zip(expect_own).enumerate() {
        assert!((*a - b).abs() < 1e-5, "ownship feature {f}: {a} vs {b}");
    }
    // Its one intruder is aircraft 1 on "east", whose chord crosses the meridian at its midpoint
    // (the route is symmetric about it), so the crossing is at northing e0.y.
    let rows = g.rows.intruder_range(k);
    assert_eq!(rows.len(), 1);
    let row = g.rows.intruder_row(rows.start);
    let heading_e = ((e1 - e0).x.atan2((e1 - e0).y) / std::f64::consts::TAU) as f32;
    let expect_int = [
        ((e0.x - centre.x) / half) as f32,
        ((e0.y - centre.y) / half) as f32,
        (len_e / longest) as f32,
        speed,
        0.0,
        heading_e,
        norm_model(model(1)),
        (s0.distance(e0) / (50.0 * 1852.0)) as f32,
        ((s0.y - e0.y) / longest) as f32,
        (len_e / 2.0 / longest) as f32,
    ];
    for (f, (a, b)) in row.iter().zip(expect_int).enumerate() {
        assert!((*a - b).abs() < 1e-4, "intruder feature {f}: {a} vs {b}");
    }
    assert_relative_eq!(heading_e, 0.25, epsilon = 1e-3);
    assert_relative_eq!(obs.closest[0].unwrap(), s0.distance(e0), epsilon = 1e-6);
}

#[test]
fn in_trail_intruders_carry_the_same_path_mark() {
    let text = "name = \"trail\"\n[traffic]\naircraft = 2\ninterarrival_minutes = [3.0, 3.0]\n[[routes]]\nid = \"r\"\nwaypoints = [{ lat = 41.0, lon = -95.0 }, { lat = 41.0, lon = -91.0 }]\n";
    let mut env = Env::new(Scenario::from_toml(text, "t").unwrap(), EnvConfig::default()).unwrap();
    env.reset(0);
    let mut d = Decisions::default();
    // 15 steps = 180 s: the second aircraft enters behind the first.
    for _ in 0..15 {
        d.resize_for(env.observation());
        env.step(&d).unwrap();
    }
    let obs = env.observation();
    assert_eq!(obs.agents(), 2);
    for g in &obs.groups {
        for r in 0..g.intruder_ids.len() {
            let row = g.rows.intruder_row(r);
            assert_eq!((row[8], row[9]), (SAME_PATH, SAME_PATH));
        }
    }
}

#[test]
fn intent_labels_are_the_intruders_actual_advisories() {
    let mut env = Env::new(Scenario::builtin("d").unwrap(), EnvConfig::default()).unwrap();
    env.reset(5);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut d = Decisions::default();
    let mut checked = 0;
    for _ in 0..150 {
        let obs = env.observation().clone();
        d.resize_for(&obs);
        for (g, batch) in obs.groups.iter().enumerate() {
            for a in d.actions[g].iter_mut() {
                *a = SpeedAdvisory::ALL[rng.gen_range(0..3)];
            }
            d.probs[g] = vec![[0.2, 0.3, 0.5]; batch.len()];
        }
        let t = env.step(&d).unwrap().clone();
        for (g, batch) in obs.groups.iter().enumerate() {
            assert_eq!(t.intruder_actions[g].len(), batch.intruder_ids.len());
            for (r, id) in batch.intruder_ids.iter().enumerate() {
                let (gi, ki) = obs
                    .groups
                    .iter()
                    .enumerate()
                    .find_map(|(gi, b)| b.agents.iter().position(|a| a == id).map(|k| (gi, k)))
                    .unwrap();
                assert_eq!(t.intruder_actions[g][r], d.actions[gi][ki]);
                assert_eq!(t.intruder_probs[g][r], [0.2, 0.3, 0.5]);
                checked += 1;
            }
        }
        if t.done {
            break;
        }
    }
    assert!(checked > 100, "{checked}");
}

#[test]
fn episodes_account_for_every_aircraft() {
    for name in ["a", "b", "c", "d"] {
        let mut env = Env::new(Scenario::builtin(name).unwrap(), EnvConfig::default()).unwrap();
        let nominal = env.scenario().performance.speed_initial;
        let makers: [fn(f64) -> Box<dyn Policy>; 3] =
            [|_| Box::new(RandomPolicy), |_| Box::new(HoldPolicy), |v| Box::new(RulePolicy::new(v))];
        for make in makers {
            let mut policies: Vec<Box<dyn Policy>> = (0..3).map(|_| make(nominal)).collect();
            let rec = record_episode(&mut env, &mut policies, 11);
            assert_eq!(rec.score() + rec.aircraft_lost(), 50, "{name} {}", rec.policies[0]);
            assert!(env.sim().is_done());
            let last = rec.steps.last().unwrap();
            assert!(last.aircraft.iter().all(|a| a.outcome.is_terminal()), "the last step ends everyone");
        }
    }
}

#[test]
fn truncation_is_not_termination() {
    let config = EnvConfig { max_steps: 5, ..EnvConfig::default() };
    let mut env = Env::new(Scenario::builtin("a").unwrap(), config).unwrap();
    env.reset(1);
    let mut d = Decisions::default();
    let mut last = None;
    while !env.is_done() {
        d.resize_for(env.observation());
        last = Some(env.step(&d).unwrap().clone());
    }
    let t = last.unwrap();
    assert!(t.done);
    assert!(t.outcomes.iter().flatten().all(|o| *o == Outcome::Truncated));
    assert_eq!(env.sim().steps(), 5);
    assert!(env.step(&d).is_err(), "stepping a finished episode is an error");
}

#[test]
fn wrong_decision_count_is_an_error() {
    let mut env = Env::new(Scenario::builtin("a").unwrap(), EnvConfig::default()).unwrap();
    env.reset(1);
    let d = Decisions::default();
    assert!(env.step(&d).is_err());
    assert!(Env::new(
        Scenario::builtin("a").unwrap(),
        EnvConfig { reward_functions: vec![], ..EnvConfig::default() }
    )
    .is_err());
}

#[test]
fn same_seed_same_episode() {
    let run = |seed| {
        let mut env = Env::new(Scenario::builtin("c").unwrap(), EnvConfig::default()).unwrap();
        let mut p: Vec<Box<dyn Policy>> = (0..3).map(|_| Box::new(RandomPolicy) as Box<dyn Policy>).collect();
        record_episode(&mut env, &mut p, seed)
    };
    assert_eq!(run(4), run(4));
    assert_ne!(run(4), run(5));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// Every feature finite and in its documented range; every reward in [−1 − ψ − ν, 0].
    #[test]
    fn observations_and_rewards_in_range(seed in any::<u64>(), case in 0..4usize, models in 1..6usize) {
        let name = ["a", "b", "c", "d"][case];
        let config = EnvConfig { reward_functions: RewardParams::first(models), ..EnvConfig::default() };
        let mut env = Env::new(Scenario::builtin(name).unwrap(), config.clone()).unwrap();
        env.reset(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut d = Decisions::default();
        for _ in 0..120 {
            let obs = env.observation();
            for g in &obs.groups {
                prop_assert_eq!(g.rows.own.len(), g.len() * OWNSHIP_FEATURES);
                prop_assert_eq!(g.rows.intruders.len(), g.intruder_ids.len() * INTRUDER_FEATURES);
                for row in g.rows.own.chunks(OWNSHIP_FEATURES) {
                    prop_assert!(row.iter().all(|v| v.is_finite()));
                    prop_assert!((-1.0..=1.0).contains(&row[0]) && (-1.0..=1.0).contains(&row[1]));
                    prop_assert!((0.0..=1.0).contains(&row[2]) && (0.0..=1.0).contains(&row[3]));
                    prop_assert!([-1.0, 0.0, 1.0].contains(&row[4]));
                    prop_assert!((0.0..1.0).contains(&row[5]));
                    prop_assert!(row[6] > 0.0 && row[6] <= 1.0);
                    prop_assert!((0.0..=1.0).contains(&row[7]));
                }
                for row in g.rows.intruders.chunks(INTRUDER_FEATURES) {
                    prop_assert!(row.iter().all(|v| v.is_finite()));
                    prop_assert!((-1.0..=1.0).contains(&row[0]) && (-1.0..=1.0).contains(&row[1]));
                    prop_assert!((0.0..=1.0).contains(&row[2]) && (0.0..=1.0).contains(&row[3]));
                    prop_assert!((0.0..1.0).contains(&row[5]) && (0.0..=1.0).contains(&row[6]));
                    prop_assert!((0.0..=1.0).contains(&row[7]));
                    for v in [row[8], row[9]] {
                        // Same path (−1), meeting ahead [0, 1], passed (negative).
                        prop_assert!(v == SAME_PATH || (-1.0..=1.0).contains(&v), "{}", v);
                    }
                }
            }
            d.resize_for(obs);
            for a in d.actions.iter_mut().flatten() {
                *a = SpeedAdvisory::ALL[rng.gen_range(0..3)];
            }
            let t = env.step(&d).unwrap();
            for (m, rewards) in t.rewards.iter().enumerate() {
                let lo = config.reward_functions[m].min_reward() as f32;
                prop_assert!(rewards.iter().all(|&r| r >= lo - 1e-6 && r <= 0.0));
            }
            if t.done {
                break;
            }
        }
    }
}

/// Losses of separation (exact detection) between aircraft that were not each
/// other's intruders at the last decision, under Hold over `episodes` of `case`.
fn unseen_losses(case: &str, rule: agents::IntruderRule, episodes: u64) -> (usize, usize) {
    let config = EnvConfig { intruders: rule, ..EnvConfig::default() };
    let scenario = if case.len() == 1 {
        Scenario::builtin(case).unwrap()
    } else {
        let path = format!("{}/../scenarios/data/real/{case}.toml", env!("CARGO_MANIFEST_DIR"));
        Scenario::load(&path).unwrap()
    };
    let mut env = Env::new(scenario, config).unwrap();
    let (mut unseen, mut all) = (0, 0);
    let mut d = Decisions::default();
    for seed in 0..episodes {
        env.reset(seed);
        while !env.is_done() {
            let mut seen = std::collections::HashSet::new();
            for g in &env.observation().groups {
                for (k, own) in g.agents.iter().enumerate() {
                    for r in g.rows.intruder_range(k) {
                        seen.insert((*own, g.intruder_ids[r]));
                    }
                }
            }
            d.resize_for(env.observation());
            for a in d.actions.iter_mut().flatten() {
                *a = SpeedAdvisory::Hold;
            }
            env.step(&d).unwrap();
            for l in &env.simulator().events().losses {
                let [a, b] = l.pair;
                all += 1;
                unseen += usize::from(!seen.contains(&(a, b)) || !seen.contains(&(b, a)));
            }
        }
    }
    (unseen, all)
}

#[test]
fn no_loss_of_separation_between_aircraft_that_did_not_see_each_other() {
    use agents::IntruderRule::{Reachable, Zones};
    // Under the paper's rule an aircraft just past a crossing drops out of
    // the intruder set while the pair still close: such losses happen on C.
    let (unseen, all) = unseen_losses("c", agents::IntruderRule::Paper, 6);
    assert!(all > 0 && unseen > 0, "paper's rule: {unseen} of {all} losses unseen");
    // Real airways (shared fixes, shallow convergences) under the zones rule too.
    let cases = ["b", "c", "d", "us-midwest-shared", "de-south"];
    for (case, rule) in cases.iter().flat_map(|c| [(c, Reachable), (c, Zones)]) {
        if case.len() > 1 && rule == Reachable {
            continue;
        }
        let (unseen, all) = unseen_losses(case, rule, 6);
        assert!(all > 0);
        assert_eq!(
            unseen, 0,
            "case {case}, {rule:?}: {unseen} of {all} losses between aircraft that did not see each other"
        );
    }
}

/// Plays Random on `scenario` with `config` and hands every agent's
/// (outcome, reward, advisory, model) to `check`.
fn for_each_reward(
    scenario: Scenario,
    config: EnvConfig,
    seeds: u64,
    mut check: impl FnMut(agents::Outcome, f32, SpeedAdvisory, usize),
) {
    let mut env = Env::new(scenario, config).unwrap();
    let mut d = Decisions::default();
    for seed in 0..seeds {
        env.reset(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        while !env.is_done() {
            d.resize_for(env.observation());
            for a in d.actions.iter_mut().flatten() {
                *a = SpeedAdvisory::ALL[rng.gen_range(0..3)];
            }
            let t = env.step(&d).unwrap();
            for (m, (rewards, outcomes)) in t.rewards.iter().zip(&t.outcomes).enumerate() {
                for (k, (&r, &o)) in rewards.iter().zip(outcomes).enumerate() {
                    check(o, r, d.actions[m][k], m);
                }
            }
        }
    }
}

#[test]
fn reward_and_simulator_agree_on_the_separation_distance() {
    // A sector whose separation is 5 nmi: the −1 zone is below 5 nmi, and
    // no agent that flies on is ever rewarded as if below it.
    let c = include_str!("../../scenarios/data/c.toml");
    assert!(!c.contains("[simulation]"));
    let text = format!("{c}\n[simulation]\nseparation_nmi = 5.0\n");
    let scenario = Scenario::from_toml(&text, "c5.toml").unwrap();
    assert_relative_eq!(scenario.sim.separation, 5.0 * 1852.0);
    let config = EnvConfig::default();
    let models = config.reward_functions.clone();
    let (mut lost, mut flying) = (0, 0);
    for_each_reward(scenario, config, 3, |o, r, a, m| {
        let p = models[m];
        let rest = (p.action(a) - p.nu) as f32;
        match o {
            agents::Outcome::Los => {
                lost += 1;
                assert_relative_eq!(r, -1.0 + rest, epsilon = 1e-6);
            }
            agents::Outcome::Flying => {
                flying += 1;
                // At least 5 nmi from every intruder: R(s) ≥ −α + 5δ.
                assert!(r >= (-p.alpha + 5.0 * p.delta) as f32 + rest - 1e-6, "{r}");
            }
            _ => {}
        }
    });
    assert!(lost > 0 && flying > 0);
}

#[test]
fn the_los_reward_setting_is_paid_at_a_loss() {
    let config = EnvConfig { los_reward: agents::LOS_REWARD_ABSORBING, ..EnvConfig::default() };
    let models = config.reward_functions.clone();
    let mut lost = 0;
    for_each_reward(Scenario::builtin("c").unwrap(), config, 2, |o, r, a, m| {
        if o == agents::Outcome::Los {
            lost += 1;
            assert_relative_eq!(r as f64, -100.0 + models[m].action(a) - models[m].nu, epsilon = 1e-4);
        }
    });
    assert!(lost > 0);
}

const ONE: &str = r#"
name = "one"
[traffic]
aircraft = 1
[[routes]]
id = "south"
waypoints = [{ lat = 41.5, lon = -93.0 }, { lat = 40.5, lon = -93.0 }]
"#;

/// Each step's rewards of one aircraft flying `advisory` every step, with
/// and without a delay reward of −1 a minute, its initial speed and its
/// delay at the goal (goal time − entry − free flight time).
fn rewards_with_and_without_delay(advisory: impl Fn(u64) -> SpeedAdvisory) -> (Vec<f64>, Vec<f64>, f64, f64) {
    let scenario = Scenario::from_toml(ONE, "one.toml").unwrap();
    let v0 = scenario.performance.speed_initial;
    let free = (scenario.sector.route(0).length() - scenario.sim.goal_distance) / v0;
    let run = |delay_reward: f64| {
        let config =
            EnvConfig { reward_functions: RewardParams::first(1), delay_reward, ..EnvConfig::default() };
        let mut env = Env::new(scenario.clone(), config).unwrap();
        env.reset(0);
        let entered = env.simulator().aircraft()[0].entered;
        let mut d = Decisions::default();
        let (mut rewards, mut goal) = (Vec::new(), f64::NAN);
        while !env.is_done() {
            d.resize_for(env.observation());
            for a in d.actions.iter_mut().flatten() {
                *a = advisory(env.simulator().steps());
            }
            let t = env.step(&d).unwrap();
            rewards.extend(t.rewards.iter().flatten().map(|&r| f64::from(r)));
            goal = env.simulator().events().goals.first().map_or(goal, |g| g.time);
        }
        (rewards, goal - entered - free)
    };
    let ((with, delay), (without, _)) = (run(-1.0), run(0.0));
    (with, without, v0, delay)
}

#[test]
fn the_delay_reward_of_a_deceleration_by_hand() {
    // From v₀ at 0.5 m/s² for 12 s (the floor is far below): the k-th step
    // flies 12 v₀ − 6 (2k − 1) · 6 m, so lags 36 (2k − 1) / v₀ s, paid at
    // −1 a minute.
    let (with, without, v0, _) = rewards_with_and_without_delay(|_| SpeedAdvisory::Decelerate);
    for k in 1..=3 {
        let lag = 36.0 * (2 * k - 1) as f64 / v0;
        assert_relative_eq!(with[k - 1] - without[k - 1], -lag / 60.0, epsilon = 1e-6);
    }
}

#[test]
fn a_flights_delay_rewards_sum_to_its_delay() {
    // Slow, then fast, then hold: what the delay reward pays over the flight
    // is −1 × (goal time − entry − free flight time) / 60 s.
    let advisory = |step: u64| match step {
        0..=9 => SpeedAdvisory::Decelerate,
        10..=14 => SpeedAdvisory::Accelerate,
        _ => SpeedAdvisory::Hold,
    };
    let (with, without, _, delay) = rewards_with_and_without_delay(advisory);
    let paid: f64 = with.iter().zip(&without).map(|(w, o)| w - o).sum();
    assert!(delay > 10.0, "the slow stretch outweighs the fast one: {delay}");
    assert_relative_eq!(paid, -delay / 60.0, epsilon = 1e-5);
}

#[test]
fn no_delay_reward_at_the_initial_speed() {
    let (with, without, _, _) = rewards_with_and_without_delay(|_| SpeedAdvisory::Hold);
    for (w, o) in with.iter().zip(&without) {
        assert_relative_eq!(w, o, epsilon = 1e-6);
    }
}
