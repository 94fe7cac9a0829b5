//! The `tics` command line: definitions and dispatch, one file per subcommand.
//!
//! The exit status is 0 on success, 2 when the input must be fixed and 1 when something failed
//! while running; it is chosen here, once, from the library error the failure carries
//! ([`crate::Error::exit_code`]). clap gives usage errors 2 itself.
//!
//! Other front ends (the Python module, `python/`) reuse what the subcommands do through the
//! re-exports below, so that they check the same things with the same messages.

mod bench;
mod compare;
mod memory;
mod progress;
mod report;
mod run;
mod sweep;
mod task;
mod usage;

use std::process::ExitCode;

use progress::say;

pub use memory::ensure_fits;
pub use report::{parse_ci, parse_percentile};
#[cfg(test)]
pub(crate) use run::ConfigArgs;
pub use sweep::{simulate as simulate_sweep, Plan as SweepPlan, Watch as SweepWatch};

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};

/// What `--help` says about the exit status ([`main`] chooses it).
const EXIT_STATUS: &str = "\
Exit status: 0 on success; 2 when the input must be fixed (a flag or its value, a map file, a
task file, a sweep file, a results directory that is a file or holds another sweep); 1 when
something failed while running (a file could not be written).";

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
    /// Compare two results directories (or two experiments) cell by cell, with intervals.
    Compare(compare::CompareArgs),
    /// Print this machine's throughput: both engines on four configurations.
    Bench(bench::BenchArgs),
    /// Task files (SPEC §10): write the built-in domains as task files.
    Task(task::TaskArgs),
}

/// Runs the subcommand.
fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Some(Command::Run(args)) => run::run(args),
        Some(Command::Sweep(args)) => sweep::run(args),
        Some(Command::Report(args)) => report::run(args),
        Some(Command::Compare(args)) => compare::run(args),
        Some(Command::Bench(args)) => bench::bench(args),
        Some(Command::Task(args)) => task::run(args),
        None => sweep::paper(),
    }
}

/// Parses the command line, runs it and turns the outcome into the exit status.
pub fn main() -> ExitCode {
    match dispatch(usage::parse::<Cli>()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            say!("error: {error:#}");
            ExitCode::from(exit_code(&error))
        }
    }
}

/// The status of the first library error in the chain; a failure that carries none (writing
/// to stdout, say) is one while running.
fn exit_code(error: &anyhow::Error) -> u8 {
    error
        .chain()
        .find_map(|cause| cause.downcast_ref::<crate::Error>())
        .map_or(crate::error::EXIT_FAILURE, crate::Error::exit_code)
}

/// Writes a command's output on stdout. A reader that went away (`tics report DIR | head`)
/// read what it wanted, so that is success; any other failure to write is one while running
/// (exit status 1), never a panic.
pub(crate) fn write_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::Error::new(e).context("writing the report to stdout"))
        }
        _ => Ok(()),
    }
}

/// A flag's value parser for a core enum, whose values are `all` under their `name`s: the
/// core knows its names, the shell turns them into flags.
pub(crate) fn one_of<T: Copy + Send + Sync + 'static>(
    all: &'static [T],
    name: fn(T) -> &'static str,
) -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(all.iter().map(move |&t| name(t))).map(move |text| {
        *all.iter()
            .find(|&&t| name(t) == text)
            .expect("clap has checked the value against the names")
    })
}
