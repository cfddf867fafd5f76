//! Command-line cases: a cheap, valid command of this binary with one or
//! two hostile changes (a value replaced by a degenerate one, a token
//! dropped, a flag repeated or added), run as a child process. The oracle:
//! no panic or abort; a refusal is a clear error (`Error:` from the command,
//! `error:` from the argument parser); a success names no file of the case's
//! folder that does not exist.

use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A command still running after this was given a long job (say
/// `--episodes 1000000`): it is stopped and counted apart, not failed.
const TIME_LIMIT: Duration = Duration::from_secs(20);

/// Degenerate values of flags and operands.
const VALUES: [&str; 25] = [
    "",
    " ",
    "0",
    "-1",
    "1",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "18446744073709551615",
    "9223372036854775808",
    "4294967296",
    "99999999",
    "0.5",
    ",",
    "1,,2",
    "x",
    "é",
    "-",
    "--",
    "/nonexistent/x.toml",
    "DIR",
    "DIR/tiny.toml",
    "DIR/run/config.json",
    // A policy, shield fallback and teacher that plans from the whole traffic.
    "planner",
];

/// Flags a hostile change may add, with a value from [`VALUES`].
const FLAGS: [&str; 20] = [
    "--episodes",
    "--seed",
    "--workers",
    "--models",
    "--intruders",
    "--max-intruders",
    "--intruder-radius-nmi",
    "--los-detection",
    "--shield",
    "--precision",
    "--aircraft",
    "--kickstart",
    "--kickstart-coef",
    "--kickstart-floor",
    "--policy",
    "--scenario",
    "--out",
    "--records",
    "--jobs",
    "--stage-index",
];

/// What one command-line case came to.
#[derive(Debug, PartialEq, Eq)]
pub enum CliOutcome {
    Succeeded,
    Refused,
    /// Still running at [`TIME_LIMIT`]: a long job accepted, stopped.
    Stopped,
    /// A panic, an abort, an unclear refusal or a success naming a file
    /// that is not there: the reason.
    Failed(String),
}

/// The folder the cases run in: a tiny sector, a trained run of it, a
/// records folder.
pub struct CliCases {
    exe: PathBuf,
    dir: PathBuf,
}

impl CliCases {
    /// Prepares `dir` (a tiny sector and a two-episode training run of it).
    pub fn new(dir: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir.join("records"))?;
        std::fs::write(
            dir.join("tiny.toml"),
            "name = \"tiny\"\n[traffic]\naircraft = 3\ninterarrival_minutes = [1.0, 2.0]\n[[routes]]\nid = \"e\"\n\
             waypoints = [{ lat = 41.0, lon = -93.2 }, { lat = 41.0, lon = -92.8 }]\n[[routes]]\nid = \"n\"\n\
             waypoints = [{ lat = 40.85, lon = -93.0 }, { lat = 41.15, lon = -93.0 }]\n",
        )?;
        let cases = Self { exe: std::env::current_exe()?, dir: dir.to_path_buf() };
        let train = cases.argv(&[
            "train",
            "--scenario",
            "DIR/tiny.toml",
            "--episodes",
            "2",
            "--out",
            "DIR/run",
            "--quiet",
        ]);
        let status = Command::new(&cases.exe).args(&train).stdout(Stdio::null()).status()?;
        anyhow::ensure!(status.success(), "the command-line cases' training run failed");
        Ok(cases)
    }

    fn argv(&self, tokens: &[&str]) -> Vec<String> {
        let dir = self.dir.display().to_string();
        tokens.iter().map(|t| t.replace("DIR", &dir)).collect()
    }

    /// The valid commands the cases start from: each takes well under a second.
    fn bases() -> [&'static [&'static str]; 14] {
        [
            &["scenario", "list"],
            &["scenario", "info", "DIR/tiny.toml", "--json"],
            &["scenario", "draw", "DIR/tiny.toml", "--out", "DIR/map.svg"],
            &["scenario", "generate", "--family", "shared-fix", "--seed", "3", "--out", "DIR/gen.toml"],
            &["eval", "--scenario", "DIR/tiny.toml", "--policy", "hold", "--episodes", "2", "--json"],
            &["eval", "--scenario", "DIR/tiny.toml", "--policy", "DIR/run", "--episodes", "2"],
            &["eval", "--scenario", "DIR/tiny.toml", "--policy", "planner", "--episodes", "2"],
            &[
                "eval",
                "--scenario",
                "DIR/tiny.toml",
                "--policy",
                "rule",
                "--shield",
                "mvp",
                "--episodes",
                "2",
            ],
            &["train", "--scenario", "DIR/tiny.toml", "--episodes", "2", "--out", "DIR/t", "--quiet"],
            &["replay", "--scenario", "DIR/tiny.toml", "--policy", "mvp", "--out", "DIR/r.html"],
            &["study", "DIR/run"],
            &["study", "tables", "--records", "DIR/records"],
            &["reproduce", "--profile", "smoke", "--list-stages"],
            &["reproduce", "--profile", "real", "--list-stages", "--json"],
        ]
    }

    /// A hostile command line from `rng`.
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> Vec<String> {
        let bases = Self::bases();
        let mut argv: Vec<&str> = bases.choose(rng).copied().unwrap_or(&["scenario", "list"]).to_vec();
        // The subcommand's own words stay: the changes go to its arguments.
        let fixed = if matches!(argv[0], "scenario") || (argv[0] == "study" && argv.get(1) == Some(&"tables"))
        {
            2
        } else {
            1
        };
        for _ in 0..rng.gen_range(1..=2) {
            let value = *VALUES.choose(rng).unwrap_or(&"0");
            let n = argv.len();
            match rng.gen_range(0..4) {
                0 if n > fixed => {
                    let i = rng.gen_range(fixed..n);
                    if argv[i].starts_with("--") && i + 1 < n && !argv[i + 1].starts_with("--") {
                        argv[i + 1] = value;
                    } else {
                        argv[i] = value;
                    }
                }
                1 if n > fixed => {
                    argv.remove(rng.gen_range(fixed..n));
                }
                2 if n > fixed => {
                    let i = rng.gen_range(fixed..n);
                    argv.insert(i, argv[i]);
                }
                _ => {
                    let flag = *FLAGS.choose(rng).unwrap_or(&"--seed");
                    argv.extend([flag, value]);
                }
            }
        }
        self.argv(&argv)
    }

    /// Runs one command line and judges it.
    pub fn run(&self, argv: &[String]) -> std::io::Result<CliOutcome> {
        let mut child = Command::new(&self.exe)
            .args(argv)
            .current_dir(&self.dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let (out, err) = (drain(child.stdout.take()), drain(child.stderr.take()));
        let started = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait()? {
                break Some(status);
            }
            if started.elapsed() > TIME_LIMIT {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        let (out, err) = (out.join().unwrap_or_default(), err.join().unwrap_or_default());
        Ok(self.judge(status, &out, &err))
    }

    fn judge(&self, status: Option<std::process::ExitStatus>, out: &str, err: &str) -> CliOutcome {
        let Some(status) = status else { return CliOutcome::Stopped };
        if err.contains("panicked") || status.code() == Some(101) {
            return CliOutcome::Failed(format!("panic: {}", err.lines().next().unwrap_or("")));
        }
        let Some(code) = status.code() else {
            return CliOutcome::Failed(format!("killed by a signal: {status}"));
        };
        if code != 0 {
            let clear = err.starts_with("Error: ") || err.starts_with("error: ");
            return if clear {
                CliOutcome::Refused
            } else {
                CliOutcome::Failed(format!(
                    "unclear refusal: {}",
                    err.lines().next().unwrap_or("(nothing on stderr)")
                ))
            };
        }
        let dir = self.dir.display().to_string();
        for token in out.split(|c: char| c.is_whitespace() || matches!(c, ',' | '"' | '(' | ')' | '`')) {
            let path = token.trim_end_matches(['.', ':', ';']);
            if path.starts_with(&dir) && !Path::new(path).exists() {
                return CliOutcome::Failed(format!("names {path}, which does not exist"));
            }
        }
        CliOutcome::Succeeded
    }
}

/// Reads a child's pipe to its end on a thread (both pipes at once, so a
/// child filling one never blocks).
fn drain<R: std::io::Read + Send + 'static>(pipe: Option<R>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_string(&mut s);
        }
        s
    })
}

#[cfg(test)]
mod tests {
    use super::{CliCases, CliOutcome};
    use std::os::unix::process::ExitStatusExt;
    use std::process::ExitStatus;

    #[test]
    fn the_oracle_fails_panics_aborts_unclear_refusals_and_files_not_there() {
        let dir = std::env::temp_dir().join(format!("xtask-cli-judge-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("here.json"), "{}").unwrap();
        let cases = CliCases { exe: "xtask".into(), dir: dir.clone() };
        let exit = |code: i32| Some(ExitStatus::from_raw(code << 8));
        let d = dir.display();
        assert_eq!(cases.judge(exit(0), &format!("wrote {d}/here.json."), ""), CliOutcome::Succeeded);
        assert_eq!(cases.judge(exit(1), "", "Error: --episodes must be at least 1"), CliOutcome::Refused);
        assert_eq!(cases.judge(exit(2), "", "error: unexpected argument '--x' found"), CliOutcome::Refused);
        assert_eq!(cases.judge(None, "", ""), CliOutcome::Stopped);
        let failed = |o: CliOutcome| matches!(o, CliOutcome::Failed(_));
        assert!(failed(cases.judge(exit(101), "", "thread 'main' panicked at src/x.rs:1:1")));
        assert!(failed(cases.judge(Some(ExitStatus::from_raw(6)), "", "")), "SIGABRT");
        assert!(failed(cases.judge(exit(1), "", "something went wrong")));
        assert!(failed(cases.judge(exit(0), &format!("weights: {d}/best.safetensors (best)"), "")));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
