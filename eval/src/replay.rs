//! Replays of an episode record: a self-contained HTML page (no network, no
//! external script) that animates the episode on the sector map, and a still
//! SVG at one moment.
//!
//! The page embeds the sector map of [`scenarios::draw_svg_with`] (one
//! drawing of a sector for the map, the still and the page) and one JSON
//! object: `scenario`, `dt` (s), `separation` (m), `map` (the map's
//! [`MapFrame`], through which the script places the traffic), `steps` (`t` and `aircraft` rows
//! `[id, x, y, heading, speed, model, advisory, end, overridden]`, `end` the
//! time the aircraft ended inside that step or null, `overridden` 1 where a
//! shield flew its fallback's advisory, drawn as an orange ring and a `!`
//! after the glyph), `losses` (`t, a, b` and both
//! positions at the loss) and `goals` (`t, id`). An aircraft is drawn at time
//! `t` when it is in the step containing `t` and did not end before `t`; a
//! loss of separation is drawn as two red protection circles (radius half the
//! separation, so they touch at the loss) for 60 s from its time.

use agents::EpisodeRecord;
use glam::DVec2;
use scenarios::{draw_svg_with, MapFrame, Scenario};
use serde::Serialize;

const SCRIPT: &str = include_str!("../assets/replay.js");
/// Model colours, as the page's.
const COLOURS: [&str; 8] =
    ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2"];
/// The ring of an aircraft whose advisory a shield substituted, as the page's.
const OVERRIDE: &str = "#f0a000";
/// Seconds a loss of separation stays drawn, as the page's.
const LOS_SHOW: f64 = 60.0;

#[derive(Serialize)]
struct Page<'a> {
    scenario: &'a str,
    policies: &'a [String],
    seed: u64,
    dt: f64,
    separation: f64,
    map: MapFrame,
    steps: Vec<StepData>,
    losses: Vec<LossData>,
    goals: Vec<GoalData>,
}

/// One aircraft of a step, written as the array
/// `[id, x, y, heading, speed, model, advisory, end, overridden]` (the
/// page's script reads it by position: compact over thousands of steps).
#[derive(serde_tuple::Serialize_tuple)]
struct AircraftRow {
    id: u32,
    x: f64,
    y: f64,
    heading: f64,
    speed: f64,
    model: usize,
    /// [`airspace::SpeedAdvisory::index`].
    advisory: usize,
    /// When it ended inside the step (a loss or its goal), if it did.
    end: Option<f64>,
    /// 1 where a shield overrode its policy's advisory.
    overridden: u8,
}

#[derive(Serialize)]
struct StepData {
    t: f64,
    aircraft: Vec<AircraftRow>,
}

#[derive(Serialize)]
struct LossData {
    t: f64,
    a: u32,
    b: u32,
    xa: f64,
    ya: f64,
    xb: f64,
    yb: f64,
}

#[derive(Serialize)]
struct GoalData {
    t: f64,
    id: u32,
}

/// When each aircraft of a step ended inside it, if it did.
fn end_in_step(step: &agents::StepRecord, id: airspace::AircraftId) -> Option<f64> {
    let loss = step.losses.iter().filter(|l| l.pair.contains(&id)).map(|l| l.time);
    let goal = step.goals.iter().filter(|g| g.id == id).map(|g| g.time);
    loss.chain(goal).reduce(f64::min)
}

/// Where an aircraft of a step is at time `t` inside it (straight-line extrapolation).
fn position(step: &agents::StepRecord, a: &agents::AircraftState, t: f64) -> DVec2 {
    let dir = DVec2::new(a.heading.sin(), a.heading.cos());
    DVec2::new(a.x, a.y) + dir * a.speed * (t - step.time).max(0.0)
}

fn page<'a>(scenario: &Scenario, record: &'a EpisodeRecord) -> Page<'a> {
    let mut losses = Vec::new();
    let steps = record
        .steps
        .iter()
        .map(|s| {
            for l in &s.losses {
                let find = |id| s.aircraft.iter().find(|a| a.id == id);
                if let (Some(a), Some(b)) = (find(l.pair[0]), find(l.pair[1])) {
                    let (pa, pb) = (position(s, a, l.time), position(s, b, l.time));
                    losses.push(LossData {
                        t: l.time,
                        a: a.id.0,
                        b: b.id.0,
                        xa: pa.x,
                        ya: pa.y,
                        xb: pb.x,
                        yb: pb.y,
                    });
                }
            }
            StepData {
                t: s.time,
                aircraft: s
                    .aircraft
                    .iter()
                    .map(|a| AircraftRow {
                        id: a.id.0,
                        x: a.x,
                        y: a.y,
                        heading: a.heading,
                        speed: a.speed,
                        model: a.model,
                        advisory: a.advisory.index(),
                        end: end_in_step(s, a.id),
                        overridden: u8::from(a.overridden),
                    })
                    .collect(),
            }
        })
        .collect();
    Page {
        scenario: &record.scenario,
        policies: &record.policies,
        seed: record.seed,
        dt: record.decision_step,
        separation: scenario.sim.separation,
        map: MapFrame::of(scenario),
        steps,
        losses,
        goals: record
            .steps
            .iter()
            .flat_map(|s| &s.goals)
            .map(|g| GoalData { t: g.time, id: g.id.0 })
            .collect(),
    }
}

/// How many aircraft the replay draws at time `t` (the rule of the module docs).
pub fn airborne_at(record: &EpisodeRecord, t: f64) -> usize {
    let Some(last) = record.steps.len().checked_sub(1) else { return 0 };
    // A non-negative whole number of steps; `as` saturates, and `min` bounds it.
    #[allow(clippy::cast_possible_truncation)]
    let k = ((t / record.decision_step).floor().max(0.0) as usize).min(last);
    let s = &record.steps[k];
    s.aircraft.iter().filter(|a| end_in_step(s, a.id).is_none_or(|e| e >= t)).count()
}

/// The HTML page replaying `record` of `scenario`.
pub fn replay_html(scenario: &Scenario, record: &EpisodeRecord) -> String {
    // `</` cannot appear inside the script element; JSON never needs it unescaped.
    let data = serde_json::to_string(&page(scenario, record)).expect("serialisable").replace("</", "<\\/");
    let title = format!("{} — seed {} — {}", record.scenario, record.seed, record.policies.join(", "));
    let title = title.replace('&', "&amp;").replace('<', "&lt;");
    // The sector as `scenarios::draw` draws it; the script draws the traffic into its empty layer.
    let map = draw_svg_with(scenario, |_| "<g id=\"traffic\"></g>".to_owned());
    format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: sans-serif; margin: 0; display: flex; height: 100vh; }}
#map {{ flex: 1; background: #fff; }} #map > svg {{ width: 100%; height: 100%; }}
#panel {{ width: 260px; padding: 12px; background: #f4f4f4; border-left: 1px solid #ccc; }}
#panel dt {{ color: #666; font-size: 12px; }} #panel dd {{ margin: 0 0 8px 0; font-size: 20px; }}
button {{ margin: 2px; }} #scrub {{ width: 100%; }}
</style></head>
<body>
<div id="map">{map}</div>
<div id="panel">
<h3>{title}</h3>
<div><button id="back">&#9664;&#9664; step</button><button id="play">play / pause</button><button id="forward">step &#9654;&#9654;</button></div>
<div>speed <select id="speed"><option value="30">30×</option><option value="60" selected>60×</option><option value="120">120×</option><option value="300">300×</option></select></div>
<input id="scrub" type="range" min="0" step="1" value="0">
<dl><dt>simulated time</dt><dd id="time"></dd><dt>airborne</dt><dd id="airborne"></dd><dt>goals so far</dt><dd id="goals"></dd><dt>losses of separation so far</dt><dd id="los"></dd></dl>
<p style="font-size:12px">&#9660; decelerate, &#9679; hold, &#9650; accelerate; colour = model. Red circles: a loss of separation (shown for 60 s).</p>
</div>
<script id="data" type="application/json">{data}</script>
<script>{SCRIPT}</script>
</body></html>
"#
    )
}

/// A still picture of the episode at time `t`: the sector map with the
/// aircraft, their advisories and any loss of separation drawn as in the replay.
pub fn still_svg(scenario: &Scenario, record: &EpisodeRecord, t: f64) -> String {
    let p = page(scenario, record);
    draw_svg_with(scenario, |px| {
        let mut out = String::from("<g id=\"traffic\">");
        // As in `airborne_at`: saturating, then bounded.
        #[allow(clippy::cast_possible_truncation)]
        let k = ((t / p.dt).floor().max(0.0) as usize).min(p.steps.len().saturating_sub(1));
        if let Some(step) = p.steps.get(k) {
            for a in &step.aircraft {
                if a.end.is_some_and(|e| e < t) {
                    continue;
                }
                let dt = (t.min(a.end.unwrap_or(t)) - step.t).max(0.0);
                let (x, y) = px(DVec2::new(
                    a.x + a.heading.sin() * a.speed * dt,
                    a.y + a.heading.cos() * a.speed * dt,
                ));
                let glyph = ["▼", "●", "▲"][a.advisory];
                let c = COLOURS[a.model % COLOURS.len()];
                let id = a.id;
                let (ring, mark) = if a.overridden == 1 {
                    (format!("<circle class=\"override\" cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"7\" fill=\"none\" stroke=\"{OVERRIDE}\" stroke-width=\"2\"/>"), "!")
                } else {
                    (String::new(), "")
                };
                out.push_str(&format!(
                    "<g class=\"aircraft\">{ring}<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"{c}\"/><text x=\"{:.1}\" y=\"{:.1}\" font-size=\"10\" fill=\"{c}\">{id} {glyph}{mark}</text></g>",
                    x + 6.0,
                    y + 4.0
                ));
            }
        }
        // Radius in px: half the separation, measured through the same mapping.
        let r = px(DVec2::new(p.separation / 2.0, 0.0)).0 - px(DVec2::ZERO).0;
        for l in p.losses.iter().filter(|l| l.t <= t && t < l.t + LOS_SHOW) {
            for (x, y) in [(l.xa, l.ya), (l.xb, l.yb)] {
                let (cx, cy) = px(DVec2::new(x, y));
                out.push_str(&format!(
                    "<circle class=\"protection los\" cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{r:.1}\" fill=\"none\" stroke=\"red\" stroke-width=\"2\"/>"
                ));
            }
        }
        out.push_str(&format!(
            "<text x=\"640\" y=\"30\" font-size=\"13\">t = {t:.0} s, {} airborne</text></g>",
            airborne_at(record, t)
        ));
        out
    })
}
