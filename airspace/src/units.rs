//! Unit conversions. Everything inside the crate is SI (metres, seconds,
//! metres per second); nautical miles, knots and feet appear only at the edges.

/// Metres in one international nautical mile.
pub const METRES_PER_NMI: f64 = 1852.0;
/// Metres per second in one knot.
pub const MPS_PER_KNOT: f64 = METRES_PER_NMI / 3600.0;
/// Metres in one international foot.
pub const METRES_PER_FOOT: f64 = 0.3048;

/// Nautical miles to metres.
pub fn nmi(x: f64) -> f64 {
    x * METRES_PER_NMI
}

/// Metres to nautical miles.
pub fn to_nmi(metres: f64) -> f64 {
    metres / METRES_PER_NMI
}

/// Knots to metres per second.
pub fn knots(x: f64) -> f64 {
    x * MPS_PER_KNOT
}

/// Metres per second to knots.
pub fn to_knots(mps: f64) -> f64 {
    mps / MPS_PER_KNOT
}

/// Feet to metres.
pub fn feet(x: f64) -> f64 {
    x * METRES_PER_FOOT
}

/// Minutes to seconds.
pub fn minutes(x: f64) -> f64 {
    x * 60.0
}
