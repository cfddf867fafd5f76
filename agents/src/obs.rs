//! Observations: the paper's ownship and intruder states (section III-A-1),
//! normalised, in flat buffers grouped by model.
//!
//! # Features and their normalisation (the one place they are defined)
//!
//! Ownship row, [`OWNSHIP_FEATURES`](crate::OWNSHIP_FEATURES) = 8 values:
//!
//! | # | value | encoding | range |
//! |---|---|---|---|
//! | 0 | x (easting) | `(x − cx) / h`, `(cx, cy)` the centre and `h` the half-size of the sector's bounding box | [−1, 1] |
//! | 1 | y (northing) | `(y − cy) / h` | [−1, 1] |
//! | 2 | distance to exit along the route | `/ L`, `L` the longest route | [0, 1] |
//! | 3 | true airspeed | `(v − v_min) / (v_max − v_min)` | [0, 1] |
//! | 4 | acceleration | `/ a_max` | {−1, 0, 1} |
//! | 5 | heading (grid, clockwise from north) | `/ 2π` | [0, 1) |
//! | 6 | loss-of-separation distance | `/ R`, `R` the intruder radius (50 nmi) | (0, 1] |
//! | 7 | model id | `m / max(M − 1, 1)` | [0, 1] |
//!
//! Intruder row, [`INTRUDER_FEATURES`](crate::INTRUDER_FEATURES) = 10 values: 0–5 as the ownship's but
//! for the intruder, then
//!
//! | # | value | encoding | range |
//! |---|---|---|---|
//! | 6 | intruder's model id | as 7 above | [0, 1] |
//! | 7 | distance ownship–intruder | `/ R` | [0, 1] |
//! | 8 | ownship's distance to the pair's meeting point, along its route | `/ L`; −1 when both fly the same path (no meeting point) | {−1} ∪ [0, 1] |
//! | 9 | intruder's distance to that point | as 8 | {−1} ∪ [0, 1] |
//!
//! An aircraft's intruders are chosen by [`IntruderRule`]: under the paper's
//! rule, the aircraft within `R` that fly the same path (same route, or a
//! stretch shared after a merge) or whose route meets the ownship's ahead of
//! both ([`airspace::Sector::relation`]); under ours ([`IntruderRule::Reachable`], the
//! default) also every aircraft close enough to lose separation before the
//! next decision (within `S + 2·v_max·Δt`), such as one just past the
//! crossing while the pair still close. For those, features 8 and 9 are the
//! signed distances to the pair's nearest meeting point (negative once
//! passed), or 1 when their routes never meet. Nearest first, at most
//! [`crate::EnvConfig::max_intruders`].
//!
//! Under the zones rule ([`IntruderRule::Zones`]) the meeting *point* gives
//! way to the pair's **conflict zone** ([`airspace::zones`], built at the
//! reach `S + 2·v_max·Δt`): an aircraft within `R` is an intruder when it
//! flies the same route or when the routes have a zone that neither aircraft
//! has passed the end of. Features 8 and 9 then say, for each aircraft, how
//! far it is from entering the zone (`(z₀ − s) / L`, positive) or, once in
//! it, how far it still has to fly to leave it (`−(z₁ − s) / L`, negative);
//! on the same route both are −1, as under the paper's rule.
//!
//! With the reachable and the zones rules no loss of separation (exact
//! detection) can happen between two aircraft that were not each other's
//! intruders at the last decision: they were farther apart than the
//! separation plus the most the pair can close in a step (two aircraft that
//! close are inside one zone together: each is within the reach of the
//! other's route).

use crate::rows::{index, ObsRows};
use airspace::zones::ConflictZones;
use airspace::{Aircraft, AircraftId, Performance, Relation, Sector, Simulator};
use glam::DVec2;
use scenarios::Scenario;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// The default intruder radius, m (50 nmi).
pub const INTRUDER_RADIUS: f64 = 50.0 * 1852.0;
/// Meeting-point distance of two aircraft on the same path.
pub const SAME_PATH: f32 = -1.0;
/// Meeting-point distance of two aircraft whose routes never meet.
pub const NEVER_MEET: f32 = 1.0;

/// Indices of the features in a row (the tables above): the kinematic ones
/// (0–5) are the same in ownship and intruder rows.
pub mod feature {
    /// Easting.
    pub const X: usize = 0;
    /// Northing.
    pub const Y: usize = 1;
    /// Distance to the exit along the route.
    pub const TO_EXIT: usize = 2;
    /// True airspeed.
    pub const SPEED: usize = 3;
    /// Acceleration (−1, 0 or 1).
    pub const ACCELERATION: usize = 4;
    /// Heading.
    pub const HEADING: usize = 5;
    /// Ownship row: the loss-of-separation distance.
    pub const LOS_DISTANCE: usize = 6;
    /// Ownship row: its model id.
    pub const MODEL: usize = 7;
    /// Intruder row: the intruder's model id.
    pub const INTRUDER_MODEL: usize = 6;
    /// Intruder row: the ownship–intruder distance.
    pub const DISTANCE: usize = 7;
    /// Intruder row: the ownship's distance to the pair's meeting point.
    pub const OWN_TO_MEETING: usize = 8;
    /// Intruder row: the intruder's distance to that point.
    pub const INTRUDER_TO_MEETING: usize = 9;
}

/// The kinematic features (0–5) of a row, decoded to SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Planar position, m.
    pub position: DVec2,
    /// Distance to the exit along the route, m.
    pub to_exit: f64,
    /// True airspeed, m/s.
    pub speed: f64,
    /// Sign of the acceleration: −1, 0 or 1.
    pub acceleration: f32,
    /// Grid heading, radians clockwise from north.
    pub heading: f64,
}

impl Kinematics {
    /// The unit vector along the heading.
    pub fn direction(&self) -> DVec2 {
        DVec2::new(self.heading.sin(), self.heading.cos())
    }

    /// The velocity, m/s.
    pub fn velocity(&self) -> DVec2 {
        self.direction() * self.speed
    }
}

/// Which aircraft an ownship observes as intruders (see the module docs).
#[derive(strum::IntoStaticStr, strum::EnumString, strum::VariantArray)]
#[strum(serialize_all = "kebab-case")]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IntruderRule {
    /// The paper's: same path or routes meeting ahead of both, within `R`.
    Paper,
    /// The paper's, plus every aircraft that could lose separation with the
    /// ownship before the next decision. Ours.
    #[default]
    Reachable,
    /// Conflict zones ([`airspace::zones`]): the same route, or a zone of
    /// the two routes (where they are within the reach of each other) that
    /// neither aircraft has passed the end of. For real route networks:
    /// shallow convergences, corridors side by side, shared fixes.
    Zones,
}

impl IntruderRule {
    /// The name used in flags and reports.
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// The constants that map physical values to features (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    /// Centre of the sector's bounding box, m.
    pub centre: DVec2,
    /// Half the larger side of that box, m.
    pub half_size: f64,
    /// Longest route, m.
    pub max_route_length: f64,
    /// Envelope used for speeds and accelerations.
    pub performance: Performance,
    /// Intruder radius, m.
    pub intruder_radius: f64,
    /// Loss-of-separation distance, m.
    pub separation: f64,
    /// Number of models.
    pub models: usize,
}

impl Normalisation {
    /// The constants for `scenario`'s sector, envelope and separation (its
    /// [`airspace::SimConfig`], the separation's one home: this is a copy for
    /// the policies, which see only observations), with `intruder_radius` (m)
    /// and `models` reward functions.
    pub fn new(scenario: &Scenario, intruder_radius: f64, models: usize) -> Self {
        let sector = &scenario.sector;
        let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
        for p in sector.routes().iter().flat_map(|r| r.waypoints()) {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let max_route_length = sector.routes().iter().map(|r| r.length()).fold(0.0, f64::max);
        Self {
            centre: (lo + hi) / 2.0,
            half_size: ((hi - lo).max_element() / 2.0).max(1.0),
            max_route_length,
            performance: scenario.performance,
            intruder_radius,
            separation: scenario.sim.separation,
            models,
        }
    }

    /// Encoded model id.
    pub fn model(&self, m: usize) -> f32 {
        to_f32(m as f64 / (self.models.max(2) - 1) as f64)
    }

    /// Decodes an encoded speed feature back to m/s.
    pub fn speed(&self, feature: f32) -> f64 {
        let p = &self.performance;
        p.speed_min + feature as f64 * (p.speed_max - p.speed_min)
    }

    /// Decodes encoded position features (0 and 1) back to planar metres.
    pub fn position(&self, x: f32, y: f32) -> DVec2 {
        self.centre + DVec2::new(x as f64, y as f64) * self.half_size
    }

    /// Decodes an encoded route-distance feature back to metres.
    pub fn route_distance(&self, feature: f32) -> f64 {
        feature as f64 * self.max_route_length
    }

    /// Decodes an encoded heading feature back to radians.
    pub fn heading(&self, feature: f32) -> f64 {
        feature as f64 * TAU
    }

    /// The kinematic features of an ownship or intruder row, decoded.
    pub fn kinematics_of(&self, row: &[f32]) -> Kinematics {
        use feature::*;
        Kinematics {
            position: self.position(row[X], row[Y]),
            to_exit: self.route_distance(row[TO_EXIT]),
            speed: self.speed(row[SPEED]),
            acceleration: row[ACCELERATION].signum() * (row[ACCELERATION] != 0.0) as u8 as f32,
            heading: self.heading(row[HEADING]),
        }
    }

    /// Decodes an encoded ownship–intruder distance back to metres.
    pub fn intruder_distance(&self, feature: f32) -> f64 {
        feature as f64 * self.intruder_radius
    }

    fn kinematics(&self, sector: &Sector, a: &Aircraft, out: &mut Vec<f32>) {
        let route = sector.route(a.route);
        let p = route.position_at(a.along);
        let perf = &self.performance;
        out.extend_from_slice(&[
            to_f32((p.x - self.centre.x) / self.half_size),
            to_f32((p.y - self.centre.y) / self.half_size),
            to_f32(route.remaining(a.along) / self.max_route_length),
            to_f32((a.speed - perf.speed_min) / (perf.speed_max - perf.speed_min)),
            to_f32(a.acceleration() / perf.acceleration),
            to_f32(route.heading_at(a.along) / TAU),
        ]);
    }
}

/// One model's agents at one step, in flat buffers ready for batched inference.
///
/// Row `k` of [`ModelBatch::rows`] is agent `agents[k]`; intruder row `r`
/// describes aircraft `intruder_ids[r]`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelBatch {
    /// Which model (reward function) these agents follow.
    pub model: usize,
    /// The agents, in the order of the rows.
    pub agents: Vec<AircraftId>,
    /// Index of each agent in the simulator's aircraft list at this step.
    pub sim_index: Vec<u32>,
    /// The agents' observation rows.
    pub rows: ObsRows,
    /// The aircraft each intruder row describes.
    pub intruder_ids: Vec<AircraftId>,
    /// Simulator index of each intruder row's aircraft.
    pub intruder_sim_index: Vec<u32>,
    /// The episode's seed (its traffic is `scenario.arrivals(episode)`).
    pub episode: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Each agent as the simulator flies it (route, schedule, speed), in the
    /// order of the rows: privileged, for centralised references that plan
    /// from the episode's whole traffic ([`crate::planner::PlannerPolicy`]);
    /// no learned policy reads it.
    pub aircraft: Vec<Aircraft>,
}

impl ModelBatch {
    /// Number of agents.
    pub fn len(&self) -> usize {
        self.agents.len()
    }

    /// Whether there are no agents.
    pub fn is_empty(&self) -> bool {
        self.agents.is_empty()
    }

    fn clear(&mut self, model: usize) {
        self.model = model;
        self.agents.clear();
        self.sim_index.clear();
        self.rows.clear();
        self.intruder_ids.clear();
        self.intruder_sim_index.clear();
        self.aircraft.clear();
    }
}

/// Every agent's observation at one step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observation {
    /// One batch per model, indexed by model id (empty batches included).
    pub groups: Vec<ModelBatch>,
    /// Constants to decode the features.
    pub norm: Option<Normalisation>,
    /// Distance to each aircraft's closest intruder, m, by simulator index.
    pub closest: Vec<Option<f64>>,
    /// Simulated time, s.
    pub time: f64,
}

impl Observation {
    /// Number of agents over all models.
    pub fn agents(&self) -> usize {
        self.groups.iter().map(ModelBatch::len).sum()
    }
}

/// Who sees whom: an [`IntruderRule`] with the constants it needs for one
/// sector (the reach, and the conflict zones under the zones rule). The one
/// place the rule is decided, for observations and for `eval`'s warning times.
#[derive(Debug, Clone)]
pub struct Visibility {
    rule: IntruderRule,
    /// The separation plus the most a pair can close in one decision step, m.
    reach: f64,
    zones: Option<ConflictZones>,
}

impl Visibility {
    /// The rule on a sector flown at `separation` (m) with decisions every
    /// `decision_step` (s) by aircraft of at most `speed_max` (m/s).
    pub fn new(
        rule: IntruderRule,
        sector: &Sector,
        separation: f64,
        decision_step: f64,
        speed_max: f64,
    ) -> Self {
        let reach = separation + 2.0 * speed_max * decision_step;
        let zones = (rule == IntruderRule::Zones).then(|| ConflictZones::new(sector.routes(), reach));
        Self { rule, reach, zones }
    }

    /// The rule.
    pub fn rule(&self) -> IntruderRule {
        self.rule
    }

    /// Whether `other`, at squared distance `d2` (m²) from `own` and within
    /// the intruder radius, is `own`'s intruder, with its features 8 and 9
    /// (the module docs; `longest` is the longest route, m).
    pub fn features(
        &self,
        sector: &Sector,
        own: &Aircraft,
        other: &Aircraft,
        d2: f64,
        longest: f64,
    ) -> Option<(f32, f32)> {
        if let Some(zones) = &self.zones {
            return zone_features(zones, own, other, longest);
        }
        let scaled =
            |m: &airspace::Meeting| (to_f32(m.distance[0] / longest), to_f32(m.distance[1] / longest));
        match sector.relation(own.route, own.along, other.route, other.along) {
            Relation::SamePath => Some((SAME_PATH, SAME_PATH)),
            Relation::Ahead(m) => Some(scaled(&m)),
            // Only pairs within reach pay for the search of a passed meeting point.
            Relation::Apart if self.rule == IntruderRule::Paper || d2 >= self.reach * self.reach => None,
            Relation::Apart => Some(
                sector
                    .nearest_meeting(own.route, own.along, other.route, other.along)
                    .map_or((NEVER_MEET, NEVER_MEET), |m| scaled(&m)),
            ),
        }
    }
}

/// Reused scratch for encoding.
#[derive(Debug, Clone, Default)]
pub(crate) struct Encoder {
    candidates: Vec<(f64, u32, f32, f32)>,
    positions: Vec<DVec2>,
}

impl Encoder {
    /// Encodes the simulator's aircraft into `obs` (the batches' `episode`
    /// is the caller's to set); `model_of` gives each aircraft's model.
    pub(crate) fn encode(
        &mut self,
        sim: &Simulator,
        norm: &Normalisation,
        max_intruders: usize,
        visibility: &Visibility,
        model_of: impl Fn(AircraftId) -> usize,
        obs: &mut Observation,
    ) {
        let sector = sim.sector();
        let aircraft = sim.aircraft();
        obs.groups.resize_with(norm.models, ModelBatch::default);
        for (m, g) in obs.groups.iter_mut().enumerate() {
            g.clear(m);
            g.time = sim.time();
        }
        obs.norm = Some(*norm);
        obs.time = sim.time();
        obs.closest.clear();
        self.positions.clear();
        self.positions.extend((0..aircraft.len()).map(|i| sim.position(i)));
        let radius2 = norm.intruder_radius * norm.intruder_radius;
        for (i, own) in aircraft.iter().enumerate() {
            let m = model_of(own.id);
            let g = &mut obs.groups[m];
            g.agents.push(own.id);
            g.sim_index.push(index(i));
            g.aircraft.push(*own);
            norm.kinematics(sector, own, &mut g.rows.own);
            g.rows.own.push(to_f32(norm.separation / norm.intruder_radius));
            g.rows.own.push(norm.model(m));

            self.candidates.clear();
            let p = self.positions[i];
            for (j, other) in aircraft.iter().enumerate() {
                if j == i {
                    continue;
                }
                let d2 = p.distance_squared(self.positions[j]);
                if d2 > radius2 {
                    continue;
                }
                let Some((d_own, d_int)) = visibility.features(sector, own, other, d2, norm.max_route_length)
                else {
                    continue;
                };
                self.candidates.push((d2.sqrt(), index(j), d_own, d_int));
            }
            self.candidates.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            self.candidates.truncate(max_intruders);
            obs.closest.push(self.candidates.first().map(|c| c.0));
            for &(d, j, d_own, d_int) in &self.candidates {
                let other = &aircraft[j as usize];
                norm.kinematics(sector, other, &mut g.rows.intruders);
                g.rows.intruders.extend_from_slice(&[
                    norm.model(model_of(other.id)),
                    to_f32(d / norm.intruder_radius),
                    d_own,
                    d_int,
                ]);
                g.intruder_ids.push(other.id);
                g.intruder_sim_index.push(j);
            }
            g.rows.end_ownship();
        }
    }
}

/// Features 8 and 9 of `other` seen from `own` under the zones rule, or
/// `None` when it is not an intruder (see the module docs).
fn zone_features(
    zones: &ConflictZones,
    own: &Aircraft,
    other: &Aircraft,
    longest: f64,
) -> Option<(f32, f32)> {
    // In trail on one route: the paper's marker, which no zone distance takes
    // (a trail and a crossing call for different actions; with the rest of
    // the route as the zone instead, seed 1 on `us-midwest-shared`
    // collapsed: `docs/real-airspace.md`).
    if own.route == other.route {
        return Some((SAME_PATH, SAME_PATH));
    }
    let z = zones.ahead(own.route, own.along, other.route, other.along)?;
    let enter_or_leave = |[start, end]: [f64; 2], s: f64| {
        to_f32(if s < start { (start - s) / longest } else { -(end - s) / longest })
    };
    Some((enter_or_leave(z.along[0], own.along), enter_or_leave(z.along[1], other.along)))
}

/// A feature or reward value as the networks take it: f64 → f32 rounds to
/// the nearest f32 (the values are O(1); nothing is truncated).
#[allow(clippy::cast_possible_truncation)]
pub(crate) fn to_f32(x: f64) -> f32 {
    x as f32
}
