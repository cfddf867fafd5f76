//! The `Policy` trait that learned and classical controllers share, and the
//! baselines: Random, Hold and a rule-based controller.

use crate::obs::{feature, ModelBatch, Normalisation, NEVER_MEET, SAME_PATH};
use crate::rows::OWNSHIP_FEATURES;
use airspace::SpeedAdvisory;
use rand::{Rng, RngCore};

/// Chooses advisories for one model's agents from their observations.
pub trait Policy: Send {
    /// A short name for reports.
    fn name(&self) -> String;

    /// Writes one advisory per agent of `batch` into `actions` (same length),
    /// and, when `probs` is given and the policy has one, the distribution
    /// each was drawn from. Returns whether it wrote `probs`.
    fn act(
        &mut self,
        batch: &ModelBatch,
        norm: &Normalisation,
        rng: &mut dyn RngCore,
        actions: &mut [SpeedAdvisory],
        probs: Option<&mut [[f32; 3]]>,
    ) -> bool;

    /// After [`Policy::act`] on `batch`: the policy's prediction of each
    /// intruder's action distribution, one per intruder row of `batch`, if it
    /// makes one (MAASA's intent head). Returns whether it wrote `out`.
    fn predicted_intent(&self, _batch: &ModelBatch, _out: &mut Vec<[f32; 3]>) -> bool {
        false
    }

    /// After [`Policy::act`]: for a shielded policy ([`crate::Shield`]),
    /// whether each agent's advisory was the fallback's in place of the one
    /// proposed. Returns whether it wrote `out` (one flag per agent).
    fn overridden(&self, _out: &mut Vec<bool>) -> bool {
        false
    }

    /// For a shielded policy ([`crate::Shield`]): the decisions it took and
    /// the advisories its shield overrode since the last call.
    fn take_shield_counts(&mut self) -> Option<(u64, u64)> {
        None
    }
}

/// Uniformly random advisories, as the paper's random agent.
#[derive(Debug, Clone, Copy, Default)]
pub struct RandomPolicy;

impl Policy for RandomPolicy {
    fn name(&self) -> String {
        "random".into()
    }

    fn act(
        &mut self,
        _batch: &ModelBatch,
        _norm: &Normalisation,
        rng: &mut dyn RngCore,
        actions: &mut [SpeedAdvisory],
        probs: Option<&mut [[f32; 3]]>,
    ) -> bool {
        for a in actions.iter_mut() {
            *a = SpeedAdvisory::ALL[rng.gen_range(0..3)];
        }
        if let Some(p) = probs {
            p.fill([1.0 / 3.0; 3]);
            return true;
        }
        false
    }
}

/// Never changes speed: every aircraft flies its entry speed.
#[derive(Debug, Clone, Copy, Default)]
pub struct HoldPolicy;

impl Policy for HoldPolicy {
    fn name(&self) -> String {
        "hold".into()
    }

    fn act(
        &mut self,
        _batch: &ModelBatch,
        _norm: &Normalisation,
        _rng: &mut dyn RngCore,
        actions: &mut [SpeedAdvisory],
        probs: Option<&mut [[f32; 3]]>,
    ) -> bool {
        actions.fill(SpeedAdvisory::Hold);
        if let Some(p) = probs {
            p.fill([0.0, 1.0, 0.0]);
            return true;
        }
        false
    }
}

/// A rule-based controller with no learning: time-based sequencing at
/// meeting points and speed matching in trail, from the same observation a
/// learned policy sees.
///
/// For each intruder whose route meets the ownship's ahead of both, the
/// estimated times to the meeting point are `t = d / v` for both aircraft.
/// Two aircraft at speeds `v₁`, `v₂` that pass a point with headings `θ`
/// apart and a time gap `Δt` come no closer than about `Δt · v · cos(θ/2)`
/// (`v` the later one's speed), so the pair needs
/// `Δt ≥ margin · D / (v · cos(θ/2))`. **The aircraft that arrives later
/// slows down** while the gap is short; the earlier one keeps its speed.
/// Ties go to the aircraft nearer its exit (it is ahead in the flow). With
/// [`Sequencing::Shared`] the earlier one speeds up as well, so the gap
/// opens from both ends.
///
/// For an intruder on the same path ahead of the ownship (nearer the exit)
/// and closer than `margin · D + v·lookahead`, the ownship slows down if it is
/// faster than the leader.
///
/// With no conflict, the aircraft returns towards its entry speed
/// (accelerating or decelerating while it is more than the tolerance off).
#[derive(Debug, Clone, Copy)]
pub struct RulePolicy {
    /// Safety factor on the separation distance.
    pub margin: f64,
    /// How far ahead in time an in-trail gap is projected, s.
    pub lookahead: f64,
    /// The speed to return to with no conflict, m/s.
    pub nominal_speed: f64,
    /// How far off the nominal speed is accepted, m/s.
    pub tolerance: f64,
    /// Which aircraft of a pair short of gap at a meeting point act.
    pub sequencing: Sequencing,
}

/// Which aircraft of a crossing pair act when their time gap at the
/// meeting point is short ([`RulePolicy`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sequencing {
    /// The later aircraft slows down; the earlier keeps its speed (the
    /// rule as first written: every resolution is a delay).
    #[default]
    LaterSlows,
    /// The later aircraft slows down and the earlier speeds up: the gap
    /// opens about twice as fast, and the delays of the two roughly cancel.
    /// Where one aircraft is the later of one pair and the earlier of
    /// another, slowing wins.
    Shared,
}

impl RulePolicy {
    /// The rule with default settings, returning to `nominal_speed` (m/s).
    pub fn new(nominal_speed: f64) -> Self {
        Self {
            margin: 1.3,
            lookahead: 120.0,
            nominal_speed,
            tolerance: 3.0,
            sequencing: Sequencing::LaterSlows,
        }
    }

    /// The rule with [`Sequencing::Shared`], returning to `nominal_speed` (m/s).
    pub fn shared(nominal_speed: f64) -> Self {
        Self { sequencing: Sequencing::Shared, ..Self::new(nominal_speed) }
    }
}

/// The advisory that brings speed `v` back within `tolerance` of `nominal` (m/s).
pub(crate) fn towards(v: f64, nominal: f64, tolerance: f64) -> SpeedAdvisory {
    if v < nominal - tolerance {
        SpeedAdvisory::Accelerate
    } else if v > nominal + tolerance {
        SpeedAdvisory::Decelerate
    } else {
        SpeedAdvisory::Hold
    }
}

/// A deterministic policy that decides each agent on its own row: the rule
/// and MVP. Every resolver is a [`Policy`] whose distributions put all their
/// mass on the advisory taken.
pub trait Resolver: Send {
    /// A short name for reports.
    fn name(&self) -> String;

    /// Agent `k` of `batch`'s advisory.
    fn decide(&self, batch: &ModelBatch, norm: &Normalisation, k: usize) -> SpeedAdvisory;
}

impl<R: Resolver> Policy for R {
    fn name(&self) -> String {
        Resolver::name(self)
    }

    fn act(
        &mut self,
        batch: &ModelBatch,
        norm: &Normalisation,
        _rng: &mut dyn RngCore,
        actions: &mut [SpeedAdvisory],
        probs: Option<&mut [[f32; 3]]>,
    ) -> bool {
        debug_assert_eq!(batch.rows.own.len(), actions.len() * OWNSHIP_FEATURES);
        for (k, a) in actions.iter_mut().enumerate() {
            *a = self.decide(batch, norm, k);
        }
        let Some(p) = probs else { return false };
        for (p, a) in p.iter_mut().zip(actions) {
            *p = [0.0; 3];
            p[a.index()] = 1.0;
        }
        true
    }
}

/// The unsigned angle between two headings, radians in [0, π].
fn angle_between(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

impl Resolver for RulePolicy {
    fn name(&self) -> String {
        match self.sequencing {
            Sequencing::LaterSlows => "rule".into(),
            Sequencing::Shared => "rule-shared".into(),
        }
    }

    fn decide(&self, batch: &ModelBatch, norm: &Normalisation, k: usize) -> SpeedAdvisory {
        let own = norm.kinematics_of(batch.rows.own_row(k));
        let (own_goal, own_v, own_hdg) = (own.to_exit, own.speed, own.heading);
        let d = norm.separation * self.margin;
        let mut earlier_and_short = false;
        for r in batch.rows.intruder_range(k) {
            let row = batch.rows.intruder_row(r);
            let intruder = norm.kinematics_of(row);
            let (int_goal, int_v, int_hdg) = (intruder.to_exit, intruder.speed, intruder.heading);
            let (own_meet, int_meet) = (row[feature::OWN_TO_MEETING], row[feature::INTRUDER_TO_MEETING]);
            if own_meet == SAME_PATH {
                let ahead = int_goal < own_goal;
                let gap = norm.intruder_distance(row[feature::DISTANCE]);
                let closing = own_v - int_v;
                if ahead && closing > 0.0 && gap - closing * self.lookahead < d {
                    return SpeedAdvisory::Decelerate;
                }
                continue;
            }
            // Past the meeting point (or routes that never meet): no crossing conflict.
            if own_meet < 0.0 || int_meet < 0.0 || (own_meet == NEVER_MEET && int_meet == NEVER_MEET) {
                continue;
            }
            let t_own = norm.route_distance(own_meet) / own_v;
            let t_int = norm.route_distance(int_meet) / int_v;
            let later = t_own > t_int || (t_own == t_int && own_goal > int_goal);
            let cos_half_angle = (0.5 * angle_between(own_hdg, int_hdg)).cos().max(0.2);
            if later && t_own - t_int < d / (own_v * cos_half_angle) {
                return SpeedAdvisory::Decelerate;
            }
            // The same test seen from the intruder, the later of the two.
            if !later && self.sequencing == Sequencing::Shared && t_int - t_own < d / (int_v * cos_half_angle)
            {
                earlier_and_short = true;
            }
        }
        if earlier_and_short {
            return SpeedAdvisory::Accelerate;
        }
        towards(own_v, self.nominal_speed, self.tolerance)
    }
}
