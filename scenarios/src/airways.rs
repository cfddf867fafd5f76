//! Sectors from real airways: the public X-Plane airway file (`awy.dat`,
//! version 640, as shipped by BlueSky's `bluesky-navdata` package) turned
//! into a sector file, one route per named airway.
//!
//! # The format read
//!
//! After a first line (`I` or `A`) and a version line, each line is one
//! airway segment between two fixes:
//!
//! ```text
//! FIX1 LAT1 LON1 FIX2 LAT2 LON2 LEVEL BASE TOP NAME[-NAME...]
//! ```
//!
//! `LEVEL` is 1 for low, 2 for high airways; `BASE` and `TOP` are flight
//! levels; a segment flown by several airways lists their names joined by
//! `-` (a few names hold a space: the names run to the line's end). A line
//! `99` ends the data. Segments are undirected.
//!
//! # What a route is
//!
//! For an airway name, its **high** segments are clipped to the box (lat/lon
//! linear interpolation: the cut point lies on the box's edge), joined at
//! shared fixes, and the route is the **longest simple chain** of the pieces
//! (by WGS-84 geodesic length), flown west to east (south to north when the
//! ends share a longitude), or the other way with `NAME:reverse`. Fix names
//! are kept as waypoint names; a point cut by the box is named `box`.
//!
//! ```
//! use scenarios::airways::{AirwayFile, AirwayRequest, GeoBox};
//!
//! let text = "I\n640 Version - test data\n\
//!     AAA 41.0 -94.0 BBB 41.0 -93.0 2 180 450 J1\n\
//!     BBB 41.0 -93.0 CCC 41.0 -92.0 2 180 450 J1-J2\n\
//!     99\n";
//! let file = AirwayFile::parse("test.dat", text)?;
//! let region = GeoBox::new([40.0, 42.0], [-93.5, -91.5])?;
//! let route = file.route(&AirwayRequest::parse("J1")?, &region)?;
//! // Cut at 93.5° W on the west, through BBB, to CCC.
//! let names: Vec<&str> = route.waypoints.iter().map(|w| w.name.as_str()).collect();
//! assert_eq!(names, ["box", "BBB", "CCC"]);
//! assert!((route.waypoints[0].position.lon + 93.5).abs() < 1e-12);
//! # Ok::<(), scenarios::airways::AirwayError>(())
//! ```

use crate::file::MAX_WAYPOINTS;
use airspace::{GeoRoute, GeometryError, LatLon, ProjectionKind, Sector};
use geographiclib_rs::{Geodesic, InverseGeodesic};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use thiserror::Error;

/// The most nodes an airway's graph inside one box may have (the longest
/// chain is searched exhaustively; real airways have a few dozen).
const MAX_GRAPH_NODES: usize = 400;
/// The most chain extensions the longest-chain search may try: it is
/// exhaustive, so a file whose airway meshes into a grid is refused
/// instead of searched for ever (real airways take a few hundred).
const MAX_SEARCH_STEPS: u64 = 2_000_000;
/// Points closer than this, degrees (about 1 m), are the same fix.
const SAME_POINT_DEG: f64 = 1e-5;

/// Why an airway file could not be read or a route built.
#[derive(Debug, Error, PartialEq)]
pub enum AirwayError {
    /// A line of the file is not a segment.
    #[error("{file}:{line}: {message}")]
    Parse {
        /// The file's name.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The box is empty, inverted or out of range.
    #[error("--box: {0}")]
    Box(String),
    /// An airway request is malformed.
    #[error("--airways: `{0}` is not NAME or NAME:reverse")]
    Request(String),
    /// No high segment of the airway lies in the box.
    #[error("airway {0} has no high-altitude segment inside the box")]
    NotInBox(String),
    /// The airway's chain is longer than a route may be.
    #[error("airway {name}: its chain in the box has {waypoints} fixes, more than the {max} a route may have; use a smaller box")]
    TooManyWaypoints {
        /// The airway.
        name: String,
        /// Its chain's fixes.
        waypoints: usize,
        /// The limit.
        max: usize,
    },
    /// The airway's segments in the box mesh into too many chains to search.
    #[error(
        "airway {0}: its segments in the box form too many chains to search (not a route); use a smaller box"
    )]
    TooManyChains(String),
    /// The airway's graph in the box is too large to search.
    #[error("airway {name}: {nodes} fixes in the box, more than {max}; use a smaller box")]
    TooLarge {
        /// The airway.
        name: String,
        /// Its fixes in the box.
        nodes: usize,
        /// The limit.
        max: usize,
    },
}

/// A latitude/longitude box, degrees: `lat[0] < lat[1]`, `lon[0] < lon[1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoBox {
    /// South and north edges.
    pub lat: [f64; 2],
    /// West and east edges.
    pub lon: [f64; 2],
}

impl GeoBox {
    /// A box, checked.
    pub fn new(lat: [f64; 2], lon: [f64; 2]) -> Result<Self, AirwayError> {
        let finite = lat.iter().chain(&lon).all(|v| v.is_finite());
        if !finite || lat[0] >= lat[1] || lon[0] >= lon[1] {
            return Err(AirwayError::Box(format!(
                "expected LAT0,LAT1,LON0,LON1 with LAT0 < LAT1 and LON0 < LON1, got {},{},{},{}",
                lat[0], lat[1], lon[0], lon[1]
            )));
        }
        if lat[0] < -80.0 || lat[1] > 84.0 || lon[0] < -180.0 || lon[1] > 180.0 {
            return Err(AirwayError::Box(
                "latitudes must lie in [−80, 84] and longitudes in [−180, 180]".into(),
            ));
        }
        Ok(Self { lat, lon })
    }

    /// Parses `LAT0,LAT1,LON0,LON1`.
    pub fn parse(text: &str) -> Result<Self, AirwayError> {
        let v: Vec<f64> = text
            .split(',')
            .map(|t| t.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| AirwayError::Box(format!("`{text}` is not four numbers LAT0,LAT1,LON0,LON1")))?;
        match v[..] {
            [a, b, c, d] => Self::new([a, b], [c, d]),
            _ => Err(AirwayError::Box(format!("`{text}` is not four numbers LAT0,LAT1,LON0,LON1"))),
        }
    }

    fn contains(&self, p: LatLon) -> bool {
        (self.lat[0]..=self.lat[1]).contains(&p.lat) && (self.lon[0]..=self.lon[1]).contains(&p.lon)
    }

    /// The part of the segment `a`–`b` inside the box, as fractions along
    /// it (Liang–Barsky), or `None`.
    fn clip(&self, a: LatLon, b: LatLon) -> Option<(f64, f64)> {
        let (d_lat, d_lon) = (b.lat - a.lat, b.lon - a.lon);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (p, q) in [
            (-d_lon, a.lon - self.lon[0]),
            (d_lon, self.lon[1] - a.lon),
            (-d_lat, a.lat - self.lat[0]),
            (d_lat, self.lat[1] - a.lat),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        (t0 < t1).then_some((t0, t1))
    }
}

/// One requested airway: its name, and whether to fly it east to west.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AirwayRequest {
    /// The airway's name, as in the file (`J60`, `UL607`).
    pub name: String,
    /// Fly it the other way (east to west, or north to south).
    pub reverse: bool,
}

impl AirwayRequest {
    /// Parses `NAME` or `NAME:reverse`.
    pub fn parse(text: &str) -> Result<Self, AirwayError> {
        let (name, reverse) = match text.split_once(':') {
            None => (text, false),
            Some((name, "reverse")) => (name, true),
            Some(_) => return Err(AirwayError::Request(text.into())),
        };
        if name.is_empty() || name.contains(char::is_whitespace) {
            return Err(AirwayError::Request(text.into()));
        }
        Ok(Self { name: name.into(), reverse })
    }
}

/// A named point of a route.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedPoint {
    /// The fix's name, or `box` where the box cut the airway.
    pub name: String,
    /// Where.
    pub position: LatLon,
}

/// An airway's route through a box.
#[derive(Debug, Clone, PartialEq)]
pub struct AirwayRoute {
    /// The airway's name.
    pub name: String,
    /// Entry first.
    pub waypoints: Vec<NamedPoint>,
    /// Geodesic length, m.
    pub length: f64,
}

/// An airway met in a box ([`AirwayFile::list`]).
#[derive(Debug, Clone, PartialEq)]
pub struct AirwaySummary {
    /// The airway's name.
    pub name: String,
    /// Its longest chain in the box: fixes and geodesic length, m.
    pub fixes: usize,
    /// Length of that chain, m.
    pub length: f64,
}

#[derive(Debug, Clone)]
struct Segment {
    ends: [NamedPoint; 2],
    high: bool,
    names: Vec<String>,
}

/// A parsed airway file.
#[derive(Debug, Clone)]
pub struct AirwayFile {
    /// The version line (it carries the data's copyright and license).
    pub header: String,
    segments: Vec<Segment>,
}

impl AirwayFile {
    /// Parses the text of an `awy.dat` file; `file` names it in errors.
    pub fn parse(file: &str, text: &str) -> Result<Self, AirwayError> {
        let err = |line: usize, message: String| AirwayError::Parse { file: file.into(), line, message };
        let mut lines = text.lines().enumerate();
        match lines.next() {
            Some((_, l)) if matches!(l.trim(), "I" | "A") => {}
            _ => return Err(err(1, "expected `I` or `A` on the first line (an X-Plane data file)".into())),
        }
        let header = lines.next().map(|(_, l)| l.trim().to_owned()).unwrap_or_default();
        if !header.starts_with("640") {
            return Err(err(
                2,
                "expected a version 640 airway file (its second line starts with `640`)".into(),
            ));
        }
        let mut segments = Vec::new();
        for (i, line) in lines {
            let fields: Vec<&str> = line.split_whitespace().collect();
            match fields[..] {
                [] => continue,
                ["99"] => break,
                // A few airway names hold a space (`MT E`): the names are the rest of the line.
                [f1, lat1, lon1, f2, lat2, lon2, level, _base, _top, ref rest @ ..] if !rest.is_empty() => {
                    let names = rest.join(" ");
                    let point = |name: &str, lat: &str, lon: &str| -> Result<NamedPoint, AirwayError> {
                        let parse = |v: &str, what: &str| {
                            v.parse::<f64>().map_err(|_| err(i + 1, format!("{what} `{v}` is not a number")))
                        };
                        let p = LatLon::new(parse(lat, "latitude")?, parse(lon, "longitude")?);
                        if !(p.lat.abs() <= 90.0 && p.lon.abs() <= 180.0) {
                            return Err(err(i + 1, format!("fix {name} at {lat}, {lon} is off the globe")));
                        }
                        Ok(NamedPoint { name: name.into(), position: p })
                    };
                    let high = match level {
                        "1" => false,
                        "2" => true,
                        other => {
                            return Err(err(
                                i + 1,
                                format!("level `{other}` is neither 1 (low) nor 2 (high)"),
                            ))
                        }
                    };
                    segments.push(Segment {
                        ends: [point(f1, lat1, lon1)?, point(f2, lat2, lon2)?],
                        high,
                        names: names.split('-').map(str::to_owned).collect(),
                    });
                }
                _ => return Err(err(i + 1, format!("expected 10 fields, found {}", fields.len()))),
            }
        }
        Ok(Self { header, segments })
    }

    /// The route of one airway through the box.
    pub fn route(&self, request: &AirwayRequest, region: &GeoBox) -> Result<AirwayRoute, AirwayError> {
        let mut graph = Graph::default();
        for s in self.segments.iter().filter(|s| s.high && s.names.contains(&request.name)) {
            let [a, b] = [&s.ends[0], &s.ends[1]];
            let Some((t0, t1)) = region.clip(a.position, b.position) else { continue };
            let at = |t: f64, end: &NamedPoint| {
                if t == 0.0 || t == 1.0 {
                    end.clone()
                } else {
                    let p = LatLon::new(
                        a.position.lat + t * (b.position.lat - a.position.lat),
                        a.position.lon + t * (b.position.lon - a.position.lon),
                    );
                    NamedPoint { name: "box".into(), position: p }
                }
            };
            let (u, v) = (graph.node(at(t0, a)), graph.node(at(t1, b)));
            if u != v {
                graph.edge(u, v);
            }
        }
        if graph.edges.is_empty() {
            return Err(AirwayError::NotInBox(request.name.clone()));
        }
        if graph.nodes.len() > MAX_GRAPH_NODES {
            return Err(AirwayError::TooLarge {
                name: request.name.clone(),
                nodes: graph.nodes.len(),
                max: MAX_GRAPH_NODES,
            });
        }
        let (length, chain) =
            graph.longest_chain().ok_or_else(|| AirwayError::TooManyChains(request.name.clone()))?;
        let mut waypoints: Vec<NamedPoint> = chain.into_iter().map(|n| graph.nodes[n].clone()).collect();
        let (first, last) = (waypoints[0].position, waypoints[waypoints.len() - 1].position);
        let west_to_east = (first.lon, first.lat) <= (last.lon, last.lat);
        if west_to_east == request.reverse {
            waypoints.reverse();
        }
        if waypoints.len() > MAX_WAYPOINTS {
            return Err(AirwayError::TooManyWaypoints {
                name: request.name.clone(),
                waypoints: waypoints.len(),
                max: MAX_WAYPOINTS,
            });
        }
        debug_assert!(waypoints.iter().all(|w| region.contains(w.position) || w.name == "box"));
        Ok(AirwayRoute { name: request.name.clone(), waypoints, length })
    }

    /// Every high airway with a segment in the box, longest chain first.
    pub fn list(&self, region: &GeoBox) -> Vec<AirwaySummary> {
        let mut names: Vec<&str> = self
            .segments
            .iter()
            .filter(|s| s.high && s.ends.iter().any(|e| region.contains(e.position)))
            .flat_map(|s| s.names.iter().map(String::as_str))
            .collect();
        names.sort_unstable();
        names.dedup();
        let mut out: Vec<AirwaySummary> = names
            .into_iter()
            .filter_map(|name| {
                let r = self.route(&AirwayRequest { name: name.into(), reverse: false }, region).ok()?;
                Some(AirwaySummary { name: r.name, fixes: r.waypoints.len(), length: r.length })
            })
            .collect();
        out.sort_by(|a, b| b.length.total_cmp(&a.length).then_with(|| a.name.cmp(&b.name)));
        out
    }
}

/// An airway's pieces in a box: fixes joined by segments.
#[derive(Default)]
struct Graph {
    nodes: Vec<NamedPoint>,
    edges: BTreeMap<usize, Vec<(usize, f64)>>,
}

impl Graph {
    fn node(&mut self, p: NamedPoint) -> usize {
        let same = |q: &NamedPoint| {
            q.name == p.name
                && (q.position.lat - p.position.lat).abs() < SAME_POINT_DEG
                && (q.position.lon - p.position.lon).abs() < SAME_POINT_DEG
        };
        if let Some(i) = self.nodes.iter().position(same) {
            return i;
        }
        self.nodes.push(p);
        self.nodes.len() - 1
    }

    fn edge(&mut self, u: usize, v: usize) {
        let length = geodesic(self.nodes[u].position, self.nodes[v].position);
        for (a, b) in [(u, v), (v, u)] {
            let list = self.edges.entry(a).or_default();
            if !list.iter().any(|&(n, _)| n == b) {
                list.push((b, length));
            }
        }
    }

    /// The longest simple path by length (ties: the first found, nodes in
    /// file order), by depth-first search from every node; `None` past
    /// [`MAX_SEARCH_STEPS`].
    fn longest_chain(&self) -> Option<(f64, Vec<usize>)> {
        let mut search =
            Search { best: (0.0, Vec::new()), on: vec![false; self.nodes.len()], path: Vec::new(), steps: 0 };
        for &start in self.edges.keys() {
            if !self.extend(start, 0.0, &mut search) {
                return None;
            }
        }
        Some(search.best)
    }

    /// Extends the search's path by `n`; false once the step budget is spent.
    fn extend(&self, n: usize, length: f64, s: &mut Search) -> bool {
        s.steps += 1;
        if s.steps > MAX_SEARCH_STEPS {
            return false;
        }
        s.on[n] = true;
        s.path.push(n);
        if length > s.best.0 + 1e-6 {
            s.best = (length, s.path.clone());
        }
        let mut within = true;
        for &(m, l) in self.edges.get(&n).into_iter().flatten() {
            if within && !s.on[m] {
                within = self.extend(m, length + l, s);
            }
        }
        s.path.pop();
        s.on[n] = false;
        within
    }
}

/// The state of the longest-chain search.
struct Search {
    best: (f64, Vec<usize>),
    on: Vec<bool>,
    path: Vec<usize>,
    steps: u64,
}

fn geodesic(a: LatLon, b: LatLon) -> f64 {
    let s: f64 = Geodesic::wgs84().inverse(a.lat, a.lon, b.lat, b.lon);
    s
}

/// The text of a sector file made of the routes, with a header saying where
/// they come from (`source`: the file and its version line, which carries
/// the data's license) and how they were chosen (`command`). The file asks
/// for the `centred` projection when its UTM zone would not do
/// ([`airspace::GeometryError::ProjectionScale`]).
pub fn sector_file(
    name: &str,
    description: &str,
    source: &str,
    command: &str,
    routes: &[AirwayRoute],
) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "# Built by `cargo xtask scenario import-airways` from real airways:");
    let _ = writeln!(t, "#   {command}");
    let _ = writeln!(t, "# Source: {source}");
    let _ = writeln!(t, "# The routes are derived from that data and carry its license.");
    let _ = writeln!(t, "name = {}", toml_string(name));
    let _ = writeln!(t, "description = {}", toml_string(description));
    let geographic: Vec<GeoRoute> = routes
        .iter()
        .map(|r| GeoRoute { id: r.name.clone(), waypoints: r.waypoints.iter().map(|w| w.position).collect() })
        .collect();
    if let Err(GeometryError::ProjectionScale { .. }) =
        Sector::from_geographic_in(&geographic, ProjectionKind::UtmZone)
    {
        let _ = writeln!(t, "# The UTM zone's scale error on these routes is above 0.1 %.");
        let _ = writeln!(t, "projection = \"centred\"");
    }
    for r in routes {
        let _ = writeln!(t, "\n# {}: {:.1} nmi (geodesic)", r.name, r.length / 1852.0);
        let _ = writeln!(t, "[[routes]]\nid = {}\nwaypoints = [", toml_string(&r.name));
        for w in &r.waypoints {
            let _ = writeln!(
                t,
                "  {{ lat = {:.6}, lon = {:.6}, name = {} }},",
                w.position.lat,
                w.position.lon,
                toml_string(&w.name)
            );
        }
        let _ = writeln!(t, "]");
    }
    t
}

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_owned()).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const FILE: &str = "I\n640 Version - test\n\n\
        WEST 41.0 -95.0 MID 41.0 -93.0 2 180 450 J1\n\
        MID 41.0 -93.0 EAST 41.0 -91.0 2 180 450 J1-J2\n\
        MID 41.0 -93.0 SPUR 41.1 -93.1 2 180 450 J1\n\
        NORTH 42.0 -93.0 MID 41.0 -93.0 2 180 450 J2\n\
        MID 41.0 -93.0 LOW 40.0 -93.0 1 050 180 J2\n\
        99\n";

    fn all() -> GeoBox {
        GeoBox::new([39.0, 43.0], [-96.0, -90.0]).unwrap()
    }

    #[test]
    fn the_longest_chain_west_to_east_skips_spurs_and_low_segments() {
        let f = AirwayFile::parse("t.dat", FILE).unwrap();
        let r = f.route(&AirwayRequest::parse("J1").unwrap(), &all()).unwrap();
        let names: Vec<&str> = r.waypoints.iter().map(|w| w.name.as_str()).collect();
        assert_eq!(names, ["WEST", "MID", "EAST"]);
        // 4° of longitude at 41° N: about 181.6 nmi on the ellipsoid.
        assert_relative_eq!(r.length / 1852.0, 181.4, epsilon = 0.5);
        let back = f.route(&AirwayRequest::parse("J1:reverse").unwrap(), &all()).unwrap();
        assert_eq!(back.waypoints[0].name, "EAST");
        // J2: NORTH–MID is high, MID–LOW low; MID–EAST is shared with J1.
        let j2 = f.route(&AirwayRequest::parse("J2").unwrap(), &all()).unwrap();
        let names: Vec<&str> = j2.waypoints.iter().map(|w| w.name.as_str()).collect();
        assert_eq!(names, ["NORTH", "MID", "EAST"]);
    }

    #[test]
    fn the_box_cuts_a_segment_on_its_edge() {
        let f = AirwayFile::parse("t.dat", FILE).unwrap();
        let region = GeoBox::new([40.5, 41.5], [-94.0, -92.0]).unwrap();
        let r = f.route(&AirwayRequest::parse("J1").unwrap(), &region).unwrap();
        assert_eq!(r.waypoints.len(), 3);
        assert_eq!((r.waypoints[0].name.as_str(), r.waypoints[2].name.as_str()), ("box", "box"));
        assert_relative_eq!(r.waypoints[0].position.lon, -94.0);
        assert_relative_eq!(r.waypoints[2].position.lon, -92.0);
        assert!(matches!(
            f.route(&AirwayRequest::parse("J9").unwrap(), &region),
            Err(AirwayError::NotInBox(n)) if n == "J9"
        ));
    }

    #[test]
    fn bad_lines_and_flags_are_named() {
        let e = AirwayFile::parse("x.dat", "I\n640 v\nA 1 2 B 3\n").unwrap_err();
        assert_eq!(e.to_string(), "x.dat:3: expected 10 fields, found 5");
        // Names with a space run to the line's end.
        let f = AirwayFile::parse("x.dat", "I\n640 v\nA 41 -93 B 41 -92 2 1 2 MT E-J1\n").unwrap();
        assert_eq!(f.segments[0].names, ["MT E", "J1"]);
        let e = AirwayFile::parse("x.dat", "I\n640 v\nA 1 z B 3 4 2 1 2 J1\n").unwrap_err();
        assert_eq!(e.to_string(), "x.dat:3: longitude `z` is not a number");
        assert!(AirwayFile::parse("x.dat", "hello\n").is_err());
        assert!(GeoBox::parse("41,40,-95,-90").is_err());
        assert!(GeoBox::parse("40,41,-95").is_err());
        assert!(AirwayRequest::parse("J1:backwards").is_err());
    }

    #[test]
    fn an_airway_meshed_into_a_grid_is_refused_not_searched_for_ever() {
        // A 12 × 12 grid of fixes all on "J9": more simple chains than any search can try.
        let mut text = String::from("I\n640 v\n");
        for i in 0..12 {
            for j in 0..12 {
                let (lat, lon) = (40.0 + 0.1 * i as f64, -95.0 + 0.1 * j as f64);
                if j < 11 {
                    text += &format!("F{i}_{j} {lat} {lon} F{i}_{} {lat} {} 2 1 2 J9\n", j + 1, lon + 0.1);
                }
                if i < 11 {
                    text += &format!("F{i}_{j} {lat} {lon} F{}_{j} {} {lon} 2 1 2 J9\n", i + 1, lat + 0.1);
                }
            }
        }
        let f = AirwayFile::parse("grid.dat", &text).unwrap();
        let err = f.route(&AirwayRequest::parse("J9").unwrap(), &all()).unwrap_err();
        assert_eq!(err, AirwayError::TooManyChains("J9".into()));
    }

    #[test]
    fn the_file_written_loads_as_a_sector() {
        let f = AirwayFile::parse("t.dat", FILE).unwrap();
        let routes: Vec<AirwayRoute> = ["J1", "J2:reverse"]
            .iter()
            .map(|r| f.route(&AirwayRequest::parse(r).unwrap(), &all()).unwrap())
            .collect();
        // J2 reversed flies EAST→MID against J1's MID→EAST: refused as an
        // opposing shared segment, naming both routes.
        let text = sector_file("t", "test", "t.dat", "test", &routes);
        let err = crate::scenario::Scenario::from_toml(&text, "t.toml").unwrap_err().to_string();
        assert!(err.contains("J1") && err.contains("J2"), "{err}");
        let routes: Vec<AirwayRoute> = ["J1", "J2"]
            .iter()
            .map(|r| f.route(&AirwayRequest::parse(r).unwrap(), &all()).unwrap())
            .collect();
        let s = crate::scenario::Scenario::from_toml(
            &sector_file("t", "test", "t.dat", "test", &routes),
            "t.toml",
        )
        .unwrap();
        // J2 joins J1 at MID and shares MID–EAST: one merge.
        assert_eq!(s.sector.intersections().len(), 1);
        assert_eq!(s.sector.shared_paths().len(), 1);
    }
}
