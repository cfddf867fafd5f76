//! The command line, run as a user would.

use std::process::Command;

fn xtask(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_xtask")).args(args).output().expect("runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Writes a tiny sector (two 20 nmi routes crossing at 90°, 3 aircraft)
/// into `dir`: training on it takes seconds.
fn tiny_sector(dir: &std::path::Path) -> std::path::PathBuf {
    let sector = dir.join("tiny.toml");
    std::fs::write(
        &sector,
        "name = \"tiny\"\n[traffic]\naircraft = 3\ninterarrival_minutes = [1.0, 2.0]\n[[routes]]\nid = \"e\"\nwaypoints = [{ lat = 41.0, lon = -93.2 }, { lat = 41.0, lon = -92.8 }]\n[[routes]]\nid = \"n\"\nwaypoints = [{ lat = 40.85, lon = -93.0 }, { lat = 41.15, lon = -93.0 }]\n",
    )
    .unwrap();
    sector
}

#[test]
fn scenario_list_and_info() {
    let (ok, out, _) = xtask(&["scenario", "list"]);
    assert!(ok);
    assert_eq!(out.lines().count(), 4);
    let (ok, out, _) = xtask(&["scenario", "info", "d", "--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["routes"], 7);
    assert_eq!(v["intersections"], 8);
}

#[test]
fn scenario_draw_and_export_write_files() {
    let dir = std::env::temp_dir().join(format!("xtask-cli-{}", std::process::id()));
    let svg = dir.join("b.svg");
    let scn = dir.join("b.scn");
    assert!(xtask(&["scenario", "draw", "b", "--out", svg.to_str().unwrap()]).0);
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    assert!(xtask(&["scenario", "export-bluesky", "b", "--seed", "5", "--out", scn.to_str().unwrap()]).0);
    assert_eq!(std::fs::read_to_string(&scn).unwrap().matches(">CRE ").count(), 50);
    let generated = dir.join("merge.toml");
    let g = generated.to_str().unwrap();
    let (ok, out, err) =
        xtask(&["scenario", "generate", "--family", "shallow-merge", "--seed", "3", "--out", g]);
    assert!(ok && out.contains("3 routes, 2 crossings, 1 merges"), "{out}{err}");
    let (ok, out, _) = xtask(&["scenario", "info", g]);
    assert!(ok && out.contains("gen-shallow-merge-3"), "{out}");
    let (ok, _, err) = xtask(&["scenario", "generate", "--family", "spaghetti", "--out", g]);
    assert!(!ok && err.contains("unknown --family `spaghetti`: expected shared-fix, shallow-merge"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_sector_file_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("xtask-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.toml");
    std::fs::write(&f, "name = \"x\"\n[[routes]]\nid = \"1\"\nwaypoints = [{ lat = 100.0, lon = 0.0 }]\n")
        .unwrap();
    let (ok, _, err) = xtask(&["scenario", "info", f.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains("bad.toml") && err.contains("routes[0].waypoints[0].lat"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn eval_prints_json_scores() {
    let (ok, out, err) =
        xtask(&["eval", "--scenario", "a", "--policy", "rule", "--episodes", "3", "--seed", "9", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["mean_score"].as_f64().unwrap() <= 50.0);
    assert!(v["median_score"].is_number());
    assert!(v["los_pairs"].is_u64() && v["aircraft_lost"].is_u64());
    assert_eq!(v["los_detection"], "exact");
    // The paper's check counts no more losses than exact detection.
    let (ok, out, err) = xtask(&[
        "eval",
        "--scenario",
        "a",
        "--policy",
        "random",
        "--episodes",
        "3",
        "--seed",
        "9",
        "--json",
        "--los-detection",
        "intruders-at-steps",
    ]);
    assert!(ok, "{err}");
    let p: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(p["los_detection"], "intruders-at-steps");
    assert!(p["aircraft_lost"].as_u64().unwrap() > 0);
    let (ok, _, err) = xtask(&["eval", "--scenario", "a", "--policy", "magic", "--episodes", "1"]);
    assert!(!ok && err.contains("unknown policy"), "{err}");
}

/// `shielded-NAME` names the baseline under the MVP shield: as a policy it
/// flies what `--policy NAME --shield mvp` flies, and it can be a shield's
/// fallback.
#[test]
fn a_shielded_controller_flies_as_its_baseline_under_the_mvp_shield() {
    let flown = |args: &[&str]| -> serde_json::Value {
        let mut all = vec!["eval", "--scenario", "a", "--episodes", "2", "--seed", "4", "--json"];
        all.extend_from_slice(args);
        let (ok, out, err) = xtask(&all);
        assert!(ok, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    let alone = flown(&["--policy", "hold"]);
    let named = flown(&["--policy", "shielded-hold"]);
    let spelled = flown(&["--policy", "hold", "--shield", "mvp"]);
    for field in ["mean_score", "aircraft_lost", "mean_delay_s", "min_separation_nmi"] {
        assert_eq!(named[field], spelled[field], "{field}");
    }
    assert!(named["mean_score"].as_f64() > alone["mean_score"].as_f64(), "the shield acts on Hold in case A");
    let caught = flown(&["--policy", "hold", "--shield", "shielded-rule"]);
    assert!(caught["mean_score"].as_f64() > alone["mean_score"].as_f64());
}

#[test]
fn train_resume_and_evaluate_a_run() {
    let dir = std::env::temp_dir().join(format!("xtask-train-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sector = dir.join("small.toml");
    std::fs::write(
        &sector,
        "name = \"small\"\n[traffic]\naircraft = 4\n[[routes]]\nid = \"e\"\nwaypoints = [{ lat = 41.0, lon = -93.4 }, { lat = 41.0, lon = -92.6 }]\n[[routes]]\nid = \"n\"\nwaypoints = [{ lat = 40.7, lon = -93.0 }, { lat = 41.3, lon = -93.0 }]\n",
    )
    .unwrap();
    let run = dir.join("run");
    let (s, r) = (sector.to_str().unwrap(), run.to_str().unwrap());
    // `train` of this run to `episodes` with `models` reward functions and `extra` flags.
    let train = |episodes: &str, models: &str, extra: &[&str]| {
        let mut args =
            vec!["train", "--scenario", s, "--episodes", episodes, "--models", models, "--out", r, "--quiet"];
        args.extend(extra);
        xtask(&args)
    };
    let (ok, _, err) = train("4", "2", &["--checkpoint-every", "4"]);
    assert!(ok, "{err}");
    let (ok, _, err) = train("8", "2", &["--resume"]);
    assert!(ok, "{err}");
    let log = std::fs::read_to_string(run.join("episodes.csv")).unwrap();
    let episodes: Vec<&str> = log.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(episodes, ["0", "1", "2", "3", "4", "5", "6", "7"], "one row per episode, none repeated");
    let (ok, out, err) =
        xtask(&["eval", "--scenario", s, "--policy", r, "--models", "2", "--episodes", "2", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["mean_score"].as_f64().unwrap() <= 4.0);
    // A mismatched resume is refused with the field named.
    let (ok, _, err) = train("9", "3", &["--resume"]);
    assert!(!ok && err.contains("models"), "{err}");
    // So is one with another attention form, the default named although files leave it out.
    let (ok, _, err) = train("9", "2", &["--attention", "authors", "--resume"]);
    assert!(!ok && err.contains("attention = \"scaled\""), "{err}");
    let (ok, _, err) = xtask(&["train", "--scenario", s, "--episodes", "1", "--out", r, "--attention", "x"]);
    assert!(!ok && err.contains("unknown --attention `x`"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_kickstarted_run_logs_its_teachers_cross_entropy_until_its_schedule_ends() {
    let dir = std::env::temp_dir().join(format!("xtask-kickstart-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sector = tiny_sector(&dir);
    let run = dir.join("run");
    let (s, r) = (sector.to_str().unwrap(), run.to_str().unwrap());
    let train = |episodes: &str, extra: &[&str]| {
        let mut args = vec!["train", "--scenario", s, "--episodes", episodes, "--out", r, "--quiet"];
        args.extend(extra);
        xtask(&args)
    };
    let teacher = [
        "--kickstart",
        "planner",
        "--kickstart-episodes",
        "4",
        "--episodes-per-update",
        "2",
        "--models",
        "1",
    ];
    let (ok, _, err) = train("6", &teacher);
    assert!(ok, "{err}");
    let mut log = csv::Reader::from_path(run.join("episodes.csv")).unwrap();
    let column = log.headers().unwrap().iter().position(|h| h == "teacher_ce_m0").expect("a teacher column");
    let cells: Vec<String> = log.records().map(|r| r.unwrap()[column].to_string()).collect();
    // Updates after 0 and 2 episodes have a teacher (weights 1 and 0.5); after 4, none.
    assert_eq!(cells.len(), 6);
    assert!(cells[..4].iter().all(|c| c.parse::<f32>().is_ok_and(|v| v > 0.0)), "{cells:?}");
    assert!(cells[4..].iter().all(String::is_empty), "{cells:?}");
    // A resume without the teacher is refused, naming it.
    let (ok, _, err) = train("8", &["--resume", "--episodes-per-update", "2", "--models", "1"]);
    assert!(!ok && err.contains("kickstart"), "{err}");
    // With a floor the teacher is consulted past the schedule's end.
    std::fs::remove_dir_all(&run).unwrap();
    let kept = ["--kickstart", "rule", "--kickstart-episodes", "2", "--kickstart-floor", "0.5"];
    let (ok, _, err) = train("6", &[&kept[..], &teacher[4..]].concat());
    assert!(ok, "{err}");
    let mut log = csv::Reader::from_path(run.join("episodes.csv")).unwrap();
    let cells: Vec<String> = log.records().map(|r| r.unwrap()[column].to_string()).collect();
    assert_eq!(cells.len(), 6);
    assert!(cells.iter().all(|c| c.parse::<f32>().is_ok_and(|v| v > 0.0)), "{cells:?}");
    // The shielded rule teaches too, and its name is kept in the run's settings.
    std::fs::remove_dir_all(&run).unwrap();
    let shielded = ["--kickstart", "shielded-rule", "--kickstart-episodes", "4"];
    let (ok, _, err) = train("2", &[&shielded[..], &teacher[4..]].concat());
    assert!(ok, "{err}");
    let config = std::fs::read_to_string(run.join("config.json")).unwrap();
    assert!(config.contains("\"shielded-rule\""), "{config}");
    let mut log = csv::Reader::from_path(run.join("episodes.csv")).unwrap();
    let cells: Vec<String> = log.records().map(|r| r.unwrap()[column].to_string()).collect();
    assert!(cells.iter().all(|c| c.parse::<f32>().is_ok_and(|v| v > 0.0)), "{cells:?}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn best_weights_are_those_of_the_best_rolling_window() {
    let dir = std::env::temp_dir().join(format!("xtask-best-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sector = tiny_sector(&dir);
    let run = dir.join("run");
    // Training on the tiny sector to `episodes`, with `extra` flags.
    let train = |episodes: &str, extra: &str| {
        let (sector, run) = (sector.to_str().unwrap(), run.to_str().unwrap());
        let mut args =
            vec!["train", "--scenario", sector, "--episodes", episodes, "--models", "1", "--out", run];
        args.extend(["--episodes-per-update", "10", "--minibatch", "256", extra]);
        let (ok, _, err) = xtask(&args);
        assert!(ok, "{err}");
        err
    };
    let scores = || -> Vec<f64> {
        let log = std::fs::read_to_string(run.join("episodes.csv")).unwrap();
        log.lines().skip(1).map(|l| l.split(',').nth(2).unwrap().parse().unwrap()).collect()
    };
    train("170", "--quiet");
    let scores_170 = scores();
    assert_eq!(scores_170.len(), 170);
    // The first full 150-episode window with the highest mean.
    let means: Vec<f64> = (149..170).map(|e| scores_170[e - 149..=e].iter().sum::<f64>() / 150.0).collect();
    let top = means.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let expected = 149 + means.iter().position(|&m| m > top - 1e-9).unwrap();
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("best.json")).unwrap()).unwrap();
    assert_eq!(usize::try_from(info["episode"].as_u64().unwrap()).unwrap(), expected, "means {means:?}");
    assert!((info["rolling_mean"].as_f64().unwrap() - top).abs() < 1e-9);
    assert_eq!(info["window"], 150);
    assert!(run.join("best.safetensors").exists() && run.join("checkpoint.safetensors").exists());

    // The best weights are those that played the best window's last
    // episode: the learner's state before the update after its batch, which
    // is byte for byte the latest checkpoint of the same run stopped at that
    // batch's first episode (the learning rate held, so the budget does not
    // change the updates).
    let held = |run: &std::path::Path, episodes: &str| {
        let (sector, run) = (sector.to_str().unwrap(), run.to_str().unwrap());
        let args = [
            "train",
            "--scenario",
            sector,
            "--episodes",
            episodes,
            "--models",
            "1",
            "--out",
            run,
            "--episodes-per-update",
            "10",
            "--minibatch",
            "256",
            "--anneal-lr",
            "false",
            "--quiet",
        ];
        let (ok, _, err) = xtask(&args);
        assert!(ok, "{err}");
    };
    let (full, stopped) = (dir.join("held-170"), dir.join("held-stopped"));
    held(&full, "170");
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("best.json")).unwrap()).unwrap();
    let batch_start = info["episode"].as_u64().unwrap() / 10 * 10;
    held(&stopped, &batch_start.to_string());
    let best = std::fs::read(full.join("best.safetensors")).unwrap();
    assert!(
        best == std::fs::read(stopped.join("checkpoint.safetensors")).unwrap(),
        "best.safetensors is not the state that played episodes {batch_start}.."
    );

    // Resumed, the progress line (plain: stderr is not a terminal here) shows
    // the rolling mean of the whole log at once, not "-" until 150 new episodes.
    let err = train("180", "--resume");
    let scores_180 = scores();
    assert_eq!(scores_180.len(), 180);
    let mean = scores_180[30..].iter().sum::<f64>() / 150.0;
    let last = err.lines().rev().find(|l| l.contains("180/180 episodes")).unwrap_or_else(|| panic!("{err}"));
    assert!(last.contains(&format!("score(150) {mean:.2},")), "expected {mean:.2} in {last}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_converge_profile_trains_each_case_on_its_own_budget() {
    let (ok, list, err) = xtask(&["reproduce", "--profile", "converge", "--list-stages", "--json"]);
    assert!(ok, "{err}");
    let list: Vec<serde_json::Value> = serde_json::from_str(&list).unwrap();
    // 4 cases × 2 trainings, and 11 test cells (6 alone, 5 shielded) × 2 detections each.
    assert_eq!(list.len(), 4 * 2 + 4 * 11 * 2);
    let names: Vec<&str> = list.iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert!(
        names.contains(&"train-d-m3-i6-d2mav-a")
            && names.contains(&"test-c-m3-i6-maasa-exact-shield-mvp-later-loss")
    );
    // The budgets sized from the study: A 1,000, B, C and D 3,000 episodes.
    for (case, budget) in [("a", 1_000), ("b", 3_000), ("c", 3_000), ("d", 3_000)] {
        for framework in ["maasa", "d2mav-a"] {
            let name = format!("train-{case}-m3-i6-{framework}");
            let stage = list.iter().find(|s| s["name"] == name.as_str()).unwrap();
            assert_eq!(stage["episodes"], budget, "{name}");
        }
    }
    assert!(list
        .iter()
        .filter(|s| s["name"].as_str().unwrap().starts_with("test"))
        .all(|s| s.get("episodes").is_none()));
}

/// The smoke profile's stages (`reproduce --profile smoke --list-stages`):
/// 8 conditions × 2 trainings, + tests under 2 detections: 4 main
/// conditions × (6 policies alone + 5 shielded) and 4 sweeps × 2
/// frameworks; + a real sector's training and its 6 tests.
const SMOKE_STAGES: usize = 16 + 2 * (4 * 11 + 4 * 2) + 7;

#[test]
fn reproduce_smoke_every_table_and_one_report_apart_or_killed() {
    let dir = std::env::temp_dir().join(format!("xtask-smoke-{}", std::process::id()));
    let (ok, _, err) = xtask(&["reproduce", "--profile", "smoke", "--out", dir.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for heading in [
        "Table IV",
        "Table V ",
        "Table VI ",
        "Table VII",
        "Tables VIII–IX",
        "Real time",
        "Stage times",
        "Profile **Smoke**",
        "## Real airspace",
    ] {
        assert!(report.contains(heading), "report lacks {heading}");
    }
    assert!(!report.contains("not run"), "smoke runs every cell:\n{report}");
    for fig in ["fig4-airborne", "fig5-learning-a", "fig5-learning-d", "fig6-los-models"] {
        for ext in ["png", "svg"] {
            let f = dir.join("figures").join(format!("{fig}.{ext}"));
            assert!(std::fs::metadata(&f).map(|m| m.len() > 1000).unwrap_or(false), "{}", f.display());
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["budget"]["profile"], "Smoke");
    // Every stage keeps its time, so budgets are sized from measured runs.
    let times = summary["stage_seconds"].as_array().expect("summary has stage times");
    assert_eq!(times.len(), SMOKE_STAGES);
    assert!(times.iter().all(|t| t[1].as_f64().is_some_and(|s| s >= 0.0)), "{times:?}");
    assert!(report.contains("| train-a-m3-i6-maasa | 2 |"), "{report}");
    assert!(report.contains("| train-real-jp-central-maasa | 2 |"), "{report}");
    let real = report.split("## Real airspace").nth(1).and_then(|s| s.split("\n## ").next()).unwrap();
    assert!(real.contains("| jp-central | ") && real.contains(" lost, ") && real.contains(" % |"), "{real}");
    // ... and the machine it computed on: one here, named once in the header.
    let machines = summary["stage_machines"].as_array().expect("summary has stage machines");
    let machine = machines[0][1].as_str().expect("a stage names its machine");
    assert!(machines.iter().all(|m| m[1] == machine), "{machines:?}");
    assert!(report.contains(&format!("Computed on {machine} (a seeded run")), "{report}");
    assert_eq!(std::fs::read_dir(dir.join("stages")).unwrap().count(), SMOKE_STAGES);
    assert!(report.contains("What the paper's check misses") && report.contains("## Conventions"));
    let shield = report.split("## Runtime assurance").nth(1).and_then(|s| s.split("\n## ").next());
    let shield = shield.expect("report has the runtime-assurance table");
    assert!(shield.contains("| A | maasa |") && shield.contains(" % |"), "{shield}");
    // A second run finds every stage done: no training log changes.
    let log = dir.join("runs").join("a-m3-i6-maasa").join("episodes.csv");
    let before = std::fs::read(&log).unwrap();
    let (ok, _, err) = xtask(&["reproduce", "--profile", "smoke", "--out", dir.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    assert_eq!(std::fs::read(&log).unwrap(), before);

    // The same profile as separate processes, one stage each (as a job
    // array runs it), wave by wave and two at a time, then `--collect`.
    let apart = dir.with_extension("apart");
    let out = apart.to_str().unwrap();
    let (ok, list, err) = xtask(&["reproduce", "--profile", "smoke", "--list-stages", "--json"]);
    assert!(ok, "{err}");
    let list: Vec<serde_json::Value> = serde_json::from_str(&list).unwrap();
    assert_eq!(list.len(), SMOKE_STAGES);
    let (ok, _, err) = xtask(&["reproduce", "--profile", "smoke", "--out", out, "--collect", "--quiet"]);
    let unfinished = format!("{SMOKE_STAGES} of {SMOKE_STAGES} stages are not finished");
    assert!(!ok && err.contains(&unfinished), "{err}");
    for wave in 0..=1 {
        let mut indices: Vec<String> =
            list.iter().filter(|s| s["wave"] == wave).map(|s| s["index"].to_string()).collect();
        // Two processes that pick the same stage: one runs it, the other is refused, nothing corrupts.
        indices.insert(1, indices[0].clone());
        for pair in indices.chunks(2) {
            let children: Vec<_> = pair
                .iter()
                .map(|i| {
                    Command::new(env!("CARGO_BIN_EXE_xtask"))
                        .args([
                            "reproduce",
                            "--profile",
                            "smoke",
                            "--out",
                            out,
                            "--quiet",
                            "--stage-index",
                            i,
                        ])
                        .output()
                })
                .collect();
            for child in children {
                let child = child.unwrap();
                let err = String::from_utf8_lossy(&child.stderr);
                assert!(
                    child.status.success() || err.contains("held by another process running stage"),
                    "{err}"
                );
            }
        }
    }
    let (ok, _, err) = xtask(&["reproduce", "--profile", "smoke", "--out", out, "--collect", "--quiet"]);
    assert!(ok, "{err}");
    assert_eq!(report_without_timings(&apart), report_without_timings(&dir), "stages apart + collect");

    // Killed (`kill -9`) at several points, rerun each time: the same report.
    let killed = dir.with_extension("killed");
    let out = killed.to_str().unwrap();
    let finished = |n: usize| std::fs::read_dir(killed.join("stages")).map_or(0, |d| d.count()) >= n;
    let training = || {
        std::fs::read_dir(killed.join("runs"))
            .into_iter()
            .flatten()
            .flatten()
            .any(|r| r.path().join("episodes.csv").exists() && !r.path().join("best.json").exists())
    };
    for ready in [&(|| true) as &dyn Fn() -> bool, &|| finished(3), &training, &|| finished(40)] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(["reproduce", "--profile", "smoke", "--out", out, "--quiet"])
            .spawn()
            .unwrap();
        let start = std::time::Instant::now();
        while !ready() && child.try_wait().unwrap().is_none() && start.elapsed().as_secs() < 120 {
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        let _ = child.kill();
        let _ = child.wait();
    }
    let (ok, _, err) = xtask(&["reproduce", "--profile", "smoke", "--out", out, "--quiet"]);
    assert!(ok, "{err}");
    assert_eq!(report_without_timings(&killed), report_without_timings(&dir), "killed and rerun");
    for d in [dir, apart, killed] {
        std::fs::remove_dir_all(d).ok();
    }
}

/// A report with its measured timings (wall time, real-time latency, stage times) blanked.
fn report_without_timings(dir: &std::path::Path) -> String {
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let (head, times) = report.split_once("\n## Stage times").expect("report has its stage times");
    let rest = times.find("\n## ").map_or("", |i| &times[i..]);
    format!("{head}{rest}")
        .lines()
        .map(|l| match (l.find("Wall time"), l.find("Stages run apart")) {
            _ if l.starts_with("Case D at its peak") => "(real time)",
            (Some(i), _) | (None, Some(i)) => &l[..i],
            (None, None) => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn eval_records_replay_without_simulating() {
    let dir = std::env::temp_dir().join(format!("xtask-replay-{}", std::process::id()));
    let records = dir.join("records");
    let (ok, _, err) = xtask(&[
        "eval",
        "--scenario",
        "b",
        "--policy",
        "hold",
        "--episodes",
        "2",
        "--save-records",
        records.to_str().unwrap(),
        "--records",
        "1",
    ]);
    assert!(ok, "{err}");
    let record = std::fs::read_dir(&records).unwrap().next().unwrap().unwrap().path();
    let html = dir.join("b.html");
    let (ok, out, err) = xtask(&[
        "replay",
        "--scenario",
        "b",
        "--record",
        record.to_str().unwrap(),
        "--out",
        html.to_str().unwrap(),
        "--svg",
        "600",
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("b.html") && out.contains("b.svg"), "{out}");
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>") && page.contains("id=\"data\""));
    assert!(std::fs::read_to_string(dir.join("b.svg")).unwrap().contains("class=\"aircraft\""));
    let (ok, _, err) = xtask(&[
        "replay",
        "--scenario",
        "b",
        "--record",
        html.to_str().unwrap(),
        "--out",
        html.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("not an episode record"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bench_reports_ours_beside_a_torch_run() {
    // A stand-in for Python with PyTorch: answers the import probe, then prints
    // the script's JSON line with fixed timings.
    let dir = std::env::temp_dir().join(format!("xtask-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fake = dir.join("python");
    let line = r#"{"torch": "fake", "threads": 2, "runs": {"f32": {"inference_s": {"1": 0.5, "32": 0.5, "256": 0.5}, "ppo_step_s": 7.0}}}"#;
    std::fs::write(&fake, format!("#!/bin/sh\n[ \"$1\" = -c ] && exit 0\necho '{line}'\n")).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let json = dir.join("bench.json");
    let args = ["bench", "--reps", "1", "--updates", "1", "--slots", "2", "--precision", "f32"];
    let (ok, out, err) =
        xtask(&[&args[..], &["--python", fake.to_str().unwrap(), "--json", json.to_str().unwrap()]].concat());
    assert!(ok, "{err}");
    assert!(out.contains("PyTorch fake on 2 threads"), "{out}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let f32_run = &v["ours"][0];
    assert_eq!(f32_run["precision"], "f32");
    let ours = f32_run["ppo_step_s"].as_f64().unwrap();
    assert_eq!(v["torch"]["runs"]["f32"]["ppo_step_s"], 7.0);
    assert!(ours > 0.0 && f32_run["case_a_agent_steps_per_s"].as_f64().unwrap() > 0.0);
    // The speed-up printed is PyTorch's time over ours.
    let ppo = out.lines().find(|l| l.starts_with("f32 PPO step")).unwrap();
    assert!(ppo.ends_with(&format!("{:.2}x", 7.0 / ours)), "{ppo}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn stress_tables_every_policy_at_every_density() {
    let dir = std::env::temp_dir().join(format!("xtask-stress-{}", std::process::id()));
    let args = ["stress", "--scenario", "a", "--policy", "hold,mvp", "--shield", "mvp", "--episodes", "1"];
    let (ok, out, err) =
        xtask(&[&args[..], &["--levels", "3-6x6,1-2x12", "--out", dir.to_str().unwrap()]].concat());
    assert!(ok, "{out}{err}");
    let csv = std::fs::read_to_string(dir.join("stress-a.csv")).unwrap();
    // A header, then 4 policies (2 and 2 shielded) × 2 levels.
    assert_eq!(csv.lines().count(), 1 + 8, "{csv}");
    assert!(csv.lines().any(|l| l.starts_with("hold + shield(mvp),1.0,2.0,12,1,")), "{csv}");
    for f in ["stress-a.md", "stress-a-reached.png", "stress-a-lost.svg", "stress-a-los-bound.svg"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let (ok, _, err) = xtask(&["stress", "--levels", "2-1x50", "--out", dir.to_str().unwrap()]);
    assert!(!ok && err.contains("--levels: `2-1x50` is not MIN-MAXxAIRCRAFT with 0 < MIN <= MAX"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn fuzzed_sector_files_checkpoints_and_command_lines_never_panic() {
    let dir = std::env::temp_dir().join(format!("xtask-fuzz-{}", std::process::id()));
    let (ok, out, err) = xtask(&["fuzz", "--cases", "2000", "--seed", "7", "--out", dir.to_str().unwrap()]);
    assert!(ok, "{out}{err}");
    assert!(out.contains("0 panics, 0 over 2 s of CPU"), "{out}");
    assert!(out.contains("(0 damaged and still loadable)"), "{out}");
    assert!(out.contains("20 command-line cases (") && out.contains("): 0 failed"), "{out}");
    std::fs::remove_dir_all(dir).ok();
}

/// The reliability probe's command lines (shared/reliability/cli-panics.txt)
/// are clear errors: no panic, no abort, no success that wrote nothing.
#[test]
fn hostile_command_lines_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("xtask-hostile-{}", std::process::id()));
    let out = dir.join("o");
    let o = out.to_str().unwrap();
    let train = |extra: &[&str]| {
        let mut a = vec!["train", "--scenario", "a", "--episodes", "3", "--quiet", "--out", o];
        a.extend_from_slice(extra);
        xtask(&a)
    };
    for (extra, says) in [
        (&["--workers", "18446744073709551615"][..], "--workers"),
        (&["--workers", "9223372036854775808"], "--workers"),
        (&["--workers", "1000000"], "--workers must be 1 to 1024"),
        (&["--aircraft", "18446744073709551615"], "aircraft"),
        (&["--aircraft", "1000000000"], "aircraft"),
        (
            &["--kickstart", "oracle"],
            "--kickstart: unknown controller `oracle`: expected a baseline (random, hold, rule, rule-shared, mvp, planner), alone or as shielded-NAME",
        ),
        (&["--kickstart", "rule", "--kickstart-coef", "0"], "--kickstart-coef must be a positive number"),
        (&["--kickstart", "rule", "--kickstart-coef", "NaN"], "--kickstart-coef must be a positive number"),
        (&["--kickstart", "rule", "--kickstart-episodes", "0"], "--kickstart-episodes must be at least 1"),
        (&["--kickstart", "rule", "--kickstart-floor", "2"], "--kickstart-floor must be a number from 0 to"),
        (
            &["--kickstart", "rule", "--kickstart-floor", "NaN"],
            "--kickstart-floor must be a number from 0 to",
        ),
        (
            &["--kickstart", "rule", "--kickstart-critical", "0"],
            "--kickstart-critical must be a positive number",
        ),
        (
            &["--kickstart", "rule", "--kickstart-critical", "NaN"],
            "--kickstart-critical must be a positive number",
        ),
        (&["--delay-reward", "0.5"], "--delay-reward must be a number <= 0, got 0.5"),
        (&["--delay-reward", "NaN"], "--delay-reward must be a number <= 0"),
    ] {
        let (ok, _, err) = train(extra);
        assert!(
            !ok && err.starts_with("Error:") && err.contains(says) && !err.contains("panicked"),
            "{extra:?}: {err}"
        );
    }
    let (ok, _, err) = xtask(&["train", "--scenario", "a", "--episodes", "0", "--out", o]);
    assert!(!ok && err.contains("--episodes must be at least 1"), "{err}");
    let (ok, _, err) = train(&["--precision", "fp8"]);
    assert!(!ok && err.contains("`fp8` is not a precision: f32, bf16 or auto"), "{err}");
    if !learning::Precision::Bf16.supported() {
        // Asked for where it cannot run, bf16 is refused with why (never a SIGILL).
        let (ok, _, err) = train(&["--precision", "bf16"]);
        assert!(!ok && err.contains("needs Intel AMX") && !err.contains("panicked"), "{err}");
    }
    let replay = dir.join("r.html");
    let (ok, _, err) =
        xtask(&["replay", "--scenario", "a", "--models", "6", "--out", replay.to_str().unwrap()]);
    assert!(!ok && err.contains("--models must be 1 to 5") && !err.contains("panicked"), "{err}");
    let (ok, _, err) = xtask(&["reproduce", "--profile", "smoke", "--jobs", "0", "--out", o]);
    assert!(!ok && err.contains("--jobs must be 1 to 1024, got 0"), "{err}");
    for (shield, says) in [
        ("tcas", "unknown shield `tcas`: expected FALLBACK[:RULE[:HOLD]]; unknown controller `tcas`"),
        (
            "mvp:sometimes",
            "unknown shield substitution `sometimes`: expected always, fallback-safe, later-loss",
        ),
        ("mvp:always:-5", "the hold after an override must be whole seconds, 0 or more (not `-5`)"),
    ] {
        let (ok, _, err) = xtask(&["eval", "--scenario", "a", "--policy", "hold", "--shield", shield]);
        assert!(!ok && err.contains("--shield") && err.contains(says), "{err}");
    }
    // A device is never replaced by a regular file.
    let (ok, _, err) = xtask(&["scenario", "draw", "a", "--out", "/dev/full"]);
    assert!(!ok && err.contains("not a regular file"), "{err}");
    assert!(!std::fs::metadata("/dev/full").unwrap().is_file());

    // Two trainings on one folder: the second is refused while the first runs.
    let busy = dir.join("busy");
    let b = busy.to_str().unwrap();
    let mut first = std::process::Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["train", "--scenario", "a", "--episodes", "400", "--quiet", "--out", b])
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !busy.join("config.json").exists() && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let (ok, _, err) =
        xtask(&["train", "--scenario", "a", "--episodes", "400", "--quiet", "--out", b, "--resume"]);
    let _ = first.kill();
    let _ = first.wait();
    assert!(!ok && err.contains("held by another training run"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn import_airways_lists_then_writes_a_sector_that_loads() {
    let dir = std::env::temp_dir().join(format!("xtask-awy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let awy = dir.join("awy.dat");
    // Two high airways crossing at MID (J1 west–east, J2 south–north), and a low one.
    std::fs::write(
        &awy,
        "I\n640 Version - test data, GPL\n\
         WEST 41.0 -95.0 MID 41.0 -93.0 2 180 450 J1\n\
         MID 41.0 -93.0 EAST 41.0 -91.0 2 180 450 J1\n\
         SOUTH 40.0 -93.0 MID 41.0 -93.0 2 180 450 J2\n\
         MID 41.0 -93.0 NORTH 42.0 -93.0 2 180 450 J2\n\
         WEST 41.0 -95.0 NORTH 42.0 -93.0 1 050 180 V9\n99\n",
    )
    .unwrap();
    let (a, out) = (awy.to_str().unwrap(), dir.join("x.toml"));
    let (ok, list, err) = xtask(&["scenario", "import-airways", a, "--box", "39,43,-96,-90"]);
    assert!(ok, "{err}");
    assert!(list.contains("J1") && list.contains("J2") && !list.contains("V9"), "{list}");
    let (ok, said, err) = xtask(&[
        "scenario",
        "import-airways",
        a,
        "--box",
        "39,43,-96,-90",
        "--airways",
        "J1,J2:reverse",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(said.contains("2 routes, 1 crossings"), "{said}");
    let (ok, info, err) = xtask(&["scenario", "info", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&info).unwrap();
    assert_eq!(v["intersections"], 1);
    // Bad flags and files are refused, naming what is wrong.
    let (ok, _, err) = xtask(&["scenario", "import-airways", a, "--box", "43,39,-96,-90"]);
    assert!(!ok && err.contains("--box"), "{err}");
    let (ok, _, err) = xtask(&[
        "scenario",
        "import-airways",
        a,
        "--box",
        "39,43,-96,-90",
        "--airways",
        "J7",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("airway J7 has no high-altitude segment"), "{err}");
    std::fs::write(&awy, "I\n640 v\nWEST 41.0 -95.0 MID\n").unwrap();
    let (ok, _, err) = xtask(&["scenario", "import-airways", a, "--box", "39,43,-96,-90"]);
    assert!(!ok && err.contains("awy.dat:3: expected 10 fields"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_folder_named_like_a_baseline_is_not_taken_for_weights() {
    let dir = std::env::temp_dir().join(format!("xtask-hold-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("hold")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .current_dir(&dir)
        .args(["eval", "--scenario", "a", "--policy", "hold", "--episodes", "1"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("hold on A") && !text.contains("weights:"), "{text}");
    // No test episode at all is refused, not reported as NaN.
    let (ok, _, err) = xtask(&["eval", "--scenario", "a", "--policy", "hold", "--episodes", "0"]);
    assert!(!ok && err.contains("--episodes must be 1 to 10000000, got 0"), "{err}");
    // Found by the command-line fuzzer: a count too large to hold was a capacity-overflow panic.
    for policy in ["hold", "planner"] {
        let (ok, _, err) =
            xtask(&["eval", "--scenario", "a", "--policy", policy, "--episodes", "18446744073709551615"]);
        assert!(
            !ok && err.contains("--episodes must be 1 to 10000000") && !err.contains("panicked"),
            "{err}"
        );
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_run_is_tested_with_the_sight_it_was_trained_with() {
    let dir = std::env::temp_dir().join(format!("xtask-sight-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sector = tiny_sector(&dir);
    let (s, run) = (sector.to_str().unwrap(), dir.join("run"));
    let r = run.to_str().unwrap();
    let (ok, _, err) = xtask(&[
        "train",
        "--scenario",
        s,
        "--episodes",
        "2",
        "--models",
        "1",
        "--out",
        r,
        "--intruders",
        "zones",
        "--max-intruders",
        "4",
        "--quiet",
    ]);
    assert!(ok, "{err}");
    // The run flown by `cmd` on one episode, with `extra` flags.
    let flown = |cmd: &str, extra: &[&str]| {
        let mut args = vec![cmd, "--scenario", s, "--policy", r, "--models", "1", "--episodes", "1"];
        args.extend_from_slice(extra);
        xtask(&args)
    };
    // Without sight flags the run's own are used...
    let (ok, out, err) = flown("eval", &["--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["intruders"], "zones");
    // ... and another is refused, naming the file and the field.
    let (ok, _, err) = flown("eval", &["--intruders", "reachable"]);
    assert!(!ok && err.contains("config.json") && err.contains("config.env.intruders = zones"), "{err}");
    let (ok, _, err) = flown("eval", &["--max-intruders", "8"]);
    assert!(!ok && err.contains("config.env.max_intruders = 4"), "{err}");
    // `stress` flies the run with its own sight too (it once used the default).
    let stress_out = dir.join("stress");
    let (ok, out, err) = flown("stress", &["--levels", "1-2x3", "--out", stress_out.to_str().unwrap()]);
    assert!(ok && out.contains("(intruders zones, 4 slots)"), "{out}{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn study_tables_name_the_record_and_field_they_cannot_read() {
    let dir = std::env::temp_dir().join(format!("xtask-records-{}", std::process::id()));
    for sub in ["real-baselines", "real-warnings", "real-planner", "real-learning"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    let records = dir.to_str().unwrap();
    let (ok, _, err) = xtask(&["study", "tables", "--records", records]);
    assert!(!ok && err.contains("has no S-hold-zones.json record"), "{err}");
    let warning = dir.join("real-warnings/x-hold-zones.json");
    std::fs::write(&warning, r#"{"mean_score": 20.0, "warnings": {"losses": 3}}"#).unwrap();
    let (ok, _, err) = xtask(&["study", "tables", "--records", records]);
    assert!(!ok && err.contains("has no x-hold-reachable.json"), "{err}");
    for rule in ["reachable", "paper"] {
        std::fs::copy(&warning, dir.join(format!("real-warnings/x-hold-{rule}.json"))).unwrap();
        std::fs::copy(&warning, dir.join(format!("real-warnings/x-mvp-{rule}.json"))).unwrap();
    }
    std::fs::copy(&warning, dir.join("real-warnings/x-mvp-zones.json")).unwrap();
    std::fs::copy(&warning, dir.join("real-baselines/x-random.json")).unwrap();
    std::fs::copy(&warning, dir.join("real-baselines/x-rule.json")).unwrap();
    let (ok, _, err) = xtask(&["study", "tables", "--records", records]);
    assert!(!ok && err.contains("x-mvp-reachable.json: no field `/aircraft_lost`"), "{err}");
    std::fs::write(
        dir.join("real-warnings/x-mvp-reachable.json"),
        r#"{"mean_score": 20.0, "aircraft_lost": -1}"#,
    )
    .unwrap();
    let (ok, _, err) = xtask(&["study", "tables", "--records", records]);
    assert!(!ok && err.contains("field `/aircraft_lost` is not a count (-1)"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn safety_flies_until_its_flight_hours_and_a_rerun_continues_the_same_episodes() {
    let dir = std::env::temp_dir().join(format!("xtask-safety-{}", std::process::id()));
    let out = dir.join("s");
    let o = out.to_str().unwrap();
    let run = |hours: &str| {
        xtask(&[
            "safety",
            "--scenario",
            "a",
            "--policy",
            "rule",
            "--part",
            "2",
            "--flight-hours",
            hours,
            "--out",
            o,
        ])
    };
    let (ok, text, err) = run("100");
    assert!(ok, "{err}");
    // Case A: about 30 flight hours an episode, so two parts of two.
    assert!(text.contains("part 1:") && !text.contains("part 2:"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["exact"]["episodes"], 4);
    let hours = report["exact"]["flight_hours"].as_f64().unwrap();
    assert!(hours >= 100.0, "{hours}");
    let (events, bound) = (
        report["exact"]["los"]["events"].as_u64().unwrap(),
        report["exact"]["los"]["upper_bound"].as_f64().unwrap(),
    );
    assert!(bound > events as f64 / hours, "{report}");
    assert!(out.join("los-bound.png").exists() && out.join("report.md").exists());
    // More hours: the kept parts are read, one more is flown, the first four episodes unchanged.
    let first = std::fs::read(out.join("parts/part-0.json")).unwrap();
    let (ok, text, err) = run("150");
    assert!(ok && text.contains("part 2:"), "{text}{err}");
    assert_eq!(std::fs::read(out.join("parts/part-0.json")).unwrap(), first);
    // Another policy into the same folder is refused; so are degenerate flags.
    let (ok, _, err) = xtask(&["safety", "--scenario", "a", "--policy", "hold", "--part", "2", "--out", o]);
    assert!(!ok && err.contains("holds a run with other settings"), "{err}");
    for (hours, part, says) in [
        ("0", "2", "--flight-hours must be a positive"),
        ("nan", "2", "--flight-hours"),
        ("10", "0", "--part must be 1 to"),
    ] {
        let (ok, _, err) = xtask(&[
            "safety",
            "--scenario",
            "a",
            "--policy",
            "rule",
            "--part",
            part,
            "--flight-hours",
            hours,
            "--out",
            o,
        ]);
        assert!(!ok && err.contains(says), "{hours} {part}: {err}");
    }
    // A folder another run holds is refused before anything is written in it.
    let held = dir.join("held");
    std::fs::create_dir_all(&held).unwrap();
    let lock = std::fs::File::create(held.join(".lock")).unwrap();
    lock.try_lock().unwrap();
    let (ok, _, err) =
        xtask(&["safety", "--scenario", "a", "--policy", "rule", "--out", held.to_str().unwrap()]);
    assert!(!ok && err.contains("is held by another safety run"), "{err}");
    assert!(!held.join("settings.json").exists());
    drop(lock);
    std::fs::remove_dir_all(dir).ok();
}
