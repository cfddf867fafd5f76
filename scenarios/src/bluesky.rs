//! One episode's traffic as a BlueSky scenario file (`.scn`), so the same
//! arrivals can be flown in BlueSky for comparison.
//!
//! Mapping, one block per aircraft at its entry time (`HH:MM:SS.hh>` prefix,
//! in time order). [`EntryTimes::Flown`] (the default of `cargo xtask
//! scenario export-bluesky`) writes when this framework's simulator actually
//! creates the aircraft with no advisories — at the first decision step at
//! or after its schedule, later while its entry is held — so that BlueSky
//! flies the same traffic; [`EntryTimes::Scheduled`] writes the drawn
//! schedule (0–12 s earlier, more for a held entry).
//! - `CRE AC###,TYPE,LAT,LON,HDG,FLxxx,CAS` creates it at the route's entry,
//!   heading the initial geodesic course to the next waypoint, at the type's
//!   level and creation speed (kt CAS). `AC###` is the aircraft's index in the
//!   episode, from 0, which is also its id in this framework's simulator when
//!   no arrival is held at its entry.
//! - `ADDWPT AC###,LAT,LON,FLxxx,CAS` for every later waypoint, in order, the
//!   last one being the exit; `LNAV AC### ON` makes it follow them.
//!
//! Not mapped: speed advisories (BlueSky is flown here without a policy) and
//! the goal (this framework removes an aircraft within the goal distance of
//! its exit; BlueSky flies on to the exit).

use crate::scenario::Scenario;
use airspace::arrivals::Arrival;
use airspace::{Simulator, SpeedAdvisory};
use geographiclib_rs::{Geodesic, InverseGeodesic};
use std::collections::HashMap;
use std::fmt::Write;

/// Formats seconds as BlueSky's `HH:MM:SS.hh`.
fn timestamp(seconds: f64) -> String {
    // Times are finite and non-negative (validated); `as` saturates anyway.
    #[allow(clippy::cast_possible_truncation)]
    let centis = (seconds * 100.0).round() as u64;
    let (h, rest) = (centis / 360_000, centis % 360_000);
    let (m, rest) = (rest / 6_000, rest % 6_000);
    format!("{h:02}:{m:02}:{:02}.{:02}", rest / 100, rest % 100)
}

/// Which time each aircraft is created at in the exported file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntryTimes {
    /// When the simulator creates it, flown without advisories.
    Flown,
    /// The drawn schedule.
    Scheduled,
}

/// Each arrival's creation time in the simulator flown with every aircraft
/// holding its speed (as BlueSky flies the file: no advisories).
fn flown_entry_times(scenario: &Scenario, arrivals: &[Arrival]) -> Vec<f64> {
    let mut times = vec![f64::NAN; arrivals.len()];
    let mut sim = scenario.simulator();
    // Arrivals are distinct in (time, route); the simulator keeps both on each aircraft.
    let index: HashMap<(u64, usize), usize> =
        arrivals.iter().enumerate().map(|(i, a)| ((a.time.to_bits(), a.route), i)).collect();
    let mut note = |sim: &Simulator| {
        for a in sim.aircraft() {
            if let Some(&i) = index.get(&(a.scheduled.to_bits(), a.route)) {
                if times[i].is_nan() {
                    times[i] = a.entered;
                }
            }
        }
    };
    if sim.reset(arrivals.to_vec()).is_err() {
        return arrivals.iter().map(|a| a.time).collect();
    }
    note(&sim);
    while !sim.is_done() {
        for i in 0..sim.aircraft().len() {
            sim.advise(i, SpeedAdvisory::Hold);
        }
        sim.step();
        note(&sim);
    }
    times
}

/// The `.scn` text of the episode with this seed.
pub fn bluesky_scenario(scenario: &Scenario, seed: u64, entry: EntryTimes) -> String {
    let t = &scenario.aircraft_type;
    let level = format!("FL{:03.0}", t.altitude_ft / 100.0);
    let cas = t.cas_initial_kt;
    let geodesic = Geodesic::wgs84();
    let arrivals = scenario.arrivals(seed);
    let times = match entry {
        EntryTimes::Flown => flown_entry_times(scenario, &arrivals),
        EntryTimes::Scheduled => arrivals.iter().map(|a| a.time).collect(),
    };
    let mut order: Vec<usize> = (0..arrivals.len()).collect();
    order.sort_by(|&a, &b| times[a].total_cmp(&times[b]));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# BlueSky scenario: sector {} ({}), seed {seed}, {} aircraft, exported by maasa-rs",
        scenario.name,
        scenario.source,
        arrivals.len()
    );
    for i in order {
        let a = &arrivals[i];
        let route = &scenario.routes[a.route];
        let (entry, next) = (route.waypoints[0], route.waypoints[1]);
        let (azimuth, _, _): (f64, f64, f64) = geodesic.inverse(entry.lat, entry.lon, next.lat, next.lon);
        let ts = timestamp(times[i]);
        let acid = format!("AC{i:03}");
        let _ = writeln!(
            out,
            "{ts}>CRE {acid},{},{:.6},{:.6},{:.2},{level},{cas:.0}",
            t.name,
            entry.lat,
            entry.lon,
            azimuth.rem_euclid(360.0)
        );
        for w in &route.waypoints[1..] {
            let _ = writeln!(out, "{ts}>ADDWPT {acid},{:.6},{:.6},{level},{cas:.0}", w.lat, w.lon);
        }
        let _ = writeln!(out, "{ts}>LNAV {acid} ON");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::timestamp;

    #[test]
    fn timestamps() {
        assert_eq!(timestamp(0.0), "00:00:00.00");
        assert_eq!(timestamp(3725.456), "01:02:05.46");
    }
}
