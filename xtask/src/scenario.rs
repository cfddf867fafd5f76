//! `cargo xtask scenario ...`

use crate::write;
use anyhow::{Context, Result};
use clap::Subcommand;
use scenarios::airways::{sector_file, AirwayFile, AirwayRequest, GeoBox};
use scenarios::generate::{generate, Family};
use scenarios::{bluesky_scenario, draw_svg, EntryTimes, Scenario};
use std::path::PathBuf;
use strum::VariantArray;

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
    /// Builds a sector file from real airways in an X-Plane `awy.dat`
    /// (version 640; the PyPI package `bluesky-navdata` ships one): one
    /// route per airway, its longest high-altitude chain inside the box.
    ImportAirways {
        /// The airway file.
        awy_file: PathBuf,
        /// The box, degrees: LAT0,LAT1,LON0,LON1 (south, north, west, east).
        #[arg(long = "box", allow_hyphen_values = true)]
        region: String,
        /// Airways, comma-separated; NAME:reverse flies one east to west.
        /// Without it, lists the high airways in the box.
        #[arg(long, value_delimiter = ',')]
        airways: Vec<String>,
        /// The sector's name (default: the output file's stem).
        #[arg(long)]
        name: Option<String>,
        /// Output sector file.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Writes a procedural sector with a feature of real route networks
    /// (`scenarios::generate`).
    Generate {
        /// shared-fix, shallow-merge, parallel or entry-crossing.
        #[arg(long)]
        family: String,
        /// Seed: the same seed gives the same sector.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output sector file.
        #[arg(long)]
        out: PathBuf,
    },
}

pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Generate { family, seed, out } => {
            let names: Vec<&str> = Family::VARIANTS.iter().map(|f| f.name()).collect();
            let family = family
                .parse::<Family>()
                .ok()
                .with_context(|| format!("unknown --family `{family}`: expected {}", names.join(", ")))?;
            let g = generate(family, seed);
            write::atomic(&out, g.text.as_bytes())?;
            let s = Scenario::from_toml(&g.text, &out.display().to_string())?.summary();
            println!(
                "{}: {} routes, {} crossings, {} merges",
                out.display(),
                s.routes,
                s.crossings,
                s.merges
            );
        }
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
        Command::ImportAirways { awy_file, region, airways, name, out } => {
            import_airways(&awy_file, &region, &airways, name, out)?;
        }
    }
    Ok(())
}

fn import_airways(
    awy_file: &std::path::Path,
    region: &str,
    airways: &[String],
    name: Option<String>,
    out: Option<PathBuf>,
) -> Result<()> {
    let region = GeoBox::parse(region)?;
    let bytes = std::fs::read(awy_file).with_context(|| format!("cannot read {}", awy_file.display()))?;
    // X-Plane's files are Latin-1 (the copyright sign of the version line).
    let text: String = bytes.iter().map(|&b| char::from(b)).collect();
    let file = AirwayFile::parse(&awy_file.display().to_string(), &text)?;
    if airways.is_empty() {
        println!("high airways in the box, longest chain first:");
        for a in file.list(&region) {
            println!("  {:<8} {:>3} fixes {:7.1} nmi", a.name, a.fixes, a.length / 1852.0);
        }
        return Ok(());
    }
    let out = out.context("--out is required with --airways")?;
    let routes = airways
        .iter()
        .map(|a| Ok(file.route(&AirwayRequest::parse(a)?, &region)?))
        .collect::<Result<Vec<_>>>()?;
    let name =
        name.unwrap_or_else(|| out.file_stem().map_or("sector".into(), |s| s.to_string_lossy().into()));
    let [lat, lon] = [region.lat, region.lon];
    let command = format!(
        "import-airways {} --box {},{},{},{} --airways {}",
        awy_file.file_name().map_or("awy.dat".into(), |f| f.to_string_lossy()),
        lat[0],
        lat[1],
        lon[0],
        lon[1],
        airways.join(",")
    );
    let degrees = |v: [f64; 2], pos: char, neg: char| match (v[0] < 0.0, v[1] < 0.0) {
        (true, true) => format!("{}–{}° {neg}", -v[0], -v[1]),
        (false, false) => format!("{}–{}° {pos}", v[0], v[1]),
        _ => format!("{}° {neg}–{}° {pos}", -v[0], v[1]),
    };
    let description = format!(
        "Real airways {} in {}, {}",
        airways.join(", "),
        degrees(lat, 'N', 'S'),
        degrees(lon, 'E', 'W')
    );
    let source = format!("X-Plane awy.dat, {}", file.header.replace('\n', " "));
    let text = sector_file(&name, &description, &source, &command, &routes);
    // Refuse to write a file that would not load (opposing shared stretches, ...).
    let s = scenarios::Scenario::from_toml(&text, &out.display().to_string())
        .context("the airways chosen do not make a valid sector (reverse one with NAME:reverse?)")?;
    write::atomic(&out, text.as_bytes())?;
    let summary = s.summary();
    println!(
        "wrote {}: {} routes, {} crossings, {} merges",
        out.display(),
        summary.routes,
        summary.crossings,
        summary.merges
    );
    Ok(())
}
