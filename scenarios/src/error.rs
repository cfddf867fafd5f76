//! Errors of loading a sector.

use std::fmt;
use std::path::PathBuf;
use thiserror::Error;

/// One thing wrong with a sector file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The field, as a path into the file: `routes[1].waypoints[0].lat`.
    pub field: String,
    /// 1-based line and column, where the parser knows them.
    pub location: Option<(usize, usize)>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some((line, column)) = self.location {
            write!(f, "{line}:{column}: ")?;
        }
        write!(f, "`{}`: {}", self.field, self.message)
    }
}

/// Why a sector could not be loaded.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read sector file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A name that is neither a built-in case study nor an existing file.
    #[error("`{0}` is neither a built-in case study (a, b, c, d) nor a sector file")]
    Unknown(String),
    /// The file was read but is not a valid sector; every problem found is listed.
    #[error("{source_name}: invalid sector file:{}", list(.problems))]
    Invalid {
        /// The file's path, or `builtin:NAME`.
        source_name: String,
        /// Everything wrong with it.
        problems: Vec<Problem>,
    },
}

fn list(problems: &[Problem]) -> String {
    problems.iter().map(|p| format!("\n  {p}")).collect()
}
