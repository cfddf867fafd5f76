//! The replay page in a real headless browser, and the still SVG.

use agents::{record_episode, Env, EnvConfig, EpisodeRecord, Policy, RandomPolicy};
use eval::replay::{airborne_at, replay_html, still_svg};
use scenarios::Scenario;
use std::path::Path;
use std::process::Command;

const CHROMIUM: &str = "/usr/bin/chromium";

/// A short episode of case A with a loss of separation in it.
fn episode() -> (Scenario, EpisodeRecord) {
    let mut scenario = Scenario::builtin("a").unwrap();
    scenario.traffic.aircraft = 10;
    let mut env = Env::new(scenario.clone(), EnvConfig::default()).unwrap();
    for seed in 0.. {
        let mut p: Vec<Box<dyn Policy>> = (0..3).map(|_| Box::new(RandomPolicy) as Box<dyn Policy>).collect();
        let rec = record_episode(&mut env, &mut p, seed);
        if rec.los_events() > 0 {
            return (scenario, rec);
        }
    }
    unreachable!()
}

fn first_loss(rec: &EpisodeRecord) -> f64 {
    rec.steps.iter().flat_map(|s| &s.losses).map(|l| l.time).fold(f64::INFINITY, f64::min)
}

/// The centres (px) of the loss circles of an SVG or a page's DOM.
fn los_centres(text: &str) -> Vec<(f64, f64)> {
    let attr = |rest: &str, name: &str| -> f64 {
        let start = rest.find(&format!("{name}=\"")).expect("the attribute") + name.len() + 2;
        rest[start..start + rest[start..].find('"').expect("a closing quote")].parse().expect("a number")
    };
    text.match_indices("class=\"protection los\"")
        .map(|(i, _)| {
            let rest = &text[i..i + text[i..].find('>').expect("the tag ends")];
            (attr(rest, "cx"), attr(rest, "cy"))
        })
        .collect()
}

#[test]
fn still_svg_draws_the_aircraft_and_the_loss() {
    let (scenario, rec) = episode();
    let t = first_loss(&rec) + 1.0;
    let svg = still_svg(&scenario, &rec, t);
    assert_eq!(svg.matches("class=\"aircraft\"").count(), airborne_at(&rec, t));
    assert_eq!(svg.matches("class=\"protection los\"").count(), 2);
    assert!(svg.ends_with("</svg>"));
}

#[test]
#[allow(clippy::print_stderr)]
fn the_page_in_a_headless_browser_shows_the_record() {
    if !Path::new(CHROMIUM).exists() {
        // CI installs the browser: there a missing one is a failure, not a skip.
        assert!(std::env::var("CI").is_err(), "CI is set but there is no browser at {CHROMIUM}");
        eprintln!("SKIPPED: no browser at {CHROMIUM} (`apt-get install chromium`; .ci/run installs it)");
        return;
    }
    let (scenario, rec) = episode();
    let html = replay_html(&scenario, &rec);
    // Self-contained: nothing is fetched (the only URL is the SVG namespace).
    assert!(!html.contains("src=") && !html.contains("<link") && !html.contains("https://"));
    let dir = std::env::temp_dir().join(format!("replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let page = dir.join("replay.html");
    std::fs::write(&page, &html).unwrap();
    let t = first_loss(&rec) + 1.0;
    let url = format!("file://{}#t={t}", page.display());
    let browser = |extra: &[&str]| {
        let profile = dir.join(format!("profile-{}", extra.len()));
        Command::new(CHROMIUM)
            .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run"])
            .args(["--disable-background-networking", "--disable-component-update", "--disable-sync"])
            .arg(format!("--user-data-dir={}", profile.display()))
            .args(extra)
            .arg(&url)
            .output()
            .expect("chromium runs")
    };
    let dom = String::from_utf8_lossy(&browser(&["--dump-dom"]).stdout).into_owned();
    let drawn = dom.matches("class=\"aircraft\"").count();
    assert_eq!(drawn, airborne_at(&rec, t), "aircraft drawn at t = {t}");
    assert!(drawn > 0);
    assert_eq!(dom.matches("class=\"protection los\"").count(), 2, "the loss shows as two red circles");
    assert!(dom.contains("stroke=\"red\""));
    // One frame for both drawings: the page's script puts the loss where the
    // still (Rust) does, to the still's 0.1 px rounding.
    let (page, still) = (los_centres(&dom), los_centres(&still_svg(&scenario, &rec, t)));
    assert_eq!(page.len(), 2);
    for (p, s) in page.iter().zip(&still) {
        assert!((p.0 - s.0).abs() <= 0.051 && (p.1 - s.1).abs() <= 0.051, "page {p:?}, still {s:?}");
    }
    let shot = dir.join("shot.png");
    browser(&[&format!("--screenshot={}", shot.display()), "--window-size=1200,800"]);
    let png = std::fs::read(&shot).expect("a screenshot");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::remove_dir_all(dir).ok();
}
