//! `cargo xtask study`: tables and figures from training runs and from the
//! committed run records.
//!
//! - `study RUN...`: the convergence scoreboard of run folders ([`curves`]).
//! - `study tables`: the real-airspace tables of `docs/real-airspace.md`,
//!   regenerated from the records in `docs/study/runs/` ([`real`]); a test
//!   checks that the document carries every line it prints.

mod curves;
mod real;

use anyhow::Result;
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct StudyArgs {
    #[command(subcommand)]
    command: Option<StudyCommand>,
    #[command(flatten)]
    curves: curves::CurvesArgs,
}

#[derive(Subcommand)]
enum StudyCommand {
    /// The real-airspace tables, from committed run records (Markdown on stdout).
    Tables {
        /// The records folder (`real-baselines/`, `real-warnings/`, `real-planner/`, `real-learning/`).
        #[arg(long, default_value = "docs/study/runs")]
        records: PathBuf,
    },
}

pub fn run(args: StudyArgs) -> Result<()> {
    match args.command {
        Some(StudyCommand::Tables { records }) => {
            print!("{}", real::tables(&records)?);
            Ok(())
        }
        None => curves::run(args.curves),
    }
}
