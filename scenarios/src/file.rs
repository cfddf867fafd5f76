//! The sector file format (TOML) and its validation.
//!
//! ```toml
//! name = "A"                        # required
//! description = "two routes"        # optional
//!
//! [traffic]                         # optional; defaults shown
//! aircraft = 50                     # aircraft per episode, >= 1
//! interarrival_minutes = [3.0, 6.0] # uniform window per route, 0 < min <= max
//!
//! [simulation]                      # optional; defaults shown
//! decision_step_s = 12.0
//! separation_nmi = 3.0              # loss of separation below this
//! goal_nmi = 5.0                    # goal within this of the exit
//! los_detection = "exact"           # or "intruders-at-steps" (the paper's check)
//!
//! [aircraft_type]                   # optional; any field omitted takes the A320's
//! name = "A320"
//! altitude_ft = 25000.0
//! cas_min_kt = 156.0
//! cas_max_kt = 346.0
//! cas_initial_kt = 251.0
//! acceleration = 0.5                # m/s²
//!
//! [[routes]]                        # at least one
//! id = "1"                          # unique
//! waypoints = [{ lat = 41.0144, lon = -95.0246 }, { lat = 41.5919, lon = -90.1034 }]
//! ```
//!
//! Unknown fields are rejected. Waypoints are WGS-84 degrees, entry first;
//! a waypoint may also be written as a `[lat, lon]` pair, and may carry a
//! `name` (a fix's name, for readers: `{ lat = 41.0, lon = -93.0, name = "DSM" }`).
//!
//! Limits, each refused with the field named: at most
//! [`airspace::arrivals::MAX_AIRCRAFT`] aircraft an episode, [`MAX_ROUTES`]
//! routes and [`MAX_WAYPOINTS`] waypoints a route; every number finite, also
//! once converted to SI (metres, seconds).

use crate::error::{Problem, ScenarioError};

/// The most routes a sector file may have.
pub const MAX_ROUTES: usize = 100;
/// The most waypoints a route may have.
pub const MAX_WAYPOINTS: usize = 64;
use crate::scenario::Scenario;
use airspace::self_approach::closest_self_approach;
use airspace::units::{minutes, nmi};
use airspace::{
    AircraftType, GeoRoute, GeometryError, LatLon, ProjectionKind, Sector, SimConfig, TrafficConfig,
};
use geographiclib_rs::{Geodesic, InverseGeodesic};
use serde::Deserialize;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SectorFile {
    name: String,
    #[serde(default)]
    description: String,
    /// Where the planar frame's central meridian is: `utm-zone` (default) or `centred`.
    projection: Option<Spanned<String>>,
    traffic: Option<Spanned<TrafficFile>>,
    simulation: Option<Spanned<SimulationFile>>,
    aircraft_type: Option<Spanned<AircraftFile>>,
    routes: Spanned<Vec<Spanned<RouteFile>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrafficFile {
    aircraft: Option<i64>,
    interarrival_minutes: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SimulationFile {
    decision_step_s: Option<f64>,
    separation_nmi: Option<f64>,
    goal_nmi: Option<f64>,
    los_detection: Option<airspace::LosDetection>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AircraftFile {
    name: Option<String>,
    altitude_ft: Option<f64>,
    cas_min_kt: Option<f64>,
    cas_max_kt: Option<f64>,
    cas_initial_kt: Option<f64>,
    acceleration: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RouteFile {
    id: String,
    waypoints: Vec<Spanned<WaypointFile>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WaypointFile {
    lat: f64,
    lon: f64,
    /// The fix's name, for readers only.
    #[serde(default, rename = "name")]
    _name: Option<String>,
}

/// Collects problems with their place in the text.
struct Problems<'a> {
    text: &'a str,
    list: Vec<Problem>,
}

impl Problems<'_> {
    fn add(&mut self, field: impl Into<String>, span: Option<Range<usize>>, message: impl Into<String>) {
        let location = span.map(|s| line_column(self.text, s.start));
        self.list.push(Problem { field: field.into(), location, message: message.into() });
    }
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Distances below this between consecutive waypoints make a zero-length segment, m.
const MIN_SEGMENT_M: f64 = 1.0;

/// Parses and validates a sector file's text; `source_name` names it in errors.
pub fn parse(text: &str, source_name: &str) -> Result<Scenario, ScenarioError> {
    let mut problems = Problems { text, list: Vec::new() };
    let invalid = |problems: Problems<'_>| ScenarioError::Invalid {
        source_name: source_name.to_owned(),
        problems: problems.list,
    };
    let file: SectorFile = match toml::from_str(text) {
        Ok(f) => f,
        Err(e) => {
            let field = field_of_message(e.message());
            problems.add(field, e.span(), e.message().trim().to_owned());
            return Err(invalid(problems));
        }
    };

    let traffic = traffic(file.traffic.as_ref(), &mut problems);
    let sim = simulation(file.simulation.as_ref(), &mut problems);
    let aircraft_type = aircraft(file.aircraft_type.as_ref(), &mut problems);
    let routes = routes(&file.routes, &mut problems);
    let projection = match &file.projection {
        None => ProjectionKind::UtmZone,
        Some(p) => match p.get_ref().as_str() {
            "utm-zone" => ProjectionKind::UtmZone,
            "centred" => ProjectionKind::Centred,
            other => {
                problems.add(
                    "projection",
                    Some(p.span()),
                    format!("unknown projection `{other}`: expected utm-zone or centred"),
                );
                ProjectionKind::UtmZone
            }
        },
    };
    if !problems.list.is_empty() {
        return Err(invalid(problems));
    }
    let (Some(traffic), Some(sim), Some((aircraft_type, performance)), Some(routes)) =
        (traffic, sim, aircraft_type, routes)
    else {
        unreachable!("every missing part added a problem");
    };
    let sector = match Sector::from_geographic_in(&routes, projection) {
        Ok(s) => s,
        Err(e) => {
            let (field, span) = geometry_field(&e, &file.routes);
            problems.add(field, span, e.to_string());
            return Err(invalid(problems));
        }
    };
    // Entries closer than the separation distance would create aircraft in conflict.
    for (j, rj) in sector.routes().iter().enumerate() {
        for ri in &sector.routes()[..j] {
            let d = ri.entry().distance(rj.entry());
            if d < sim.separation {
                problems.add(
                    format!("routes[{j}].waypoints[0]"),
                    Some(file.routes.get_ref()[j].get_ref().waypoints[0].span()),
                    format!(
                        "entry of route `{}` is {:.2} nmi from the entry of route `{}`, closer than the separation distance",
                        rj.id(),
                        d / nmi(1.0),
                        ri.id()
                    ),
                );
            }
        }
        // Two aircraft far apart along a route that doubles back would meet
        // where no along-track reasoning sees them (module `self_approach`).
        let gap = 2.0 * sim.separation;
        if let Some(a) = closest_self_approach(rj, gap).filter(|a| a.distance < sim.separation) {
            problems.add(
                format!("routes[{j}].waypoints"),
                Some(file.routes.get_ref()[j].span()),
                format!(
                    "route `{}` comes within {:.2} nmi of itself, at {:.1} and {:.1} nmi from its entry: closer than the separation distance, though more than twice that apart along it (it turns back on itself)",
                    rj.id(),
                    a.distance / nmi(1.0),
                    a.along[0] / nmi(1.0),
                    a.along[1] / nmi(1.0)
                ),
            );
        }
        if rj.length() <= sim.goal_distance {
            problems.add(
                format!("routes[{j}].waypoints"),
                Some(file.routes.get_ref()[j].span()),
                format!("route `{}` is not longer than the goal distance", rj.id()),
            );
        }
    }
    if !problems.list.is_empty() {
        return Err(invalid(problems));
    }
    Ok(Scenario {
        name: file.name,
        description: file.description,
        source: source_name.to_owned(),
        routes,
        sector: Arc::new(sector),
        aircraft_type,
        performance,
        traffic,
        sim,
    })
}

impl Scenario {
    /// A sector from TOML text; `source_name` names it in errors.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        parse(text, source_name)
    }

    /// A sector file.
    pub fn from_path(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ScenarioError::Read { path: path.to_owned(), source })?;
        parse(&text, &path.display().to_string())
    }
}

/// The field a serde message names (`unknown field `x``, `missing field `x``), if any.
fn field_of_message(message: &str) -> String {
    for key in ["unknown field `", "missing field `", "duplicate key `"] {
        if let Some(rest) = message.split(key).nth(1) {
            if let Some(name) = rest.split('`').next() {
                return name.to_owned();
            }
        }
    }
    "(syntax)".to_owned()
}

fn positive(problems: &mut Problems<'_>, field: &str, span: &Range<usize>, value: f64) -> bool {
    let ok = value.is_finite() && value > 0.0;
    if !ok {
        problems.add(field, Some(span.clone()), format!("must be a positive finite number, got {value}"));
    }
    ok
}

fn traffic(t: Option<&Spanned<TrafficFile>>, problems: &mut Problems<'_>) -> Option<TrafficConfig> {
    let mut out = TrafficConfig::default();
    let Some(t) = t else { return Some(out) };
    let span = t.span();
    let t = t.get_ref();
    let mut ok = true;
    if let Some(n) = t.aircraft {
        let max = airspace::arrivals::MAX_AIRCRAFT;
        match usize::try_from(n) {
            Ok(n) if (1..=max).contains(&n) => out.aircraft = n,
            _ => {
                problems.add("traffic.aircraft", Some(span.clone()), format!("must be 1 to {max}, got {n}"));
                ok = false;
            }
        }
    }
    if let Some(w) = &t.interarrival_minutes {
        match *w.as_slice() {
            [lo, hi] if lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi => {
                out.interarrival_min = minutes(lo);
                out.interarrival_max = minutes(hi);
            }
            [lo, hi] => {
                let why = if !(lo.is_finite() && hi.is_finite()) {
                    "is not finite"
                } else if lo > hi {
                    "is inverted (min > max)"
                } else {
                    "is empty: the shortest gap must be above 0"
                };
                problems.add(
                    "traffic.interarrival_minutes",
                    Some(span.clone()),
                    format!("window [{lo}, {hi}] {why}"),
                );
                ok = false;
            }
            _ => {
                problems.add(
                    "traffic.interarrival_minutes",
                    Some(span.clone()),
                    format!("must be [min, max] in minutes, got {} value(s)", w.len()),
                );
                ok = false;
            }
        }
    }
    // In seconds, as the simulator will use it (minutes × 60 can overflow).
    if let (true, Err(e)) = (ok, out.validate()) {
        problems.add("traffic.interarrival_minutes", Some(span.clone()), e.to_string());
        ok = false;
    }
    ok.then_some(out)
}

fn simulation(s: Option<&Spanned<SimulationFile>>, problems: &mut Problems<'_>) -> Option<SimConfig> {
    let mut out = SimConfig::default();
    let Some(s) = s else { return Some(out) };
    let span = s.span();
    let s = s.get_ref();
    let mut ok = true;
    if let Some(v) = s.decision_step_s {
        ok &= positive(problems, "simulation.decision_step_s", &span, v);
        out.decision_step = v;
    }
    if let Some(v) = s.separation_nmi {
        ok &= positive(problems, "simulation.separation_nmi", &span, v);
        out.separation = nmi(v);
    }
    if let Some(v) = s.goal_nmi {
        ok &= positive(problems, "simulation.goal_nmi", &span, v);
        out.goal_distance = nmi(v);
    }
    if let Some(d) = s.los_detection {
        out.los_detection = d;
    }
    // In metres and seconds, as the simulator will use them (nmi × 1852 can overflow).
    if let (true, Err(e)) = (ok, out.validate()) {
        problems.add("simulation", Some(span.clone()), e.to_string());
        ok = false;
    }
    ok.then_some(out)
}

fn aircraft(
    a: Option<&Spanned<AircraftFile>>,
    problems: &mut Problems<'_>,
) -> Option<(AircraftType, airspace::Performance)> {
    let mut t = AircraftType::a320();
    let span = a.map(|a| a.span());
    if let Some(a) = a.map(|a| a.get_ref()) {
        if let Some(n) = &a.name {
            t.name = n.clone();
        }
        let fields = [
            (&mut t.altitude_ft, a.altitude_ft),
            (&mut t.cas_min_kt, a.cas_min_kt),
            (&mut t.cas_max_kt, a.cas_max_kt),
            (&mut t.cas_initial_kt, a.cas_initial_kt),
            (&mut t.acceleration, a.acceleration),
        ];
        for (slot, value) in fields {
            if let Some(v) = value {
                *slot = v;
            }
        }
    }
    match t.performance() {
        Ok(p) => Some((t, p)),
        Err(e) => {
            let field = match &e {
                airspace::PerformanceError::NotPositive { field, .. } => format!("aircraft_type.{field}"),
                airspace::PerformanceError::Envelope { .. } => "aircraft_type.cas_min_kt".to_owned(),
            };
            problems.add(field, span, e.to_string());
            None
        }
    }
}

fn routes(routes: &Spanned<Vec<Spanned<RouteFile>>>, problems: &mut Problems<'_>) -> Option<Vec<GeoRoute>> {
    let before = problems.list.len();
    if routes.get_ref().is_empty() {
        problems.add("routes", Some(routes.span()), "a sector needs at least one route");
    }
    if routes.get_ref().len() > MAX_ROUTES {
        let n = routes.get_ref().len();
        problems.add(
            "routes",
            Some(routes.span()),
            format!("a sector may have at most {MAX_ROUTES} routes, got {n}"),
        );
        return None;
    }
    let geodesic = Geodesic::wgs84();
    let mut out = Vec::new();
    for (i, r) in routes.get_ref().iter().enumerate() {
        let (rspan, r) = (r.span(), r.get_ref());
        if let Some(j) = routes.get_ref()[..i].iter().position(|o| o.get_ref().id == r.id) {
            problems.add(
                format!("routes[{i}].id"),
                Some(rspan.clone()),
                format!("id `{}` is already used by routes[{j}]", r.id),
            );
        }
        if r.waypoints.len() > MAX_WAYPOINTS {
            problems.add(
                format!("routes[{i}].waypoints"),
                Some(rspan.clone()),
                format!(
                    "route `{}` has {} waypoints; at most {MAX_WAYPOINTS} are allowed",
                    r.id,
                    r.waypoints.len()
                ),
            );
            continue;
        }
        if r.waypoints.len() < 2 {
            problems.add(
                format!("routes[{i}].waypoints"),
                Some(rspan.clone()),
                format!(
                    "route `{}` has {} waypoint(s); at least 2 are needed (entry and exit)",
                    r.id,
                    r.waypoints.len()
                ),
            );
        }
        let mut valid = Vec::with_capacity(r.waypoints.len());
        for (k, w) in r.waypoints.iter().enumerate() {
            let (wspan, w) = (w.span(), w.get_ref());
            for (name, v, lo, hi) in [("lat", w.lat, -80.0, 84.0), ("lon", w.lon, -180.0, 180.0)] {
                if v.is_nan() {
                    problems.add(format!("routes[{i}].waypoints[{k}].{name}"), Some(wspan.clone()), "is NaN");
                } else if !(lo..=hi).contains(&v) {
                    problems.add(
                        format!("routes[{i}].waypoints[{k}].{name}"),
                        Some(wspan.clone()),
                        format!("{v} is out of range [{lo}, {hi}]"),
                    );
                }
            }
            valid.push(LatLon::new(w.lat, w.lon));
        }
        if valid.iter().all(LatLon::is_valid) {
            for (k, pair) in valid.windows(2).enumerate() {
                let d: f64 = geodesic.inverse(pair[0].lat, pair[0].lon, pair[1].lat, pair[1].lon);
                if d < MIN_SEGMENT_M {
                    problems.add(
                        format!("routes[{i}].waypoints[{}]", k + 1),
                        Some(r.waypoints[k + 1].span()),
                        format!("segment {k} → {} has zero length", k + 1),
                    );
                }
            }
        }
        out.push(GeoRoute { id: r.id.clone(), waypoints: valid });
    }
    (problems.list.len() == before).then_some(out)
}

/// The file field and place a geometry error from `airspace` is about.
fn geometry_field(
    e: &GeometryError,
    routes: &Spanned<Vec<Spanned<RouteFile>>>,
) -> (String, Option<Range<usize>>) {
    let index_of = |id: &str| routes.get_ref().iter().position(|r| r.get_ref().id == id);
    match e {
        GeometryError::OpposingSharedSegment { b, .. } => match index_of(b) {
            Some(i) => (format!("routes[{i}].waypoints"), Some(routes.get_ref()[i].span())),
            None => ("routes".into(), Some(routes.span())),
        },
        GeometryError::ProjectionScale { route, .. } | GeometryError::SegmentStrays { route, .. } => {
            match index_of(route) {
                Some(i) => (format!("routes[{i}].waypoints"), Some(routes.get_ref()[i].span())),
                None => ("routes".into(), Some(routes.span())),
            }
        }
        _ => ("routes".into(), Some(routes.span())),
    }
}
