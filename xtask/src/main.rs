//! `cargo xtask`: the command line that orchestrates the workspace.

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "xtask", about = "Train, evaluate and reproduce heterogeneous MARL separation assurance")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs the paper's experiments end to end.
    Reproduce {
        /// Budget profile: smoke, quick, default or paper.
        #[arg(long, default_value = "quick")]
        profile: String,
    },
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Reproduce { profile } => anyhow::bail!(
            "`reproduce --profile {profile}` needs the agents, learning and eval crates, which are not built yet"
        ),
    }
}
