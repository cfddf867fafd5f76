//! Sectors as data: the paper's case studies A–D and any user sector, as
//! TOML files parsed and validated into `airspace` types, with errors that
//! name the file, the line and the field. Also a map of a sector as SVG
//! ([`draw_svg`]) and one episode's traffic as a BlueSky scenario
//! ([`bluesky_scenario`]).
//!
//! The file format is documented in [`file`](mod@file).
//!
//! ```
//! use scenarios::Scenario;
//!
//! let a = Scenario::builtin("a")?;
//! assert_eq!(a.sector.intersections().len(), 1);
//! let arrivals = a.arrivals(7);
//! assert_eq!(arrivals.len(), 50);
//!
//! let mut sim = a.simulator();
//! sim.reset(arrivals)?;
//! assert_eq!(sim.aircraft().len(), 2, "one aircraft enters each route at time 0");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod airways;
mod bluesky;
mod draw;
mod error;
pub mod file;
pub mod generate;
pub mod oracle;
mod scenario;
mod shipped;
mod summary;

pub use bluesky::{bluesky_scenario, EntryTimes};
pub use draw::{draw_svg, draw_svg_with, MapFrame};
pub use error::{Problem, ScenarioError};
pub use scenario::Scenario;
pub use shipped::SUITE_DIR;
pub use summary::{IntersectionSummary, RouteSummary, Summary};
