//! A training run killed (`kill -9`) at any point and resumed ends exactly as
//! an uninterrupted run: the same final checkpoint, best weights and episode
//! log, byte for byte.

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

const SECTOR: &str = "name = \"tiny\"\n[traffic]\naircraft = 4\ninterarrival_minutes = [1.0, 2.0]\n\
[[routes]]\nid = \"e\"\nwaypoints = [{ lat = 41.0, lon = -93.3 }, { lat = 41.0, lon = -92.7 }]\n\
[[routes]]\nid = \"n\"\nwaypoints = [{ lat = 40.8, lon = -93.0 }, { lat = 41.2, lon = -93.0 }]\n";

fn train(sector: &Path, out: &Path, resume: bool) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.args(["train", "--scenario", sector.to_str().unwrap(), "--episodes", "40", "--models", "2"]);
    c.args(["--episodes-per-update", "4", "--checkpoint-every", "8", "--workers", "2", "--quiet"]);
    c.args(["--minibatch", "256", "--out", out.to_str().unwrap()]);
    if resume {
        c.arg("--resume");
    }
    c
}

fn rows(out: &Path) -> usize {
    std::fs::read_to_string(out.join("episodes.csv")).map_or(0, |t| t.lines().count())
}

/// Waits until `ready` holds (or the child ends or 60 s pass), then kills the child.
fn kill_when(mut child: Child, ready: impl Fn() -> bool) {
    let start = Instant::now();
    while !ready() && child.try_wait().unwrap().is_none() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(2));
    }
    let _ = child.kill();
    let _ = child.wait();
}

fn temporary_checkpoint(out: &Path) -> bool {
    std::fs::read_dir(out).into_iter().flatten().flatten().any(|e| {
        let name = e.file_name();
        let name = name.to_string_lossy();
        name.starts_with(".checkpoint.safetensors.tmp") || name.starts_with(".best.safetensors.tmp")
    })
}

#[test]
fn killed_and_resumed_training_equals_an_uninterrupted_run() {
    let dir: PathBuf = std::env::temp_dir().join(format!("xtask-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sector = dir.join("tiny.toml");
    std::fs::write(&sector, SECTOR).unwrap();
    let (whole, killed) = (dir.join("whole"), dir.join("killed"));
    assert!(train(&sector, &whole, false).status().unwrap().success());

    let checkpoint = killed.join("checkpoint.safetensors");
    // Before anything is written, then after the first rows but before the
    // first checkpoint, then during a checkpoint write (when one is caught),
    // then between two checkpoints.
    kill_when(train(&sector, &killed, true).spawn().unwrap(), || true);
    kill_when(train(&sector, &killed, true).spawn().unwrap(), || rows(&killed) >= 3 && !checkpoint.exists());
    kill_when(train(&sector, &killed, true).spawn().unwrap(), || temporary_checkpoint(&killed));
    kill_when(train(&sector, &killed, true).spawn().unwrap(), || rows(&killed) >= 30);
    let status = train(&sector, &killed, true).status().unwrap();
    assert!(status.success());

    let differ: Vec<&str> = ["checkpoint.safetensors", "episodes.csv", "best.json", "config.json"]
        .into_iter()
        .filter(|file| std::fs::read(whole.join(file)).ok() != std::fs::read(killed.join(file)).ok())
        .collect();
    assert!(differ.is_empty(), "{differ:?} differ after kills and resumes (kept in {})", dir.display());
    assert!(!temporary_checkpoint(&killed), "a temporary file was left behind");
    std::fs::remove_dir_all(dir).ok();
}
