//! The sectors the crate ships: the paper's case studies A–D and the
//! real-airspace suite, by name, and the one loader that takes a name or a
//! path.

use crate::error::ScenarioError;
use crate::scenario::Scenario;
use std::path::Path;

/// The built-in case studies: name and file text.
const BUILTIN: [(&str, &str); 4] = [
    ("a", include_str!("../data/a.toml")),
    ("b", include_str!("../data/b.toml")),
    ("c", include_str!("../data/c.toml")),
    ("d", include_str!("../data/d.toml")),
];

/// The real-airspace suite: the names of the sector files in `data/real/`
/// (built from X-Plane airway data by `data/real/build.sh`; sources and
/// licence in `data/real/README.md`). The files are GPL data: they are read
/// from the crate's folder at run time ([`SUITE_DIR`]), never embedded in a
/// program of this repository.
const SUITE: [&str; 15] = [
    "benelux",
    "cn-east",
    "de-south",
    "de-south-shared",
    "es-central",
    "fr-paris",
    "it-north",
    "jp-central",
    "uk-midlands",
    "us-florida",
    "us-midwest",
    "us-midwest-shared",
    "us-northeast",
    "us-southwest",
    "us-texas",
];

/// Where [`Scenario::suite`] reads the suite's files: this crate's
/// `data/real/`, where it was built.
pub const SUITE_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/real");

impl Scenario {
    /// Names of the built-in case studies.
    pub fn builtin_names() -> impl Iterator<Item = &'static str> {
        BUILTIN.iter().map(|(n, _)| *n)
    }

    /// A built-in case study by name (`a`–`d`, any case, optionally `case-a`).
    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        let key = name.to_ascii_lowercase();
        let key = key.strip_prefix("case-").unwrap_or(&key);
        let (n, text) =
            BUILTIN.iter().find(|(n, _)| *n == key).ok_or_else(|| ScenarioError::Unknown(name.into()))?;
        crate::file::parse(text, &format!("builtin:{n}"))
    }

    /// The names of the real-airspace suite's sectors, in name order.
    pub fn suite_names() -> impl Iterator<Item = &'static str> {
        SUITE.iter().copied()
    }

    /// A sector of the real-airspace suite by name (`jp-central`, ...),
    /// read from [`SUITE_DIR`]; a program run away from the crate's folder
    /// gets [`ScenarioError::Read`] naming the file it looked for.
    ///
    /// ```
    /// let s = scenarios::Scenario::suite("jp-central")?;
    /// assert_eq!((s.name.as_str(), s.sector.routes().len()), ("jp-central", 6));
    /// assert!(scenarios::Scenario::suite("atlantis").is_err());
    /// # Ok::<(), scenarios::ScenarioError>(())
    /// ```
    pub fn suite(name: &str) -> Result<Self, ScenarioError> {
        if !SUITE.contains(&name) {
            return Err(ScenarioError::Unknown(name.into()));
        }
        let path = Path::new(SUITE_DIR).join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path)
            .map_err(|source| ScenarioError::Read { path: path.clone(), source })?;
        crate::file::parse(&text, &format!("suite:{name}"))
    }

    /// A built-in name or else a path to a sector file.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        match Self::builtin(name_or_path) {
            Err(ScenarioError::Unknown(_)) => {
                let path = Path::new(name_or_path);
                if path.exists() {
                    Self::from_path(path)
                } else {
                    Err(ScenarioError::Unknown(name_or_path.into()))
                }
            }
            other => other,
        }
    }
}
