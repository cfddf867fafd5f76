//! Reward functions (the paper's eq. 1–3 and Table III).
//!
//! With `d` the distance from the ownship to its closest intruder and `S`
//! the sector's separation distance (the simulator's, 3 nmi in the paper):
//!
//! - `R(s) = −1` if `d < S` (loss of separation), `−α + δ·d` (d in nmi, as
//!   the paper's δ is per nmi) if `S ≤ d < 20 nmi`, `0` otherwise (or with no
//!   intruder);
//! - `R(a) = −ψ` for any advisory but hold, `0` for hold;
//! - `R(s, a) = R(s) + R(a) − ν`, `ν` a per-step penalty.
//!
//! So every reward lies in `[−1 − ψ − ν, 0]`.
//!
//! Not in the paper: an optional **delay reward** `w` per minute of
//! [`schedule_lag`] over the step (`EnvConfig::delay_reward`, 0 by
//! default). The lag of a step is `Δt − Δs / v₀`, the time it took beyond
//! flying its along-route distance `Δs` at the aircraft's initial speed
//! `v₀`; summed over a flight it is the delay `eval` reports, so the term
//! adds `w × delay / 60 s` to an aircraft's return (a reward for time
//! gained where it flies faster than `v₀`).

use airspace::units::to_nmi;
use airspace::SpeedAdvisory;
use serde::{Deserialize, Serialize};

/// Distance from which the state reward is 0, m (the paper: 20 nmi).
pub const BUFFER: f64 = 20.0 * 1852.0;

/// One reward function's coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardParams {
    /// Buffer-zone offset α.
    pub alpha: f64,
    /// Buffer-zone slope δ, per nmi.
    pub delta: f64,
    /// Speed-change penalty ψ.
    pub psi: f64,
    /// Per-step penalty ν.
    pub nu: f64,
}

impl RewardParams {
    /// R1–R5 of the paper's Table III.
    pub const TABLE_III: [RewardParams; 5] = [
        RewardParams { alpha: 0.1, delta: 0.005, psi: 0.001, nu: 0.0 },
        RewardParams { alpha: 0.1, delta: 0.005, psi: 0.0, nu: 0.001 },
        RewardParams { alpha: 0.1, delta: 0.005, psi: 0.001, nu: 0.001 },
        RewardParams { alpha: 0.1, delta: 0.005, psi: 0.002, nu: 0.0 },
        RewardParams { alpha: 0.1, delta: 0.005, psi: 0.0, nu: 0.002 },
    ];

    /// The first `m` reward functions of Table III (the paper uses 3: R1–R3).
    pub fn first(m: usize) -> Vec<RewardParams> {
        Self::TABLE_III[..m.min(5)].to_vec()
    }

    /// `R(s)` for the closest intruder at `closest` m (`None`: no intruder),
    /// with loss of separation below `separation` m.
    pub fn state(&self, closest: Option<f64>, separation: f64) -> f64 {
        match closest {
            Some(d) if d < separation => -1.0,
            Some(d) if d < BUFFER => -self.alpha + self.delta * to_nmi(d),
            _ => 0.0,
        }
    }

    /// `R(a)`.
    pub fn action(&self, advisory: SpeedAdvisory) -> f64 {
        if advisory == SpeedAdvisory::Hold {
            0.0
        } else {
            -self.psi
        }
    }

    /// `R(s, a) = R(s) + R(a) − ν`.
    pub fn reward(&self, closest: Option<f64>, separation: f64, advisory: SpeedAdvisory) -> f64 {
        self.state(closest, separation) + self.action(advisory) - self.nu
    }

    /// The lowest reward this function gives.
    pub fn min_reward(&self) -> f64 {
        -1.0 - self.psi - self.nu
    }
}

/// Time lost against the free-flight schedule over a stretch, s: the
/// `elapsed` s it took, less the time its `flown` m take at `free_speed`
/// m/s. Negative when the aircraft flew faster.
///
/// ```
/// // 12 s at 90 % of 230 m/s: 1.2 s behind the schedule.
/// let lag = agents::reward::schedule_lag(12.0, 0.9 * 230.0 * 12.0, 230.0);
/// approx::assert_relative_eq!(lag, 1.2, epsilon = 1e-12);
/// ```
pub fn schedule_lag(elapsed: f64, flown: f64, free_speed: f64) -> f64 {
    elapsed - flown / free_speed
}

#[cfg(test)]
mod tests {
    use super::*;
    use airspace::units::nmi;
    use approx::assert_relative_eq;
    use SpeedAdvisory::*;

    #[test]
    fn each_branch_of_eq_1_to_3() {
        let r1 = RewardParams::TABLE_III[0];
        let s = nmi(3.0);
        assert_eq!(r1.state(Some(nmi(2.99)), s), -1.0);
        assert_relative_eq!(r1.state(Some(nmi(3.0)), s), -0.1 + 0.015, epsilon = 1e-12);
        assert_relative_eq!(r1.state(Some(nmi(10.0)), s), -0.05, epsilon = 1e-12);
        assert_relative_eq!(r1.state(Some(nmi(19.99)), s), -0.1 + 0.005 * 19.99, epsilon = 1e-12);
        assert_eq!(r1.state(Some(nmi(20.0)), s), 0.0);
        assert_eq!(r1.state(None, s), 0.0);
        // The −1 zone follows the sector's separation distance.
        assert_eq!(r1.state(Some(nmi(4.0)), nmi(5.0)), -1.0);
        assert_relative_eq!(r1.state(Some(nmi(5.0)), nmi(5.0)), -0.1 + 0.025, epsilon = 1e-12);
        assert_eq!(r1.action(Hold), 0.0);
        assert_eq!(r1.action(Accelerate), -0.001);
        assert_eq!(r1.action(Decelerate), -0.001);
    }

    #[test]
    fn table_iii_by_hand() {
        // d = 10 nmi, decelerate: R(s) = −0.05 for all five; then −ψ − ν.
        let expected = [-0.051, -0.051, -0.052, -0.052, -0.052];
        for (r, e) in RewardParams::TABLE_III.iter().zip(expected) {
            assert_relative_eq!(r.reward(Some(nmi(10.0)), nmi(3.0), Decelerate), e, epsilon = 1e-12);
        }
        // Hold far from everyone: only the step penalty.
        let hold = [0.0, -0.001, -0.001, 0.0, -0.002];
        for (r, e) in RewardParams::TABLE_III.iter().zip(hold) {
            assert_relative_eq!(r.reward(None, nmi(3.0), Hold), e, epsilon = 1e-12);
        }
        // A loss of separation with an advisory is the worst.
        let r5 = RewardParams::TABLE_III[4];
        assert_relative_eq!(r5.reward(Some(nmi(1.0)), nmi(3.0), Accelerate), r5.min_reward());
    }
}
