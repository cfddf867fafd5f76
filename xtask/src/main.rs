//! `cargo xtask`: the command line that orchestrates the workspace. The only
//! place that prints or reads arguments; everything it does is a library call.
#![allow(clippy::print_stdout)]

mod bench;
mod eval;
mod fuzz;
mod machine;
mod policies;
mod precision;
mod progress;
mod replay;
mod reproduce;
mod run_dir;
mod safety;
mod scenario;
mod settings;
mod sight;
mod stress;
mod study;
mod train;
mod write;

use anyhow::Result;

// Training allocates large temporaries every step; an allocator that keeps
// freed memory avoids page-faulting them in again each time.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;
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
    /// Trains MAASA or D2MAV-A.
    Train(train::TrainArgs),
    /// Test episodes of a policy (a baseline or a trained run folder) on a scenario.
    Eval(eval::EvalArgs),
    /// Raises traffic density until each policy fails: score and losses against density.
    Stress(stress::StressArgs),
    /// Writes an episode as a self-contained HTML replay (and a still SVG).
    Replay(replay::ReplayArgs),
    /// Runs the paper's experiments end to end.
    Reproduce(reproduce::ReproduceArgs),
    /// Hostile sector files and damaged checkpoints through the library, in-process: panics and slow cases.
    Fuzz(fuzz::FuzzArgs),
    /// The convergence study's scoreboard and curves from training run folders.
    Study(study::StudyArgs),
    /// LOS per flight hour with exact upper bounds, conflicts and the domino
    /// effect, over test episodes until a number of flight hours.
    Safety(safety::SafetyArgs),
    /// Learning speed: inference, PPO step and end-to-end training, ours
    /// against PyTorch's when it is installed.
    Bench(bench::BenchArgs),
}

fn main() -> std::process::ExitCode {
    // The message chain, not a backtrace: these are errors of input, not bugs.
    match run(Cli::parse().command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            #[allow(clippy::print_stderr)]
            {
                eprintln!("Error: {e:#}");
            }
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Scenario(c) => scenario::run(c),
        Command::Train(args) => train::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Stress(args) => stress::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Reproduce(args) => reproduce::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Study(args) => study::run(args),
        Command::Safety(args) => safety::run(args),
        Command::Fuzz(args) => fuzz::run(args),
    }
}
