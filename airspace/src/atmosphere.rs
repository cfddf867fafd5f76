//! The International Standard Atmosphere (troposphere and lower stratosphere)
//! and the calibrated-to-true airspeed conversion that BlueSky uses, so that
//! an envelope given in knots CAS becomes true airspeeds at the flight level.

/// Sea-level standard pressure, Pa.
pub const P0: f64 = 101_325.0;
/// Sea-level standard temperature, K.
pub const T0: f64 = 288.15;
/// Specific gas constant of dry air, J/(kg·K).
pub const R_AIR: f64 = 287.052_87;
/// Ratio of specific heats of air.
pub const GAMMA: f64 = 1.4;
/// Temperature lapse rate in the troposphere, K/m.
pub const LAPSE_RATE: f64 = 0.0065;
/// Tropopause altitude, m.
pub const TROPOPAUSE: f64 = 11_000.0;
/// Standard gravity, m/s².
pub const G0: f64 = 9.806_65;

/// ISA temperature (K) and pressure (Pa) at a geopotential altitude in metres
/// (valid up to 20 km).
pub fn temperature_pressure(altitude: f64) -> (f64, f64) {
    let exponent = G0 / (R_AIR * LAPSE_RATE);
    if altitude <= TROPOPAUSE {
        let t = T0 - LAPSE_RATE * altitude;
        (t, P0 * (t / T0).powf(exponent))
    } else {
        let t11 = T0 - LAPSE_RATE * TROPOPAUSE;
        let p11 = P0 * (t11 / T0).powf(exponent);
        (t11, p11 * (-G0 * (altitude - TROPOPAUSE) / (R_AIR * t11)).exp())
    }
}

/// Speed of sound (m/s) at a temperature in kelvin.
pub fn speed_of_sound(temperature: f64) -> f64 {
    (GAMMA * R_AIR * temperature).sqrt()
}

/// True airspeed (m/s) for a calibrated airspeed (m/s) at an altitude (m),
/// through the compressible-flow impact pressure (subsonic).
pub fn cas_to_tas(cas: f64, altitude: f64) -> f64 {
    let (t, p) = temperature_pressure(altitude);
    let a0 = speed_of_sound(T0);
    let k = (GAMMA - 1.0) / GAMMA;
    let qc = P0 * ((1.0 + 0.2 * (cas / a0).powi(2)).powf(1.0 / k) - 1.0);
    let mach = (5.0 * ((qc / p + 1.0).powf(k) - 1.0)).sqrt();
    mach * speed_of_sound(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::{feet, knots};
    use approx::assert_relative_eq;

    #[test]
    fn sea_level_is_standard() {
        let (t, p) = temperature_pressure(0.0);
        assert_relative_eq!(t, 288.15);
        assert_relative_eq!(p, 101_325.0);
        assert_relative_eq!(speed_of_sound(t), 340.294, epsilon = 1e-3);
        // At sea level CAS equals TAS by definition.
        assert_relative_eq!(cas_to_tas(100.0, 0.0), 100.0, epsilon = 1e-9);
    }

    #[test]
    fn fl250_matches_tables() {
        // ISA tables: 7620 m, 238.62 K, 37 600 Pa.
        let (t, p) = temperature_pressure(feet(25_000.0));
        assert_relative_eq!(t, 238.62, epsilon = 0.01);
        assert_relative_eq!(p, 37_600.0, max_relative = 2e-3);
        // docs/conventions.md: 156–346 kt CAS at FL250 is about 118.6–253.4 m/s TAS.
        assert_relative_eq!(cas_to_tas(knots(156.0), feet(25_000.0)), 118.6, epsilon = 0.2);
        assert_relative_eq!(cas_to_tas(knots(346.0), feet(25_000.0)), 253.4, epsilon = 0.2);
    }

    #[test]
    fn stratosphere_is_isothermal() {
        let (t1, p1) = temperature_pressure(12_000.0);
        let (t2, p2) = temperature_pressure(14_000.0);
        assert_relative_eq!(t1, 216.65, epsilon = 1e-6);
        assert_relative_eq!(t1, t2);
        assert!(p2 < p1);
    }
}
