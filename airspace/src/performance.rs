//! Aircraft performance: a type's speed envelope and acceleration, as data,
//! and the speed advisories that move the speed inside it.

use crate::atmosphere::cas_to_tas;
use crate::error::PerformanceError;
use crate::units::{feet, knots};
use serde::{Deserialize, Serialize};

/// An aircraft type as published: calibrated airspeeds at a cruise level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AircraftType {
    /// ICAO type designator or any name.
    pub name: String,
    /// Flight level, ft.
    pub altitude_ft: f64,
    /// Lowest calibrated airspeed, kt.
    pub cas_min_kt: f64,
    /// Highest calibrated airspeed, kt.
    pub cas_max_kt: f64,
    /// Calibrated airspeed at creation, kt.
    pub cas_initial_kt: f64,
    /// Longitudinal acceleration (and deceleration) magnitude, m/s².
    pub acceleration: f64,
}

impl AircraftType {
    /// The Airbus A320 at 25,000 ft, as in the paper's BlueSky set-up:
    /// 156–346 kt CAS, created at 251 kt, 0.5 m/s².
    pub fn a320() -> Self {
        Self {
            name: "A320".into(),
            altitude_ft: 25_000.0,
            cas_min_kt: 156.0,
            cas_max_kt: 346.0,
            cas_initial_kt: 251.0,
            acceleration: 0.5,
        }
    }

    /// The true-airspeed envelope at the type's level.
    pub fn performance(&self) -> Result<Performance, PerformanceError> {
        let positive = |field: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(PerformanceError::NotPositive { aircraft: self.name.clone(), field, value })
            }
        };
        positive("cas_min_kt", self.cas_min_kt)?;
        positive("cas_max_kt", self.cas_max_kt)?;
        positive("cas_initial_kt", self.cas_initial_kt)?;
        positive("acceleration", self.acceleration)?;
        if !self.altitude_ft.is_finite() || !(0.0..=65_000.0).contains(&self.altitude_ft) {
            return Err(PerformanceError::NotPositive {
                aircraft: self.name.clone(),
                field: "altitude_ft",
                value: self.altitude_ft,
            });
        }
        if !(self.cas_min_kt < self.cas_max_kt
            && (self.cas_min_kt..=self.cas_max_kt).contains(&self.cas_initial_kt))
        {
            return Err(PerformanceError::Envelope {
                aircraft: self.name.clone(),
                min: self.cas_min_kt,
                initial: self.cas_initial_kt,
                max: self.cas_max_kt,
            });
        }
        let h = feet(self.altitude_ft);
        Ok(Performance {
            speed_min: cas_to_tas(knots(self.cas_min_kt), h),
            speed_max: cas_to_tas(knots(self.cas_max_kt), h),
            speed_initial: cas_to_tas(knots(self.cas_initial_kt), h),
            acceleration: self.acceleration,
        })
    }
}

/// A speed envelope in true airspeed at one level, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Performance {
    /// Lowest true airspeed, m/s.
    pub speed_min: f64,
    /// Highest true airspeed, m/s.
    pub speed_max: f64,
    /// True airspeed at creation, m/s.
    pub speed_initial: f64,
    /// Acceleration magnitude, m/s².
    pub acceleration: f64,
}

impl Performance {
    /// The A320 at 25,000 ft.
    pub fn a320() -> Self {
        AircraftType::a320().performance().expect("the built-in A320 is valid")
    }

    /// The target speed an advisory sets for an aircraft flying at `current`:
    /// the envelope's minimum, the current speed, or the maximum.
    pub fn target(&self, advisory: SpeedAdvisory, current: f64) -> f64 {
        match advisory {
            SpeedAdvisory::Decelerate => self.speed_min,
            SpeedAdvisory::Hold => current.clamp(self.speed_min, self.speed_max),
            SpeedAdvisory::Accelerate => self.speed_max,
        }
    }
}

/// A speed advisory: the paper's action space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpeedAdvisory {
    /// Slow down towards the envelope's minimum.
    Decelerate,
    /// Keep the current speed.
    Hold,
    /// Speed up towards the envelope's maximum.
    Accelerate,
}

impl SpeedAdvisory {
    /// The three advisories, ordered decelerate < hold < accelerate (the
    /// order the Wasserstein distance uses).
    pub const ALL: [SpeedAdvisory; 3] = [Self::Decelerate, Self::Hold, Self::Accelerate];

    /// The advisory's index in [`SpeedAdvisory::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// [`SpeedAdvisory::index`] as a byte (how samples and records store it).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The advisory at an index of [`SpeedAdvisory::ALL`], if any.
    pub fn from_index(i: usize) -> Option<Self> {
        Self::ALL.get(i).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn a320_envelope() {
        let p = Performance::a320();
        assert_relative_eq!(p.speed_min, 118.6, epsilon = 0.2);
        assert_relative_eq!(p.speed_max, 253.4, epsilon = 0.2);
        assert!(p.speed_min < p.speed_initial && p.speed_initial < p.speed_max);
        assert_relative_eq!(p.target(SpeedAdvisory::Decelerate, 200.0), p.speed_min);
        assert_relative_eq!(p.target(SpeedAdvisory::Hold, 200.0), 200.0);
        assert_relative_eq!(p.target(SpeedAdvisory::Accelerate, 200.0), p.speed_max);
    }

    #[test]
    fn bad_types_are_refused() {
        let mut t = AircraftType::a320();
        t.cas_min_kt = 400.0;
        assert!(matches!(t.performance(), Err(PerformanceError::Envelope { .. })));
        let mut t = AircraftType::a320();
        t.acceleration = f64::NAN;
        assert!(matches!(t.performance(), Err(PerformanceError::NotPositive { field: "acceleration", .. })));
    }

    #[test]
    fn advisory_indices_round_trip() {
        for (i, a) in SpeedAdvisory::ALL.iter().enumerate() {
            assert_eq!(a.index(), i);
            assert_eq!(SpeedAdvisory::from_index(i), Some(*a));
        }
        assert_eq!(SpeedAdvisory::from_index(3), None);
    }
}
