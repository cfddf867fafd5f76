//! A centralised speed planner that knows the whole episode's traffic: the
//! reference for how much of an episode speed advisories *can* save.
//!
//! # The plan
//!
//! Aircraft are planned one at a time in their scheduled order (first come,
//! first served). Each gets one **target true airspeed** for its whole flight,
//! on the grid the advisories reach exactly, `v₀ + k·a·Δt` within the
//! envelope (`v₀` the entry speed, `a·Δt` one decision step of acceleration),
//! tried in the order `k = 0, +1, −1, +2, −2, …` (the smallest change first).
//! A candidate is checked by **flying it in the simulator** (exact detection,
//! entry holds and all) with every aircraft planned before it flying its own
//! target: the first candidate that adds no loss of separation is kept.
//! When no single speed does, **two-phase** candidates follow: a speed on
//! the grid for the first [`SWITCH_AFTER_S`] seconds of the flight, then the
//! entry speed again. When none of those does either, the planner tries to
//! **repair**: it re-plans each earlier aircraft the best candidate lost
//! separation with, over the same candidates, the new aircraft keeping that
//! best candidate. When no repair adds no loss the aircraft is
//! **unresolved** and keeps its best candidate (the one that loses the
//! fewest aircraft, the nominal speed on ties).
//!
//! Flown with the same traffic, the plan loses exactly the aircraft its last
//! check lost. [`PlannerPolicy`] flies it as any policy is flown (`eval`,
//! `replay`, `safety`, `stress`, a shield's fallback, a kickstart teacher),
//! planning each episode from the batch's privileged view of the traffic. It is a feasible plan, not an optimum: the score it reaches
//! is a lower bound on the best any speed-only controller could do (a
//! controller that changes speed more than once per flight, or plans all
//! aircraft jointly, may do better), and an unresolved aircraft is one this
//! planner found no single-speed answer for, not a proof that none exists.
//!
//! ```
//! use agents::planner::plan_episode;
//! use scenarios::Scenario;
//!
//! let a = Scenario::builtin("a")?;
//! let plan = plan_episode(&a, 3);
//! assert_eq!(plan.lost, 0, "case A is resolvable by speed alone");
//! assert_eq!(plan.score, 50);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::obs::{ModelBatch, Normalisation};
use crate::policy::{towards, Policy};
use airspace::{Aircraft, Arrival, Simulator, SpeedAdvisory};
use rand::RngCore;
use scenarios::Scenario;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock, Weak};

/// How long after its entry a two-phase candidate holds its first speed, s
/// (1, 2, 4 and 8 min).
pub const SWITCH_AFTER_S: [f64; 4] = [60.0, 120.0, 240.0, 480.0];

/// One aircraft's planned speeds: `first` (true airspeed, m/s) until
/// `until` seconds after its entry, then `then`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Target {
    /// The first target speed, m/s.
    pub first: f64,
    /// When, after its entry, it gives way to `then`, s (infinite: never).
    pub until: f64,
    /// The later target speed, m/s.
    pub then: f64,
}

impl Target {
    fn constant(v: f64) -> Self {
        Self { first: v, until: f64::INFINITY, then: v }
    }

    fn at(&self, since_entry: f64) -> f64 {
        if since_entry < self.until {
            self.first
        } else {
            self.then
        }
    }
}

/// A planned episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// Episode seed.
    pub seed: u64,
    /// Target speeds of each arrival, in scheduled order.
    pub targets: Vec<Target>,
    /// Aircraft that reached their goal when the plan was flown.
    pub score: usize,
    /// Aircraft lost to a loss of separation when it was flown.
    pub lost: usize,
    /// Arrivals for which no candidate speed added no loss.
    pub unresolved: usize,
    /// Mean delay of the aircraft that reached their goal against flying
    /// the route at the entry speed from the scheduled entry, s.
    pub mean_delay_s: f64,
    /// Each target's arrival, (route, scheduled entry time).
    #[serde(skip)]
    arrivals: Vec<(usize, f64)>,
    /// Half of one decision step's speed change, m/s: within it a target is held.
    #[serde(skip)]
    half_step: f64,
}

impl Plan {
    /// The advisory the plan gives `aircraft` at simulated time `now`
    /// (`None` for an aircraft that is not one of the plan's arrivals).
    pub fn advisory(&self, aircraft: &Aircraft, now: f64) -> Option<SpeedAdvisory> {
        let k = self
            .arrivals
            .iter()
            .position(|&(route, at)| route == aircraft.route && at == aircraft.scheduled)?;
        Some(towards(aircraft.speed, self.targets[k].at(now - aircraft.entered), self.half_step))
    }
}

/// The plans of one scenario's episodes, shared by the policies that fly
/// them (one a model, on any thread): each episode is planned once, by the
/// first to ask, and kept while a policy flies it.
#[derive(Clone, Default)]
pub struct PlanCache {
    plans: Arc<Mutex<HashMap<u64, Weak<OnceLock<Plan>>>>>,
}

impl PlanCache {
    /// The cell of episode `seed`'s plan, shared with every policy flying it.
    fn cell(&self, seed: u64) -> Arc<OnceLock<Plan>> {
        // A poisoned lock only means a planning thread panicked; the map is still whole.
        let mut plans = self.plans.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(cell) = plans.get(&seed).and_then(Weak::upgrade) {
            return cell;
        }
        plans.retain(|_, w| w.strong_count() > 0);
        let cell = Arc::new(OnceLock::new());
        plans.insert(seed, Arc::downgrade(&cell));
        cell
    }
}

/// The planner as a [`Policy`]: each agent steers to its planned speed
/// ([`Plan::advisory`]), the episode planned from the batch's privileged
/// view ([`ModelBatch::episode`], [`ModelBatch::aircraft`]). Not a
/// controller an aircraft could run: a reference that knows the future
/// traffic.
pub struct PlannerPolicy {
    scenario: Arc<Scenario>,
    plans: PlanCache,
    flying: Option<(u64, Arc<OnceLock<Plan>>)>,
}

impl PlannerPolicy {
    /// The planner of `scenario`'s episodes, sharing `plans` with the
    /// other models' planners.
    pub fn new(scenario: Arc<Scenario>, plans: PlanCache) -> Self {
        Self { scenario, plans, flying: None }
    }
}

impl Policy for PlannerPolicy {
    fn name(&self) -> String {
        "planner".into()
    }

    fn act(
        &mut self,
        batch: &ModelBatch,
        _norm: &Normalisation,
        _rng: &mut dyn RngCore,
        actions: &mut [SpeedAdvisory],
        _probs: Option<&mut [[f32; 3]]>,
    ) -> bool {
        if batch.is_empty() {
            return false;
        }
        let seed = batch.episode;
        let cell = match &self.flying {
            Some((s, cell)) if *s == seed => cell,
            _ => &self.flying.insert((seed, self.plans.cell(seed))).1,
        };
        let plan = cell.get_or_init(|| plan_episode(&self.scenario, seed));
        for (a, aircraft) in actions.iter_mut().zip(&batch.aircraft) {
            *a = plan.advisory(aircraft, batch.time).unwrap_or(SpeedAdvisory::Hold);
        }
        false
    }
}

/// What flying some arrivals at their targets did.
struct Flown {
    goals: usize,
    lost: usize,
    /// The arrivals (indices) lost, in the order of their losses.
    lost_arrivals: Vec<usize>,
    delay: f64,
}

/// Plans episode `seed` of `scenario` (its traffic is `scenario.arrivals(seed)`).
pub fn plan_episode(scenario: &Scenario, seed: u64) -> Plan {
    let mut arrivals = scenario.arrivals(seed);
    arrivals.sort_by(|a, b| a.time.total_cmp(&b.time));
    let speeds = candidate_speeds(scenario);
    let v0 = scenario.performance.speed_initial;
    let candidates: Vec<Target> = speeds
        .iter()
        .map(|&v| Target::constant(v))
        .chain(
            SWITCH_AFTER_S
                .iter()
                .flat_map(|&until| speeds[1..].iter().map(move |&first| Target { first, until, then: v0 })),
        )
        .collect();
    let mut sim = scenario.simulator();
    let mut targets: Vec<Target> = Vec::with_capacity(arrivals.len());
    let (mut lost_so_far, mut unresolved) = (0, 0);
    for i in 0..arrivals.len() {
        let mut best: Option<(usize, Target)> = None;
        for &v in &candidates {
            targets.push(v);
            // A candidate that loses as many as the best so far cannot replace it.
            let cutoff = best.map_or(usize::MAX, |(lost, _)| lost);
            let flown = fly(&mut sim, scenario, &arrivals[..=i], &targets, cutoff);
            targets.pop();
            if best.is_none_or(|(lost, _)| flown.lost < lost) {
                best = Some((flown.lost, v));
            }
            if flown.lost <= lost_so_far {
                break;
            }
        }
        let (mut lost, v) = best.expect("at least the entry speed is a candidate");
        targets.push(v);
        if lost > lost_so_far {
            let flown = fly(&mut sim, scenario, &arrivals[..=i], &targets, usize::MAX);
            'repair: for j in flown.lost_arrivals.into_iter().filter(|&j| j < i) {
                let kept = targets[j];
                for &c in &candidates {
                    targets[j] = c;
                    let repaired = fly(&mut sim, scenario, &arrivals[..=i], &targets, lost_so_far + 1).lost;
                    if repaired <= lost_so_far {
                        lost = repaired;
                        break 'repair;
                    }
                }
                targets[j] = kept;
            }
        }
        if lost > lost_so_far {
            unresolved += 1;
        }
        lost_so_far = lost;
    }
    let flown = fly(&mut sim, scenario, &arrivals, &targets, usize::MAX);
    Plan {
        seed,
        targets,
        score: flown.goals,
        lost: flown.lost,
        unresolved,
        mean_delay_s: if flown.goals > 0 { flown.delay / flown.goals as f64 } else { f64::NAN },
        arrivals: arrivals.iter().map(|a| (a.route, a.time)).collect(),
        half_step: half_step(scenario),
    }
}

fn half_step(scenario: &Scenario) -> f64 {
    0.5 * scenario.performance.acceleration * scenario.sim.decision_step
}

/// The target speeds tried, smallest change from the entry speed first.
fn candidate_speeds(scenario: &Scenario) -> Vec<f64> {
    let p = &scenario.performance;
    let quantum = p.acceleration * scenario.sim.decision_step;
    let mut out = vec![p.speed_initial];
    for k in 1.. {
        let (up, down) = (p.speed_initial + k as f64 * quantum, p.speed_initial - k as f64 * quantum);
        let (up_ok, down_ok) = (up <= p.speed_max, down >= p.speed_min);
        if !up_ok && !down_ok {
            break;
        }
        out.extend(up_ok.then_some(up));
        out.extend(down_ok.then_some(down));
    }
    out
}

/// Flies `arrivals` (scheduled order), arrival `i` steering to `targets[i]`,
/// stopping early once `cutoff` aircraft are lost (the count is then at
/// least `cutoff`: callers only compare it with `cutoff`).
fn fly(
    sim: &mut Simulator,
    scenario: &Scenario,
    arrivals: &[Arrival],
    targets: &[Target],
    cutoff: usize,
) -> Flown {
    sim.reset(arrivals.to_vec()).expect("arrivals of the scenario's own routes");
    // Aircraft ids follow entry order, which holds may change: find each
    // aircraft's arrival by (route, scheduled time).
    let arrival_of =
        |route: usize, scheduled: f64| arrivals.iter().position(|a| a.route == route && a.time == scheduled);
    let target_of = |route: usize, scheduled: f64| arrival_of(route, scheduled).map(|k| targets[k]);
    let mut lost_arrivals = Vec::new();
    let half = half_step(scenario);
    let (mut goals, mut lost, mut delay) = (0, 0, 0.0);
    let goal = scenario.sim.goal_distance;
    let mut scheduled: Vec<(airspace::AircraftId, usize, f64)> = Vec::new();
    while !sim.is_done() && lost < cutoff {
        for k in 0..sim.aircraft().len() {
            let a = &sim.aircraft()[k];
            let Some(target) = target_of(a.route, a.scheduled) else { continue };
            let advisory = towards(a.speed, target.at(sim.time() - a.entered), half);
            sim.advise(k, advisory);
        }
        scheduled.clear();
        scheduled.extend(sim.aircraft().iter().map(|a| (a.id, a.route, a.scheduled)));
        let events = sim.step();
        lost += events.aircraft_lost();
        for id in events.losses.iter().flat_map(|l| l.pair) {
            if let Some(&(_, route, at)) = scheduled.iter().find(|s| s.0 == id) {
                // An aircraft of a three-way loss is in two pairs: list it once.
                if let Some(k) = arrival_of(route, at).filter(|k| !lost_arrivals.contains(k)) {
                    lost_arrivals.push(k);
                }
            }
        }
        for g in &events.goals {
            if let Some(&(_, route, at)) = scheduled.iter().find(|s| s.0 == g.id) {
                let free =
                    (scenario.sector.route(route).length() - goal) / scenario.performance.speed_initial;
                delay += g.time - at - free;
                goals += 1;
            }
        }
    }
    Flown { goals, lost, lost_arrivals, delay }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_routes(text: &str) -> Scenario {
        Scenario::from_toml(text, "hand-built").unwrap()
    }

    #[test]
    fn a_right_angle_crossing_reached_together_is_resolved() {
        // Two aircraft enter at 0, 100 nmi from a 90° crossing on each route
        // (100 nmi of latitude = 1.6667°; of longitude at 41° N, /cos 41°):
        // at one speed they meet there; one speed change resolves it.
        let dlat = 100.0 / 60.0;
        let dlon = dlat / 41f64.to_radians().cos();
        let s = two_routes(&format!(
            "name = \"x\"\n[traffic]\naircraft = 2\n[[routes]]\nid = \"ew\"\nwaypoints = [[41.0, {}], [41.0, {}]]\n[[routes]]\nid = \"sn\"\nwaypoints = [[{}, -94.0], [{}, -94.0]]\n",
            -94.0 - dlon,
            -94.0 + dlon,
            41.0 - dlat,
            41.0 + dlat
        ));
        let plan = plan_episode(&s, 0);
        assert_eq!((plan.score, plan.lost, plan.unresolved), (2, 0, 0), "{plan:?}");
        // The first aircraft keeps the entry speed; the second changes it.
        let v0 = s.performance.speed_initial;
        assert_eq!(plan.targets[0], Target::constant(v0));
        assert_ne!(plan.targets[1].first, v0);
    }

    /// Flying every aircraft by [`Plan::advisory`] gives the plan's own outcome.
    #[test]
    fn the_plans_advisories_fly_the_plan() {
        let s = Scenario::builtin("c").unwrap();
        let plan = plan_episode(&s, 5);
        let mut sim = s.simulator();
        sim.reset(s.arrivals(5)).unwrap();
        let (mut goals, mut lost) = (0, 0);
        while !sim.is_done() {
            for k in 0..sim.aircraft().len() {
                let advisory = plan.advisory(&sim.aircraft()[k], sim.time()).expect("a planned arrival");
                sim.advise(k, advisory);
            }
            let events = sim.step();
            goals += events.goals.len();
            lost += events.aircraft_lost();
        }
        assert_eq!((goals, lost), (plan.score, plan.lost));
    }

    /// Flown through the environment by one [`PlannerPolicy`] a model, the
    /// plan loses what it lost when planned, and is planned once.
    #[test]
    fn the_planner_policy_flies_the_plan_in_the_environment() {
        let s = Scenario::builtin("c").unwrap();
        let plans = PlanCache::default();
        let shared = Arc::new(s.clone());
        let mut env = crate::Env::new(s.clone(), crate::EnvConfig::default()).unwrap();
        let mut policies: Vec<Box<dyn Policy>> = (0..3)
            .map(|_| Box::new(PlannerPolicy::new(shared.clone(), plans.clone())) as Box<dyn Policy>)
            .collect();
        for seed in [5, 6] {
            let record = crate::record_episode(&mut env, &mut policies, seed);
            let plan = plan_episode(&s, seed);
            assert_eq!((record.score(), record.aircraft_lost()), (plan.score, plan.lost), "seed {seed}");
        }
        // Seed 5's plan is dropped once no policy flies it.
        let live = plans.plans.lock().unwrap().values().filter(|w| w.strong_count() > 0).count();
        assert_eq!(live, 1);
    }

    #[test]
    fn a_head_on_pass_in_a_long_zone_is_unresolved() {
        // Head-on on parallel tracks 2 nmi apart for their whole 60 nmi:
        // whatever the speeds, the two pass within 3 nmi of each other.
        let dlon = 1.0 / 41f64.to_radians().cos();
        let off = 2.0 / 60.0;
        let s = two_routes(&format!(
            "name = \"h\"\n[traffic]\naircraft = 2\n[[routes]]\nid = \"e\"\nwaypoints = [[41.0, -94.0], [41.0, {}]]\n[[routes]]\nid = \"w\"\nwaypoints = [[{}, {}], [{}, -94.0]]\n",
            -94.0 + dlon,
            41.0 + off,
            -94.0 + dlon,
            41.0 + off
        ));
        let plan = plan_episode(&s, 0);
        assert_eq!((plan.score, plan.lost, plan.unresolved), (0, 2, 1), "{plan:?}");
    }

    #[test]
    fn candidates_are_on_the_advisory_grid_inside_the_envelope() {
        let a = Scenario::builtin("a").unwrap();
        let c = candidate_speeds(&a);
        let p = a.performance;
        assert_eq!(c[0], p.speed_initial);
        assert!(c.iter().all(|&v| v >= p.speed_min && v <= p.speed_max));
        let q = p.acceleration * a.sim.decision_step;
        assert!(c
            .iter()
            .all(|&v| (((v - p.speed_initial) / q).round() * q - (v - p.speed_initial)).abs() < 1e-9));
        assert!((c[1] - c[0] - q).abs() < 1e-9 && (c[0] - c[2] - q).abs() < 1e-9);
    }
}
