//! The simulator: advances every aircraft by one decision step and reports
//! what happened inside it.
//!
//! # Step semantics
//!
//! - Aircraft fly their routes at their current speed, which moves towards the
//!   advisory's target at the type's acceleration and stops there.
//! - Every loss of separation inside the step is found exactly (see
//!   [`crate::separation`]) and events are resolved in time order: an aircraft
//!   ends at its first loss of separation or at its goal (within the goal
//!   distance of its exit), whichever comes first, and takes part in nothing
//!   after that. Both aircraft of a loss end. Ended aircraft are removed at
//!   the end of the step.
//! - Arrivals enter at the first decision step at or after their scheduled
//!   time, since agents act only at steps. **An arrival whose entry point is
//!   within the separation distance of an airborne aircraft is held** at the
//!   sector boundary, in order, until a later step finds its entry clear: it is
//!   never created in conflict, and never dropped, so an episode still flies
//!   all its aircraft. The hold shows as `entered − scheduled`.

use crate::arrivals::Arrival;
use crate::broadphase::{Aabb, BroadPhase};
use crate::error::SimError;
use crate::geo::heading_of;
use crate::performance::{Performance, SpeedAdvisory};
use crate::route::Route;
use crate::sector::Sector;
use crate::separation::{encounter, Motion};
use crate::units::nmi;
use glam::DVec2;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::Arc;

/// Simulator settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Time between two decisions, s (the paper: 12 s).
    pub decision_step: f64,
    /// Loss of separation below this distance, m (the paper: 3 nmi).
    pub separation: f64,
    /// An aircraft this close to its exit along its route has reached its goal, m (5 nmi).
    pub goal_distance: f64,
    /// How candidate pairs are found.
    pub broad_phase: BroadPhase,
    /// Which losses of separation count.
    #[serde(default)]
    pub los_detection: LosDetection,
}

/// Which losses of separation the simulator counts (and ends aircraft for).
///
/// A counting convention, named so that every figure can say which one it
/// uses (see `docs/conventions.md`).
#[derive(strum::IntoStaticStr, strum::EnumString, strum::VariantArray)]
#[strum(serialize_all = "kebab-case")]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LosDetection {
    /// Every pair, at the exact first instant inside the step that they come
    /// closer than the separation distance. Physically right; ours.
    #[default]
    Exact,
    /// The paper's authors' check: only at the decision instants (the step's
    /// end), and only between an aircraft and its intruders (same path, or
    /// routes meeting ahead of both: [`Sector::relation`]). Passages that
    /// dip below the distance between two instants, or between aircraft past
    /// their meeting point, are not counted.
    IntrudersAtSteps,
}

impl LosDetection {
    /// The name used in files, flags and reports.
    pub fn name(self) -> &'static str {
        self.into()
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            decision_step: 12.0,
            separation: nmi(3.0),
            goal_distance: nmi(5.0),
            broad_phase: BroadPhase::default(),
            los_detection: LosDetection::Exact,
        }
    }
}

impl SimConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SimError> {
        for (field, value) in [
            ("decision_step", self.decision_step),
            ("separation", self.separation),
            ("goal_distance", self.goal_distance),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::NotPositive { field, value });
            }
        }
        Ok(())
    }
}

/// An aircraft's identity, stable for its life and unique in an episode
/// (numbered from 0 in order of entry).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct AircraftId(pub u32);

/// An airborne aircraft.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aircraft {
    /// Identity.
    pub id: AircraftId,
    /// Route index in the sector.
    pub route: usize,
    /// Along-track distance from the route's entry, m.
    pub along: f64,
    /// True airspeed, m/s.
    pub speed: f64,
    /// Speed the aircraft is changing to, m/s.
    pub target_speed: f64,
    /// Envelope.
    pub performance: Performance,
    /// Scheduled entry time, s.
    pub scheduled: f64,
    /// Actual entry time, s.
    pub entered: f64,
}

impl Aircraft {
    /// Signed longitudinal acceleration now: −a, 0 or +a, m/s².
    pub fn acceleration(&self) -> f64 {
        let a = self.performance.acceleration;
        match self.target_speed.total_cmp(&self.speed) {
            std::cmp::Ordering::Greater => a,
            std::cmp::Ordering::Less => -a,
            std::cmp::Ordering::Equal => 0.0,
        }
    }
}

/// A loss of separation between two aircraft.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossOfSeparation {
    /// The pair, lower id first.
    pub pair: [AircraftId; 2],
    /// When separation was first lost, s from the episode start.
    pub time: f64,
    /// Their closest distance within the step, m.
    pub min_distance: f64,
    /// When that was, s.
    pub min_time: f64,
}

impl LossOfSeparation {
    /// How many aircraft `losses` ended, each once whatever the number of
    /// its pairs (a three-way loss is two or three pairs of three aircraft).
    pub fn aircraft_in(losses: &[LossOfSeparation]) -> usize {
        let ids = || losses.iter().flat_map(|l| l.pair);
        ids().enumerate().filter(|&(k, id)| !ids().take(k).any(|seen| seen == id)).count()
    }
}

/// An aircraft that reached its goal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// The aircraft.
    pub id: AircraftId,
    /// When it came within the goal distance of its exit, s from the episode start.
    pub time: f64,
}

/// What happened in one step (or at reset).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepEvents {
    /// Losses of separation, in time order. An aircraft lost at an instant
    /// is in every pair that lost separation at that instant (a three-way
    /// loss is two or three pairs): count aircraft with
    /// [`StepEvents::aircraft_lost`].
    pub losses: Vec<LossOfSeparation>,
    /// Goals, in time order.
    pub goals: Vec<Goal>,
    /// Aircraft that entered at the end of the step.
    pub entered: Vec<AircraftId>,
}

impl StepEvents {
    /// How many aircraft the step's losses ended (each once, whatever the
    /// number of its pairs).
    pub fn aircraft_lost(&self) -> usize {
        LossOfSeparation::aircraft_in(&self.losses)
    }

    fn clear(&mut self) {
        self.losses.clear();
        self.goals.clear();
        self.entered.clear();
    }
}

/// Buffers reused across steps so that a step does not allocate.
#[derive(Debug, Clone, Default)]
struct Scratch {
    motions: Vec<Motion>,
    spans: Vec<(u32, u32)>,
    plans: Vec<Plan>,
    boxes: Vec<Aabb>,
    order: Vec<u32>,
    pairs: Vec<(u32, u32)>,
    losses: Vec<(f64, u32, u32, f64, f64)>,
    ended: Vec<f64>,
    /// Whether `ended` is a loss's instant (not a goal's).
    lost: Vec<bool>,
    times: Vec<f64>,
}

/// One aircraft's flight over a step.
#[derive(Debug, Clone, Copy, Default)]
struct Plan {
    /// When it stops flying in this step: its goal time, or the step length.
    end: f64,
    goal: bool,
    along: f64,
    speed: f64,
}

/// The airspace in motion.
#[derive(Debug, Clone)]
pub struct Simulator {
    sector: Arc<Sector>,
    config: SimConfig,
    steps: u64,
    aircraft: Vec<Aircraft>,
    pending: VecDeque<Arrival>,
    next_id: u32,
    events: StepEvents,
    scratch: Scratch,
}

impl Simulator {
    /// A simulator over `sector`, empty until [`Simulator::reset`] or [`Simulator::spawn`].
    pub fn new(sector: Arc<Sector>, config: SimConfig) -> Result<Self, SimError> {
        config.validate()?;
        Ok(Self {
            sector,
            config,
            steps: 0,
            aircraft: Vec::new(),
            pending: VecDeque::new(),
            next_id: 0,
            events: StepEvents::default(),
            scratch: Scratch::default(),
        })
    }

    /// Starts an episode at time 0 with these arrivals; the ones due at 0 enter now.
    pub fn reset(&mut self, mut arrivals: Vec<Arrival>) -> Result<&StepEvents, SimError> {
        if let Some(bad) = arrivals.iter().find(|a| a.route >= self.sector.routes().len()) {
            return Err(SimError::NoSuchRoute(bad.route));
        }
        arrivals.sort_by(|a, b| a.time.total_cmp(&b.time));
        self.steps = 0;
        self.aircraft.clear();
        self.pending = arrivals.into();
        self.next_id = 0;
        self.events.clear();
        self.admit_arrivals();
        Ok(&self.events)
    }

    /// Places an aircraft directly (tests, what-if studies): on `route` at
    /// along-track `along`, flying at `speed` and holding it.
    pub fn spawn(
        &mut self,
        route: usize,
        along: f64,
        speed: f64,
        performance: Performance,
    ) -> Result<AircraftId, SimError> {
        let r = self.sector.routes().get(route).ok_or(SimError::NoSuchRoute(route))?;
        let ok_speed = speed.is_finite() && (performance.speed_min..=performance.speed_max).contains(&speed);
        if !(along.is_finite() && (0.0..r.length()).contains(&along) && ok_speed) {
            return Err(SimError::BadPlacement { route, along, speed });
        }
        let now = self.time();
        Ok(self.create(route, along, speed, performance, now))
    }

    fn create(
        &mut self,
        route: usize,
        along: f64,
        speed: f64,
        performance: Performance,
        scheduled: f64,
    ) -> AircraftId {
        let id = AircraftId(self.next_id);
        self.next_id += 1;
        self.aircraft.push(Aircraft {
            id,
            route,
            along,
            speed,
            target_speed: speed,
            performance,
            scheduled,
            entered: self.time(),
        });
        id
    }

    /// The settings.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The sector.
    pub fn sector(&self) -> &Sector {
        &self.sector
    }

    /// The sector, shared.
    pub fn sector_arc(&self) -> &Arc<Sector> {
        &self.sector
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.config.decision_step
    }

    /// Decision steps flown since the reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The airborne aircraft, in increasing id order.
    pub fn aircraft(&self) -> &[Aircraft] {
        &self.aircraft
    }

    /// The index in [`Simulator::aircraft`] of an airborne aircraft.
    pub fn index_of(&self, id: AircraftId) -> Option<usize> {
        self.aircraft.binary_search_by_key(&id, |a| a.id).ok()
    }

    /// Arrivals not yet entered (scheduled later, or held at the entry).
    pub fn pending(&self) -> impl ExactSizeIterator<Item = &Arrival> {
        self.pending.iter()
    }

    /// Whether the episode is over: nobody airborne and nobody to come.
    pub fn is_done(&self) -> bool {
        self.aircraft.is_empty() && self.pending.is_empty()
    }

    /// The events of the last step or reset.
    pub fn events(&self) -> &StepEvents {
        &self.events
    }

    /// Position of airborne aircraft `index`.
    pub fn position(&self, index: usize) -> DVec2 {
        let a = &self.aircraft[index];
        self.sector.route(a.route).position_at(a.along)
    }

    /// Grid heading of airborne aircraft `index`, radians clockwise from north.
    pub fn heading(&self, index: usize) -> f64 {
        let a = &self.aircraft[index];
        heading_of(self.sector.route(a.route).direction_at(a.along))
    }

    /// Gives airborne aircraft `index` a speed advisory, applied from now on.
    pub fn advise(&mut self, index: usize, advisory: SpeedAdvisory) {
        let a = &mut self.aircraft[index];
        a.target_speed = a.performance.target(advisory, a.speed);
    }

    /// Flies one decision step and returns what happened.
    pub fn step(&mut self) -> &StepEvents {
        self.events.clear();
        let dt = self.config.decision_step;
        let half = 0.5 * self.config.separation;
        let t0 = self.time();
        let s = &mut self.scratch;
        s.motions.clear();
        s.spans.clear();
        s.plans.clear();
        s.boxes.clear();
        for a in &self.aircraft {
            let route = self.sector.route(a.route);
            let start = u32::try_from(s.motions.len()).expect("a few motions per aircraft");
            let plan = plan_step(route, a, dt, self.config.goal_distance, &mut s.times, &mut s.motions);
            let mut bounds = Aabb::EMPTY;
            for m in &s.motions[start as usize..] {
                bounds.add(m.position);
                bounds.add(m.position_at(m.t1));
            }
            s.spans.push((start, u32::try_from(s.motions.len()).expect("a few motions per aircraft")));
            s.plans.push(plan);
            s.boxes.push(bounds.grown(half));
        }

        self.config.broad_phase.pairs(&s.boxes, &mut s.order, &mut s.pairs);
        s.losses.clear();
        match self.config.los_detection {
            LosDetection::Exact => {
                for &(i, j) in &s.pairs {
                    let (si, sj) = (s.spans[i as usize], s.spans[j as usize]);
                    let mi = &s.motions[si.0 as usize..si.1 as usize];
                    let mj = &s.motions[sj.0 as usize..sj.1 as usize];
                    if let Some(e) = encounter(mi, mj, self.config.separation) {
                        if let Some(t) = e.loss {
                            s.losses.push((t, i, j, e.min_distance, e.min_time));
                        }
                    }
                }
            }
            LosDetection::IntrudersAtSteps => {
                // Boxes cover the whole step grown by half the distance, so
                // every pair closer than it at the step's end is a candidate.
                for &(i, j) in &s.pairs {
                    let (pi, pj) = (s.plans[i as usize], s.plans[j as usize]);
                    if pi.goal || pj.goal {
                        continue;
                    }
                    let (ai, aj) = (&self.aircraft[i as usize], &self.aircraft[j as usize]);
                    let xi = self.sector.route(ai.route).position_at(pi.along);
                    let xj = self.sector.route(aj.route).position_at(pj.along);
                    let d = xi.distance(xj);
                    if d < self.config.separation
                        && self.sector.relation(ai.route, pi.along, aj.route, pj.along).is_intruder()
                    {
                        s.losses.push((dt, i, j, d, dt));
                    }
                }
            }
        }
        // Resolve in time order (ties by the pair), so results do not depend on the broad phase.
        s.losses.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        s.ended.clear();
        s.ended.extend(s.plans.iter().map(|p| if p.goal { p.end } else { f64::INFINITY }));
        // A pair counts if neither aircraft had ended before its instant:
        // aircraft lost at the same instant all count (the paper's check
        // finds every loss at the step's end; a three-way loss ends all three).
        s.lost.clear();
        s.lost.resize(s.plans.len(), false);
        for &(t, i, j, min_distance, min_time) in &s.losses {
            let (i, j) = (i as usize, j as usize);
            let open = |k: usize| t < s.ended[k] || (s.lost[k] && t == s.ended[k]);
            if open(i) && open(j) {
                s.ended[i] = t;
                s.ended[j] = t;
                s.lost[i] = true;
                s.lost[j] = true;
                self.events.losses.push(LossOfSeparation {
                    pair: [self.aircraft[i].id, self.aircraft[j].id],
                    time: t0 + t,
                    min_distance,
                    min_time: t0 + min_time,
                });
            }
        }
        for (i, p) in s.plans.iter().enumerate() {
            if p.goal && s.ended[i] == p.end {
                self.events.goals.push(Goal { id: self.aircraft[i].id, time: t0 + p.end });
            }
        }
        self.events.goals.sort_by(|a, b| a.time.total_cmp(&b.time).then(a.id.cmp(&b.id)));

        let mut k = 0;
        self.aircraft.retain_mut(|a| {
            let (plan, ended) = (s.plans[k], s.ended[k]);
            k += 1;
            a.along = plan.along;
            a.speed = plan.speed;
            ended.is_infinite()
        });
        self.steps += 1;
        self.admit_arrivals();
        &self.events
    }

    /// Lets in every due arrival whose entry is clear, in schedule order.
    fn admit_arrivals(&mut self) {
        let now = self.time();
        let mut i = 0;
        while i < self.pending.len() && self.pending[i].time <= now {
            let arrival = self.pending[i];
            let entry = self.sector.route(arrival.route).entry();
            let sector = &self.sector;
            let blocked = self
                .aircraft
                .iter()
                .any(|a| sector.route(a.route).position_at(a.along).distance(entry) < self.config.separation);
            if blocked {
                i += 1;
            } else {
                self.pending.remove(i);
                let p = arrival.performance;
                let id = self.create(arrival.route, 0.0, p.speed_initial, p, arrival.time);
                self.events.entered.push(id);
            }
        }
    }
}

/// Along-track kinematics of one aircraft over a step: constant acceleration
/// until the target speed, then constant speed.
#[derive(Debug, Clone, Copy)]
struct AlongTrack {
    s0: f64,
    v0: f64,
    acc: f64,
    /// When the target speed is reached (or the step's end).
    t_acc: f64,
}

impl AlongTrack {
    fn new(a: &Aircraft, dt: f64) -> Self {
        let acc = a.acceleration();
        let t_acc = if acc == 0.0 { 0.0 } else { ((a.target_speed - a.speed) / acc).min(dt) };
        Self { s0: a.along, v0: a.speed, acc, t_acc }
    }

    fn speed(&self, t: f64) -> f64 {
        self.v0 + self.acc * t.min(self.t_acc)
    }

    fn along(&self, t: f64) -> f64 {
        let ta = t.min(self.t_acc);
        self.s0 + self.v0 * ta + 0.5 * self.acc * ta * ta + self.speed(ta) * (t - ta)
    }

    /// When along-track `s` (ahead of `s0`) is reached.
    fn time_to(&self, s: f64) -> f64 {
        let s_acc = self.along(self.t_acc);
        if s <= s_acc && self.acc != 0.0 {
            // Root of s0 + v0·t + acc·t²/2 = s, in the form that stays exact for small acc.
            let d = s - self.s0;
            2.0 * d / (self.v0 + (self.v0 * self.v0 + 2.0 * self.acc * d).max(0.0).sqrt())
        } else {
            self.t_acc + (s - s_acc) / self.speed(self.t_acc)
        }
    }
}

/// Plans one aircraft's step: appends its motion pieces and returns where it ends.
fn plan_step(
    route: &Route,
    a: &Aircraft,
    dt: f64,
    goal_distance: f64,
    times: &mut Vec<f64>,
    out: &mut Vec<Motion>,
) -> Plan {
    let k = AlongTrack::new(a, dt);
    let goal_along = route.length() - goal_distance;
    let (end, goal) =
        if k.along(dt) >= goal_along { (k.time_to(goal_along).clamp(0.0, dt), true) } else { (dt, false) };
    times.clear();
    times.push(0.0);
    if k.t_acc > 0.0 && k.t_acc < end {
        times.push(k.t_acc);
    }
    let s_end = k.along(end);
    for &w in route.waypoint_distances() {
        if w > a.along && w < s_end {
            times.push(k.time_to(w));
        }
    }
    times.push(end);
    times.sort_unstable_by(f64::total_cmp);
    times.dedup();
    for w in times.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        let seg = route.segment_at(k.along(0.5 * (t0 + t1)));
        let dir = route.segment_direction(seg);
        let acc = if t0 < k.t_acc { k.acc } else { 0.0 };
        out.push(Motion {
            t0,
            t1,
            position: route.position_on(seg, k.along(t0)),
            velocity: dir * k.speed(t0),
            acceleration: dir * acc,
        });
    }
    if times.len() == 1 {
        // Goal at the very start of the step: a point in time.
        let seg = route.segment_at(a.along);
        out.push(Motion {
            t0: 0.0,
            t1: 0.0,
            position: route.position_on(seg, a.along),
            velocity: DVec2::ZERO,
            acceleration: DVec2::ZERO,
        });
    }
    // Once the target is reached, snap to it so rounding never leaves the envelope.
    let speed = if k.t_acc < dt {
        a.target_speed
    } else {
        k.speed(dt).clamp(a.performance.speed_min, a.performance.speed_max)
    };
    Plan { end, goal, along: k.along(end), speed }
}
