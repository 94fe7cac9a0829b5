//! Command-line definitions and dispatch, one file per subcommand.

mod bench;
mod memory;
mod progress;
mod report;
mod run;
mod sweep;

use clap::{Parser, Subcommand};

/// Batch simulator for the TICS interactive-learning framework.
///
/// With no subcommand, runs the study's built-in sweep (sweeps/paper.toml) into
/// results/paper, resuming it if it was stopped, and prints the report.
#[derive(Debug, Parser)]
#[command(name = "tics", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one configuration and print its convergence figures.
    Run(run::RunArgs),
    /// Run every configuration of a sweep file into a Parquet dataset, then report.
    Sweep(sweep::SweepArgs),
    /// Print the paper's tables from a results directory's Parquet files.
    Report(report::ReportArgs),
    /// Print this machine's throughput: both engines on four configurations.
    Bench(bench::BenchArgs),
}

pub fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Some(Command::Run(args)) => run::run(args),
        Some(Command::Sweep(args)) => sweep::run(args),
        Some(Command::Report(args)) => report::run(args),
        Some(Command::Bench(args)) => bench::bench(args),
        None => sweep::paper(),
    }
}
