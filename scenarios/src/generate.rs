//! Procedural sectors with the features real route networks have and hand
//! drawn case studies lack, on demand: several routes through one fix, a
//! shallow merge with a crossing on the shared stretch, corridors side by
//! side, a crossing just after an entry.
//!
//! Every point is placed on the WGS84 ellipsoid from the sector's centre by
//! bearing and distance (geodesic direct problem), and every intended
//! meeting is a waypoint of both routes, so the generator knows each
//! intersection's kind and its distance from each entry without the
//! projection the simulator uses: [`Generated::expected`] is an answer
//! computed independently of [`crate::Scenario::summary`].
//!
//! ```
//! use scenarios::generate::{generate, Family};
//! use scenarios::Scenario;
//!
//! let g = generate(Family::EntryCrossing, 7);
//! let s = Scenario::from_toml(&g.text, "generated")?.summary();
//! assert_eq!(s.crossings, 1);
//! assert_eq!(g.expected.len(), 1);
//! // The crossing is 10–30 nmi after the second route's entry.
//! assert!((10.0..=30.5).contains(&s.intersection_details[0].along_nmi[1]));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use airspace::IntersectionKind;
use geographiclib_rs::{DirectGeodesic, Geodesic};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write;

const NMI: f64 = 1852.0;

/// What a generated sector is made to contain.
#[derive(strum::IntoStaticStr, strum::EnumString, strum::VariantArray)]
#[strum(serialize_all = "kebab-case")]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Family {
    /// Three routes through one fix, at least 20° apart.
    SharedFix,
    /// Two routes joining at 15–30° and sharing the rest of the way, with a
    /// third crossing the shared stretch.
    ShallowMerge,
    /// Two corridors 1.5–2.5 nmi apart along their common length (the
    /// second 5–15 nmi shorter at the first's entry end), flown in the same
    /// or opposite directions: no intersection, one long conflict zone.
    Parallel,
    /// A crossing at 30–90°, 10–30 nmi after one route's entry.
    EntryCrossing,
}

impl Family {
    /// The name used on the command line and in sector names.
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// An intersection the generator put in a sector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expected {
    /// Crossing or merge.
    pub kind: IntersectionKind,
    /// The two routes, by index in the file.
    pub routes: [usize; 2],
    /// Geodesic distance from each route's entry along its waypoints, nmi.
    pub along_nmi: [f64; 2],
}

/// A generated sector.
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    /// The sector file.
    pub text: String,
    /// The intersections it was built with.
    pub expected: Vec<Expected>,
}

/// A route being built: named points and the geodesic distance to each.
struct Draft {
    id: String,
    points: Vec<(String, [f64; 2])>,
}

/// Sector `family` from `seed`, centred somewhere in 30–55° N, 120° W–30° E:
/// the same seed always gives the same file.
pub fn generate(family: Family, seed: u64) -> Generated {
    build(family, seed, None)
}

/// Sector `family` from `seed` centred at `centre` (latitude 75° S to 79° N,
/// so that every point stays inside the format's range); the same shapes as
/// [`generate`] with that seed.
pub fn generate_at(family: Family, seed: u64, centre: airspace::LatLon) -> Generated {
    build(family, seed, Some([centre.lat, centre.lon]))
}

fn build(family: Family, seed: u64, centre: Option<[f64; 2]>) -> Generated {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Drawn either way, so that a seed's shapes do not depend on the centre.
    let drawn = [rng.gen_range(30.0..55.0), rng.gen_range(-120.0..30.0)];
    let centre = centre.unwrap_or(drawn);
    let g = Geodesic::wgs84();
    // The point `d` nmi from `from` on `bearing` degrees.
    let at = |from: [f64; 2], bearing: f64, d: f64| -> [f64; 2] {
        let (lat, lon): (f64, f64) = g.direct(from[0], from[1], bearing, d * NMI);
        [lat, lon]
    };
    let mut len = |lo: f64, hi: f64| rng.gen_range(lo..hi);
    let (routes, expected) = match family {
        Family::SharedFix => {
            // Three tracks: the first at random, each next 20–100° on (mod 180
            // they stay ≥ 20° apart, so no two lines coincide).
            let t0 = len(0.0, 360.0);
            let t1 = t0 + len(20.0, 70.0);
            let t2 = t1 + len(20.0, 70.0);
            let fix = centre;
            let mut routes = Vec::new();
            let mut inbound = Vec::new();
            for (k, track) in [t0, t1, t2].into_iter().enumerate() {
                let (d_in, d_out) = (len(60.0, 120.0), len(60.0, 120.0));
                routes.push(Draft {
                    id: format!("R{k}"),
                    points: vec![
                        (format!("R{k}IN"), at(fix, track + 180.0, d_in)),
                        ("FIX".into(), fix),
                        (format!("R{k}OUT"), at(fix, track, d_out)),
                    ],
                });
                inbound.push(d_in);
            }
            let expected = [(0, 1), (0, 2), (1, 2)]
                .into_iter()
                .map(|(a, b)| Expected {
                    kind: IntersectionKind::Crossing,
                    routes: [a, b],
                    along_nmi: [inbound[a], inbound[b]],
                })
                .collect();
            (routes, expected)
        }
        Family::ShallowMerge => {
            let track = len(0.0, 360.0);
            let side = if len(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
            let angle = len(15.0, 30.0);
            let (a_in, b_in, out) = (len(60.0, 120.0), len(60.0, 120.0), len(80.0, 130.0));
            let cross_at = len(20.0, out - 30.0);
            let fix = centre;
            let crossing = at(fix, track, cross_at);
            let exit = at(fix, track, out);
            let shared = |id: &str, entry: [f64; 2]| Draft {
                id: id.into(),
                points: vec![
                    (format!("{id}IN"), entry),
                    ("MERGE".into(), fix),
                    ("CROSS".into(), crossing),
                    ("EXIT".into(), exit),
                ],
            };
            let c_track = track + len(50.0, 90.0) * side;
            let (c_in, c_out) = (len(60.0, 120.0), len(60.0, 120.0));
            let routes = vec![
                shared("A", at(fix, track + 180.0, a_in)),
                shared("B", at(fix, track + 180.0 + side * angle, b_in)),
                Draft {
                    id: "C".into(),
                    points: vec![
                        ("CIN".into(), at(crossing, c_track + 180.0, c_in)),
                        ("CROSS".into(), crossing),
                        ("COUT".into(), at(crossing, c_track, c_out)),
                    ],
                },
            ];
            let expected = vec![
                Expected { kind: IntersectionKind::Merge, routes: [0, 1], along_nmi: [a_in, b_in] },
                Expected {
                    kind: IntersectionKind::Crossing,
                    routes: [0, 2],
                    along_nmi: [a_in + cross_at, c_in],
                },
                Expected {
                    kind: IntersectionKind::Crossing,
                    routes: [1, 2],
                    along_nmi: [b_in + cross_at, c_in],
                },
            ];
            (routes, expected)
        }
        Family::Parallel => {
            let track = len(0.0, 360.0);
            let (half, offset) = (len(75.0, 110.0), len(1.5, 2.5));
            let opposite = len(0.0, 1.0) < 0.5;
            let a0 = at(centre, track + 180.0, half);
            let a1 = at(centre, track, half);
            // The second corridor starts 5–15 nmi along: entries side by side
            // would be closer than the separation, which a sector refuses.
            let stagger = len(5.0, 15.0);
            let beside = at(centre, track + 90.0, offset);
            let (b0, b1) = (at(beside, track + 180.0, half - stagger), at(beside, track, half));
            let b = if opposite { vec![b1, b0] } else { vec![b0, b1] };
            let routes = vec![
                Draft { id: "A".into(), points: vec![("AIN".into(), a0), ("AOUT".into(), a1)] },
                Draft { id: "B".into(), points: vec![("BIN".into(), b[0]), ("BOUT".into(), b[1])] },
            ];
            (routes, Vec::new())
        }
        Family::EntryCrossing => {
            let track = len(0.0, 360.0);
            let angle = len(30.0, 90.0) * if len(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
            let (a_in, a_out) = (len(60.0, 140.0), len(60.0, 120.0));
            let (b_in, b_out) = (len(10.0, 30.0), len(80.0, 150.0));
            let fix = centre;
            let routes = vec![
                Draft {
                    id: "A".into(),
                    points: vec![
                        ("AIN".into(), at(fix, track + 180.0, a_in)),
                        ("CROSS".into(), fix),
                        ("AOUT".into(), at(fix, track, a_out)),
                    ],
                },
                Draft {
                    id: "B".into(),
                    points: vec![
                        ("BIN".into(), at(fix, track + angle + 180.0, b_in)),
                        ("CROSS".into(), fix),
                        ("BOUT".into(), at(fix, track + angle, b_out)),
                    ],
                },
            ];
            let expected =
                vec![Expected { kind: IntersectionKind::Crossing, routes: [0, 1], along_nmi: [a_in, b_in] }];
            (routes, expected)
        }
    };
    Generated { text: file_text(family, seed, &routes), expected }
}

fn file_text(family: Family, seed: u64, routes: &[Draft]) -> String {
    let mut t = String::new();
    let _ =
        writeln!(t, "# Built by `cargo xtask scenario generate --family {} --seed {seed}`.", family.name());
    let _ = writeln!(t, "name = \"gen-{}-{seed}\"", family.name());
    let _ = writeln!(t, "description = \"generated: {}, seed {seed}\"", family.name());
    // A frame centred on the sector, right wherever it is placed.
    let _ = writeln!(t, "projection = \"centred\"");
    for r in routes {
        let _ = writeln!(t, "\n[[routes]]\nid = \"{}\"\nwaypoints = [", r.id);
        for (name, [lat, lon]) in &r.points {
            let _ = writeln!(t, "  {{ lat = {lat:.6}, lon = {lon:.6}, name = \"{name}\" }},");
        }
        let _ = writeln!(t, "]");
    }
    t
}
