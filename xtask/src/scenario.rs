//! `cargo xtask scenario ...`

use crate::write;
use anyhow::Result;
use clap::Subcommand;
use scenarios::{bluesky_scenario, draw_svg, EntryTimes, Scenario};
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum Command {
    /// Lists the built-in case studies.
    List,
    /// Routes, intersections, lengths and density of a sector.
    Info {
        /// A built-in name (a, b, c, d) or a sector file.
        scenario: String,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Draws a map of a sector as SVG.
    Draw {
        /// A built-in name or a sector file.
        scenario: String,
        /// Output file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Writes one episode's arrivals as a BlueSky scenario (.scn).
    ExportBluesky {
        /// A built-in name or a sector file.
        scenario: String,
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Create each aircraft at its drawn schedule instead of when the
        /// simulator creates it (the next decision step, later while held).
        #[arg(long)]
        schedule: bool,
        /// Output file.
        #[arg(long)]
        out: PathBuf,
    },
}

pub fn run(command: Command) -> Result<()> {
    match command {
        Command::List => {
            for name in Scenario::builtin_names() {
                let s = Scenario::builtin(name)?.summary();
                println!(
                    "{name}  {} routes, {} intersections ({} crossings, {} merges)  {}",
                    s.routes, s.intersections, s.crossings, s.merges, s.description
                );
            }
        }
        Command::Info { scenario, json } => {
            let s = Scenario::load(&scenario)?.summary();
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                println!("{} — {} ({})", s.name, s.description, s.source);
                println!(
                    "{} aircraft an episode, inter-arrival {}–{} min per route, expected peak airborne {:.1}",
                    s.aircraft_per_episode,
                    s.interarrival_minutes[0],
                    s.interarrival_minutes[1],
                    s.expected_peak_airborne
                );
                println!("routes: {}", s.routes);
                for r in &s.route_details {
                    println!(
                        "  {:>4}  {:>3} waypoints  {:7.1} nmi (great circle {:7.1})  {:5.1} min to goal",
                        r.id, r.waypoints, r.length_nmi, r.great_circle_nmi, r.transit_minutes
                    );
                }
                println!(
                    "intersections: {} ({} crossings, {} merges)",
                    s.intersections, s.crossings, s.merges
                );
                for x in &s.intersection_details {
                    println!(
                        "  {:?} of {} and {} at {:.1} / {:.1} nmi from their entries",
                        x.kind, x.routes[0], x.routes[1], x.along_nmi[0], x.along_nmi[1]
                    );
                }
            }
        }
        Command::Draw { scenario, out } => {
            let s = Scenario::load(&scenario)?;
            write::atomic(&out, draw_svg(&s).as_bytes())?;
            println!("wrote {}", out.display());
        }
        Command::ExportBluesky { scenario, seed, schedule, out } => {
            let s = Scenario::load(&scenario)?;
            let entry = if schedule { EntryTimes::Scheduled } else { EntryTimes::Flown };
            write::atomic(&out, bluesky_scenario(&s, seed, entry).as_bytes())?;
            println!("wrote {} ({} aircraft, seed {seed})", out.display(), s.traffic.aircraft);
        }
    }
    Ok(())
}
