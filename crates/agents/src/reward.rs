//! Reward functions (the paper's eq. 1–3 and Table III).
//!
//! With `d` the distance in nmi from the ownship to its closest intruder:
//!
//! - `R(s) = −1` if `d < 3` (loss of separation), `−α + δ·d` if `3 ≤ d < 20`,
//!   `0` otherwise (or with no intruder);
//! - `R(a) = −ψ` for any advisory but hold, `0` for hold;
//! - `R(s, a) = R(s) + R(a) − ν`, `ν` a per-step penalty.
//!
//! So every reward lies in `[−1 − ψ − ν, 0]`.

use airspace::SpeedAdvisory;
use serde::{Deserialize, Serialize};

/// Distance below which the state reward is the loss-of-separation penalty, nmi.
pub const LOS_NMI: f64 = 3.0;
/// Distance from which the state reward is 0, nmi.
pub const BUFFER_NMI: f64 = 20.0;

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

    /// `R(s)` for the closest intruder at `closest_nmi` (`None`: no intruder).
    pub fn state(&self, closest_nmi: Option<f64>) -> f64 {
        match closest_nmi {
            Some(d) if d < LOS_NMI => -1.0,
            Some(d) if d < BUFFER_NMI => -self.alpha + self.delta * d,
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
    pub fn reward(&self, closest_nmi: Option<f64>, advisory: SpeedAdvisory) -> f64 {
        self.state(closest_nmi) + self.action(advisory) - self.nu
    }

    /// The lowest reward this function gives.
    pub fn min_reward(&self) -> f64 {
        -1.0 - self.psi - self.nu
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use SpeedAdvisory::*;

    #[test]
    fn each_branch_of_eq_1_to_3() {
        let r1 = RewardParams::TABLE_III[0];
        assert_eq!(r1.state(Some(2.99)), -1.0);
        assert_relative_eq!(r1.state(Some(3.0)), -0.1 + 0.015);
        assert_relative_eq!(r1.state(Some(10.0)), -0.05);
        assert_relative_eq!(r1.state(Some(19.99)), -0.1 + 0.005 * 19.99);
        assert_eq!(r1.state(Some(20.0)), 0.0);
        assert_eq!(r1.state(None), 0.0);
        assert_eq!(r1.action(Hold), 0.0);
        assert_eq!(r1.action(Accelerate), -0.001);
        assert_eq!(r1.action(Decelerate), -0.001);
    }

    #[test]
    fn table_iii_by_hand() {
        // d = 10 nmi, decelerate: R(s) = −0.05 for all five; then −ψ − ν.
        let expected = [-0.051, -0.051, -0.052, -0.052, -0.052];
        for (r, e) in RewardParams::TABLE_III.iter().zip(expected) {
            assert_relative_eq!(r.reward(Some(10.0), Decelerate), e, epsilon = 1e-12);
        }
        // Hold far from everyone: only the step penalty.
        let hold = [0.0, -0.001, -0.001, 0.0, -0.002];
        for (r, e) in RewardParams::TABLE_III.iter().zip(hold) {
            assert_relative_eq!(r.reward(None, Hold), e, epsilon = 1e-12);
        }
        // A loss of separation with an advisory is the worst.
        let r5 = RewardParams::TABLE_III[4];
        assert_relative_eq!(r5.reward(Some(1.0), Accelerate), r5.min_reward());
        assert_eq!(RewardParams::first(3).len(), 3);
    }
}
