//! Command-line definitions and dispatch, one file per subcommand.

mod bench;
mod memory;
mod progress;
mod report;
mod run;
mod sweep;

use clap::parser::ValueSource;
use clap::{ArgMatches, Parser, Subcommand};

/// What `--help` says about the exit status (src/main.rs chooses it).
const EXIT_STATUS: &str = "\
Exit status: 0 on success; 2 when the input must be fixed (a flag or its value, a map file, a
sweep file, a results directory that is a file or holds another sweep); 1 when something
failed while running (a file could not be written).";

/// Batch simulator for the TICS interactive-learning framework.
///
/// With no subcommand, runs the study's built-in sweep (sweeps/paper.toml) into
/// results/paper, resuming it if it was stopped, and prints the report.
#[derive(Debug, Parser)]
#[command(name = "tics", version, about, after_help = EXIT_STATUS)]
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

/// Runs the subcommand; `matches` are the ones `cli` was parsed from, for what the derived
/// arguments cannot tell (whether a flag was given or defaulted).
pub fn dispatch(cli: Cli, matches: &ArgMatches) -> anyhow::Result<()> {
    match cli.command {
        Some(Command::Run(args)) => {
            let given = matches
                .subcommand_matches("run")
                .map_or_else(Vec::new, |m| {
                    m.ids()
                        .filter(|id| m.value_source(id.as_str()) == Some(ValueSource::CommandLine))
                        .map(|id| id.as_str().to_string())
                        .collect()
                });
            run::run(args, &given)
        }
        Some(Command::Sweep(args)) => sweep::run(args),
        Some(Command::Report(args)) => report::run(args),
        Some(Command::Bench(args)) => bench::bench(args),
        None => sweep::paper(),
    }
}
