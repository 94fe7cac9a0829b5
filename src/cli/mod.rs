//! Command-line definitions and dispatch, one file per subcommand.

mod bench;
mod progress;
mod run;

use clap::{Parser, Subcommand};

/// Batch simulator for the TICS interactive-learning framework.
#[derive(Debug, Parser)]
#[command(name = "tics", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one configuration and print its convergence figures.
    Run(run::RunArgs),
    /// Print this machine's throughput: both engines on four configurations.
    Bench(bench::BenchArgs),
}

pub fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run(args) => run::run(args),
        Command::Bench(args) => bench::bench(args),
    }
}
