//! The Modified Voltage Potential (MVP) resolver, restricted to speed: the
//! non-learned comparison of the RL-for-ATC literature, as BlueSky's
//! `bluesky/traffic/asas/mvp.py` (Hoekstra, Ruigrok and van Gent, *Designing
//! for safety: the free flight air traffic management concept*, 2002) with
//! its state-based conflict detection (`statebased.py`).
//!
//! For each intruder, from the positions and velocities the observation
//! carries (`d = p_i − p_o`, `u = v_i − v_o`):
//!
//! - time to the closest point of approach `t = −(d·u)/|u|²`, and the miss
//!   vector there `m = d + u·t`;
//! - a conflict when `0 < t < lookahead` and `|m| < R`, with
//!   `R = margin · separation`;
//! - MVP moves the ownship's velocity by `Δv = −(R − |m|) / t · m̂` (the
//!   least change that pushes the CPA out to `R`), summed over conflicts.
//!
//! Speed only: the ownship can change its speed, not its heading, so only
//! `Δv`'s along-track part `Δv·ĥ` is used, and mapped to an advisory:
//! decelerate below `−deadband`, accelerate above `+deadband`. With no
//! conflict it returns towards its nominal speed, as [`crate::RulePolicy`].
//!
//! One departure from BlueSky: when the miss vector vanishes (`|m|` below
//! 1 m: a pair on one line, such as in trail), BlueSky's perpendicular
//! fallback has no along-track part and a speed-only MVP would never act,
//! so the push is taken along the line of sight `−d̂` instead.
//!
//! It sees what a learned agent sees: the encoder's intruders (within the
//! intruder radius, nearest first), not every aircraft of the sector.

use crate::obs::{ModelBatch, Normalisation};
use crate::policy::{towards, Resolver};
use airspace::SpeedAdvisory;
use glam::DVec2;

/// MVP, speed only (see the module docs).
#[derive(Debug, Clone, Copy)]
pub struct MvpPolicy {
    /// Conflict-detection lookahead, s (BlueSky's default 300).
    pub lookahead: f64,
    /// Factor on the separation for the protected zone (BlueSky's `resofach` 1.05).
    pub margin: f64,
    /// Speed changes smaller than this are a hold, m/s.
    pub deadband: f64,
    /// The speed to return to with no conflict, m/s.
    pub nominal_speed: f64,
    /// How far off the nominal speed is accepted, m/s.
    pub tolerance: f64,
}

impl MvpPolicy {
    /// BlueSky's defaults, returning to `nominal_speed` (m/s).
    pub fn new(nominal_speed: f64) -> Self {
        Self { lookahead: 300.0, margin: 1.05, deadband: 0.5, nominal_speed, tolerance: 3.0 }
    }

    /// The along-track speed change MVP asks of agent `k` (m/s; 0 with no conflict)
    /// and whether any conflict was found.
    pub fn speed_change(&self, batch: &ModelBatch, norm: &Normalisation, k: usize) -> Option<f64> {
        let own = norm.kinematics_of(batch.rows.own_row(k));
        let (p_o, along, v_o) = (own.position, own.direction(), own.velocity());
        let radius = self.margin * norm.separation;
        let mut dv = DVec2::ZERO;
        let mut conflict = false;
        for r in batch.rows.intruder_range(k) {
            let intruder = norm.kinematics_of(batch.rows.intruder_row(r));
            let d = intruder.position - p_o;
            let u = intruder.velocity() - v_o;
            let uu = u.length_squared();
            if uu < 1e-9 {
                continue;
            }
            let t = -d.dot(u) / uu;
            let miss = d + u * t;
            if !(t > 0.0 && t < self.lookahead && miss.length() < radius) {
                continue;
            }
            conflict = true;
            let direction = if miss.length() < 1.0 { d.normalize_or_zero() } else { miss.normalize() };
            dv -= direction * (radius - miss.length()) / t;
        }
        conflict.then(|| dv.dot(along))
    }
}

impl Resolver for MvpPolicy {
    fn name(&self) -> String {
        "mvp".into()
    }

    fn decide(&self, batch: &ModelBatch, norm: &Normalisation, k: usize) -> SpeedAdvisory {
        match self.speed_change(batch, norm, k) {
            Some(dv) if dv < -self.deadband => SpeedAdvisory::Decelerate,
            Some(dv) if dv > self.deadband => SpeedAdvisory::Accelerate,
            Some(_) => SpeedAdvisory::Hold,
            None => {
                towards(norm.kinematics_of(batch.rows.own_row(k)).speed, self.nominal_speed, self.tolerance)
            }
        }
    }
}
