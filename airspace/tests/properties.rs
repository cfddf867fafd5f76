//! Invariants of the simulator, checked on random sectors, placements and advisories.

use airspace::arrivals::schedule;
use airspace::separation::{encounter, Motion};
use airspace::{
    Aircraft, BroadPhase, Performance, Route, Sector, SimConfig, Simulator, SpeedAdvisory, StepEvents,
    TrafficConfig,
};
use glam::DVec2;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

const STEPS: usize = 25;

/// A random route: an entry, up to two turns of at most ±40°, 60–200 km long.
fn route_strategy() -> impl Strategy<Value = (f64, f64, f64, f64, Vec<f64>)> {
    (
        -80_000.0..80_000.0f64,
        -80_000.0..80_000.0f64,
        0.0..std::f64::consts::TAU,
        60_000.0..200_000.0f64,
        prop::collection::vec(-0.7..0.7f64, 0..3),
    )
}

fn build_route(i: usize, (x, y, heading, length, turns): &(f64, f64, f64, f64, Vec<f64>)) -> Route {
    let mut points = vec![DVec2::new(*x, *y)];
    let legs = turns.len() + 1;
    let mut h = *heading;
    for k in 0..legs {
        if k > 0 {
            h += turns[k - 1];
        }
        let last = *points.last().unwrap();
        points.push(last + DVec2::new(h.sin(), h.cos()) * (length / legs as f64));
    }
    Route::new(format!("r{i}"), points).unwrap()
}

/// A random scene: a sector and aircraft placed on it (route, fraction of length, speed fraction).
fn scene() -> impl Strategy<Value = (Vec<Route>, Vec<(usize, f64, f64)>, u64)> {
    prop::collection::vec(route_strategy(), 1..5).prop_flat_map(|routes| {
        let n = routes.len();
        let routes: Vec<Route> = routes.iter().enumerate().map(|(i, r)| build_route(i, r)).collect();
        (Just(routes), prop::collection::vec((0..n, 0.0..0.9f64, 0.0..=1.0f64), 2..30), any::<u64>())
    })
}

fn simulator(
    routes: &[Route],
    placements: &[(usize, f64, f64)],
    broad_phase: BroadPhase,
) -> Option<Simulator> {
    let sector = Sector::from_planar(routes.to_vec()).ok()?;
    let config = SimConfig { broad_phase, ..SimConfig::default() };
    let mut sim = Simulator::new(Arc::new(sector), config).unwrap();
    let p = Performance::a320();
    for &(route, frac, speed) in placements {
        let along = frac * sim.sector().route(route).length();
        sim.spawn(route, along, p.speed_min + speed * (p.speed_max - p.speed_min), p).unwrap();
    }
    Some(sim)
}

fn random_advisories(sim: &mut Simulator, rng: &mut impl Rng) {
    for i in 0..sim.aircraft().len() {
        sim.advise(i, SpeedAdvisory::ALL[rng.gen_range(0..3)]);
    }
}

/// Along-track distance `t` seconds into a step, written independently of the simulator.
fn reference_along(a: &Aircraft, t: f64) -> f64 {
    let dv = a.target_speed - a.speed;
    if dv == 0.0 {
        return a.along + a.speed * t;
    }
    let acc = a.performance.acceleration * dv.signum();
    let ramp = (dv / acc).min(t);
    a.along + a.speed * ramp + 0.5 * acc * ramp * ramp + (a.speed + acc * ramp) * (t - ramp)
}

/// When each aircraft ended in a step, by the simulator's events (absolute time).
fn end_time(events: &StepEvents, id: airspace::AircraftId) -> f64 {
    let loss = events.losses.iter().filter(|l| l.pair.contains(&id)).map(|l| l.time);
    let goal = events.goals.iter().filter(|g| g.id == id).map(|g| g.time);
    loss.chain(goal).fold(f64::INFINITY, f64::min)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Speed stays in the envelope, along-track never decreases, aircraft stay on their routes.
    #[test]
    fn kinematic_invariants((routes, placements, seed) in scene()) {
        let Some(mut sim) = simulator(&routes, &placements, BroadPhase::SweepAndPrune) else { return Ok(()) };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..STEPS {
            random_advisories(&mut sim, &mut rng);
            let before: Vec<Aircraft> = sim.aircraft().to_vec();
            sim.step();
            for (i, a) in sim.aircraft().iter().enumerate() {
                let p = a.performance;
                prop_assert!(a.speed >= p.speed_min && a.speed <= p.speed_max, "speed {}", a.speed);
                let prev = before.iter().find(|b| b.id == a.id).unwrap();
                prop_assert!(a.along >= prev.along);
                let route = sim.sector().route(a.route);
                let (_, off) = route.project(sim.position(i));
                prop_assert!(off < 1e-6, "{off} m off the route");
            }
        }
    }

    /// Whatever a 1 s sampled check finds, the exact detector has found by then; and every
    /// reported loss is genuine (the pair is at the separation distance at the reported time).
    #[test]
    fn never_misses_a_sampled_loss((routes, placements, seed) in scene()) {
        let Some(mut sim) = simulator(&routes, &placements, BroadPhase::SweepAndPrune) else { return Ok(()) };
        let d = sim.config().separation;
        let goal = sim.config().goal_distance;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..STEPS {
            random_advisories(&mut sim, &mut rng);
            let before: Vec<Aircraft> = sim.aircraft().to_vec();
            let t0 = sim.time();
            let events = sim.step().clone();
            let sector = sim.sector();
            let pos = |a: &Aircraft, t: f64| sector.route(a.route).position_at(reference_along(a, t));
            let flying = |a: &Aircraft, t: f64| reference_along(a, t) < sector.route(a.route).length() - goal;
            for k in 0..=12 {
                let t = k as f64;
                for (i, a) in before.iter().enumerate() {
                    for b in &before[i + 1..] {
                        if flying(a, t) && flying(b, t) && pos(a, t).distance(pos(b, t)) < d {
                            let ended = end_time(&events, a.id).min(end_time(&events, b.id));
                            prop_assert!(ended <= t0 + t + 1e-6, "pair {:?}-{:?} in LOS at {} s not caught", a.id, b.id, t0 + t);
                        }
                    }
                }
            }
            for l in &events.losses {
                let a = before.iter().find(|x| x.id == l.pair[0]).unwrap();
                let b = before.iter().find(|x| x.id == l.pair[1]).unwrap();
                let dist = pos(a, l.time - t0).distance(pos(b, l.time - t0));
                if l.time > t0 {
                    prop_assert!((dist - d).abs() < 1e-3, "at the reported loss they are {dist} m apart");
                } else {
                    prop_assert!(dist <= d);
                }
            }
        }
    }

    /// The sweep finds exactly what all pairs find.
    #[test]
    fn sweep_equals_all_pairs((routes, placements, seed) in scene()) {
        let Some(mut fast) = simulator(&routes, &placements, BroadPhase::SweepAndPrune) else { return Ok(()) };
        let mut slow = simulator(&routes, &placements, BroadPhase::AllPairs).unwrap();
        let (mut ra, mut rb) = (ChaCha8Rng::seed_from_u64(seed), ChaCha8Rng::seed_from_u64(seed));
        for _ in 0..STEPS {
            random_advisories(&mut fast, &mut ra);
            random_advisories(&mut slow, &mut rb);
            let ef = fast.step().clone();
            let es = slow.step();
            prop_assert_eq!(&ef, es);
            prop_assert_eq!(fast.aircraft(), slow.aircraft());
        }
    }

    /// A pair's encounter does not depend on which aircraft is first, and its closest
    /// distance agrees with fine sampling.
    #[test]
    fn encounters_are_symmetric_and_exact(
        pa in (-8_000.0..8_000.0f64, -8_000.0..8_000.0f64), pb in (-8_000.0..8_000.0f64, -8_000.0..8_000.0f64),
        ha in 0.0..std::f64::consts::TAU, hb in 0.0..std::f64::consts::TAU,
        va in 118.0..254.0f64, vb in 118.0..254.0f64,
        aa in prop::sample::select(vec![-0.5, 0.0, 0.5]), ab in prop::sample::select(vec![-0.5, 0.0, 0.5]),
    ) {
        let motion = |p: (f64, f64), h: f64, v: f64, acc: f64| {
            let dir = DVec2::new(h.sin(), h.cos());
            Motion { t0: 0.0, t1: 12.0, position: DVec2::new(p.0, p.1), velocity: dir * v, acceleration: dir * acc }
        };
        let (a, b) = (motion(pa, ha, va, aa), motion(pb, hb, vb, ab));
        let ab_ = encounter(&[a], &[b], 5_556.0).unwrap();
        let ba = encounter(&[b], &[a], 5_556.0).unwrap();
        prop_assert_eq!(ab_, ba);
        let sampled = (0..=12_000)
            .map(|k| k as f64 / 1000.0)
            .map(|t| a.position_at(t).distance(b.position_at(t)))
            .fold(f64::INFINITY, f64::min);
        prop_assert!(ab_.min_distance <= sampled + 1e-9);
        prop_assert!(ab_.min_distance >= sampled - 1.0, "exact {} sampled {}", ab_.min_distance, sampled);
    }
}

/// The same seed gives the same episode, event for event.
#[test]
fn same_seed_same_run() {
    let run = |seed: u64| {
        let routes = vec![
            Route::new("a", vec![DVec2::new(0.0, 0.0), DVec2::new(400_000.0, 60_000.0)]).unwrap(),
            Route::new("b", vec![DVec2::new(0.0, 60_000.0), DVec2::new(400_000.0, 0.0)]).unwrap(),
        ];
        let mut sim =
            Simulator::new(Arc::new(Sector::from_planar(routes).unwrap()), SimConfig::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let plan = schedule(2, &TrafficConfig::default(), Performance::a320(), &mut rng).unwrap();
        let mut log = vec![sim.reset(plan).unwrap().clone()];
        while !sim.is_done() {
            random_advisories(&mut sim, &mut rng);
            log.push(sim.step().clone());
        }
        log
    };
    let a = run(11);
    assert_eq!(a, run(11));
    assert_ne!(a, run(12));
    let created: usize = a.iter().map(|e| e.entered.len()).sum();
    let ended: usize = a.iter().map(|e| e.goals.len() + e.aircraft_lost()).sum();
    assert_eq!(created, 50);
    assert_eq!(ended, 50);
}

/// Distance from a point to a polyline, by its segments.
fn distance_to_route(p: DVec2, r: &Route) -> f64 {
    r.waypoints()
        .windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            p.distance(a + (b - a) * t)
        })
        .fold(f64::INFINITY, f64::min)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// A point of route a lies in one of the pair's zones exactly when it is
    /// within the zone distance of route b (sampled every 100 m; points
    /// within 1 m of the distance are not judged), on both orientations.
    #[test]
    fn conflict_zones_are_where_the_routes_are_near(
        ra in route_strategy(), rb in route_strategy(), distance in 2_000.0..20_000.0f64,
    ) {
        let routes = [build_route(0, &ra), build_route(1, &rb)];
        let zones = airspace::zones::ConflictZones::new(&routes, distance);
        for (a, b) in [(0, 1), (1, 0)] {
            let (route, other) = (&routes[a], &routes[b]);
            let z = zones.between(a, b);
            for w in z.windows(2) {
                prop_assert!(w[0].along[0][0] <= w[1].along[0][0]);
            }
            let mut s = 0.0;
            while s <= route.length() {
                let d = distance_to_route(route.position_at(s), other);
                let inside = z.iter().any(|z| (z.along[0][0] - 1e-6..=z.along[0][1] + 1e-6).contains(&s));
                if (d - distance).abs() > 1.0 {
                    prop_assert_eq!(inside, d < distance, "s = {} m, distance {} m, zones {:?}", s, d, z);
                }
                s += 100.0;
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The closest self-approach is a feasible pair at the distance it
    /// reports, and no sampled feasible pair is closer.
    #[test]
    fn closest_self_approach_is_feasible_and_no_sample_beats_it(
        points in prop::collection::vec((-20e3..20e3f64, -20e3..20e3f64), 2..6),
        gap in 100.0..30e3f64,
    ) {
        let pts: Vec<DVec2> = points.iter().map(|&(x, y)| DVec2::new(x, y)).collect();
        let Ok(route) = Route::new("r", pts) else { return Ok(()) };
        let found = airspace::self_approach::closest_self_approach(&route, gap);
        let n = 200;
        let samples: Vec<f64> = (0..=n).map(|k| route.length() * k as f64 / n as f64).collect();
        let mut sampled = f64::INFINITY;
        for &s in &samples {
            for &t in &samples {
                if t - s >= gap {
                    sampled = sampled.min(route.position_at(s).distance(route.position_at(t)));
                }
            }
        }
        match found {
            None => prop_assert!(route.length() < gap + 1e-6 && sampled.is_infinite()),
            Some(a) => {
                prop_assert!(a.along[1] - a.along[0] >= gap - 1e-6, "{a:?}");
                let d = route.position_at(a.along[0]).distance(route.position_at(a.along[1]));
                prop_assert!((d - a.distance).abs() < 1e-6 * (1.0 + d), "{a:?} vs {d}");
                prop_assert!(a.distance <= sampled + 1e-6, "{a:?} vs sampled {sampled}");
            }
        }
    }
}
