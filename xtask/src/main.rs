//! `cargo xtask`: the command line that orchestrates the workspace. The only
//! place that prints or reads arguments; everything it does is a library call.
#![allow(clippy::print_stdout)]

mod eval;
mod scenario;
mod write;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "Train, evaluate and reproduce heterogeneous MARL separation assurance"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Sectors: list, describe, draw and export them.
    #[command(subcommand)]
    Scenario(scenario::Command),
    /// Test episodes of a baseline policy on a scenario.
    Eval(eval::EvalArgs),
    /// Runs the paper's experiments end to end.
    Reproduce {
        /// Budget profile: smoke, quick, default or paper.
        #[arg(long, default_value = "quick")]
        profile: String,
    },
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Scenario(c) => scenario::run(c),
        Command::Eval(args) => eval::run(args),
        Command::Reproduce { profile } => anyhow::bail!(
            "`reproduce --profile {profile}` needs the agents, learning and eval crates, which are not built yet"
        ),
    }
}
