//! Typed errors of the crate.

use thiserror::Error;

/// A route or sector whose geometry cannot be flown.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// A sector needs at least one route.
    #[error("a sector needs at least one route")]
    NoRoutes,
    /// A route needs an entry and an exit.
    #[error("route `{route}` has {count} waypoint(s); at least 2 are needed (entry and exit)")]
    TooFewWaypoints {
        /// Route id.
        route: String,
        /// Waypoints given.
        count: usize,
    },
    /// A waypoint with a NaN or infinite coordinate.
    #[error("route `{route}` waypoint {index}: coordinate is not a finite number")]
    NonFinite {
        /// Route id.
        route: String,
        /// Waypoint index, from 0.
        index: usize,
    },
    /// A latitude or longitude outside the projectable range.
    #[error("route `{route}` waypoint {index}: ({lat}, {lon}) is out of range (latitude −80..84, longitude −180..180)")]
    LatLonOutOfRange {
        /// Route id.
        route: String,
        /// Waypoint index, from 0.
        index: usize,
        /// Latitude given.
        lat: f64,
        /// Longitude given.
        lon: f64,
    },
    /// A route whose projected length is not its length on the ellipsoid.
    #[error(
        "route `{route}` projects to {planar_nmi:.2} nmi against \
         {geodesic_nmi:.2} nmi on the WGS-84 ellipsoid ({error:+.3} %), beyond the 0.1 % the planar frame is trusted to: \
         the sector reaches too far from the projection's central meridian ({central_meridian:.2}° E). \
         With `projection = \"centred\"` a sector may reach about 180 nmi east and west of its mean longitude",
        error = 100.0 * (planar_nmi / geodesic_nmi - 1.0)
    )]
    ProjectionScale {
        /// Route id.
        route: String,
        /// Length in the projected frame, nmi.
        planar_nmi: f64,
        /// Geodesic length, nmi.
        geodesic_nmi: f64,
        /// The projection's central meridian, degrees east.
        central_meridian: f64,
    },
    /// A segment so long that its straight line in the plane is not its geodesic.
    #[error(
        "route `{route}` segment {index} (waypoints {index} → {next}) is so long that its straight line in the planar \
         frame strays {stray_nmi:.2} nmi from the geodesic at its middle (more than 0.05 nmi): add waypoints along it",
        next = index + 1
    )]
    SegmentStrays {
        /// Route id.
        route: String,
        /// Segment index, from 0.
        index: usize,
        /// How far the geodesic's middle is from the straight segment, nmi.
        stray_nmi: f64,
    },
    /// Two consecutive waypoints at the same place.
    #[error("route `{route}` segment {index} (waypoints {index} → {next}) has zero length", next = index + 1)]
    ZeroLengthSegment {
        /// Route id.
        route: String,
        /// Segment index, from 0.
        index: usize,
    },
    /// Two routes with the same id.
    #[error("route id `{0}` is used twice")]
    DuplicateRouteId(String),
    /// Two routes that share a segment flown in opposite directions.
    #[error("routes `{a}` and `{b}` share a segment flown in opposite directions")]
    OpposingSharedSegment {
        /// First route id.
        a: String,
        /// Second route id.
        b: String,
    },
}

/// An aircraft performance description that is not physical.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PerformanceError {
    /// A field that must be a positive finite number.
    #[error("aircraft type `{aircraft}`: `{field}` must be a positive finite number, got {value}")]
    NotPositive {
        /// Aircraft type name.
        aircraft: String,
        /// Field name.
        field: &'static str,
        /// Value given.
        value: f64,
    },
    /// The speed limits are inverted, or the initial speed is outside them.
    #[error("aircraft type `{aircraft}`: speeds must satisfy min ≤ initial ≤ max and min < max (CAS {min} / {initial} / {max} kt)")]
    Envelope {
        /// Aircraft type name.
        aircraft: String,
        /// Minimum CAS, kt.
        min: f64,
        /// Initial CAS, kt.
        initial: f64,
        /// Maximum CAS, kt.
        max: f64,
    },
}

/// Traffic settings that cannot generate arrivals.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrafficError {
    /// No aircraft to send.
    #[error("`aircraft` must be at least 1")]
    NoAircraft,
    /// More aircraft than the limit (`arrivals::MAX_AIRCRAFT`).
    #[error("`aircraft` must be at most {max}, got {got}")]
    TooManyAircraft {
        /// The aircraft asked for.
        got: usize,
        /// The limit.
        max: usize,
    },
    /// No route to send them on.
    #[error("traffic needs at least one route")]
    NoRoutes,
    /// The inter-arrival window is empty, inverted, negative or not finite.
    #[error("inter-arrival window [{min}, {max}] s must be finite with 0 < min ≤ max")]
    Window {
        /// Lower bound, s.
        min: f64,
        /// Upper bound, s.
        max: f64,
    },
}

/// Simulator settings or commands that cannot be applied.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A distance or duration that must be a positive finite number.
    #[error("simulator setting `{field}` must be a positive finite number, got {value}")]
    NotPositive {
        /// Field name.
        field: &'static str,
        /// Value given.
        value: f64,
    },
    /// An arrival or placement on a route the sector lacks.
    #[error("route index {0} does not exist in this sector")]
    NoSuchRoute(usize),
    /// A placement off the route or with a speed outside the envelope.
    #[error("cannot place an aircraft at along-track {along} m with speed {speed} m/s on route {route}")]
    BadPlacement {
        /// Route index.
        route: usize,
        /// Along-track distance, m.
        along: f64,
        /// True airspeed, m/s.
        speed: f64,
    },
}
