//! The `tics` command line: the shell around the library (CLI, threads, files, progress).
//!
//! The exit status is 0 on success, 2 when the input must be fixed and 1 when something failed
//! while running; it is chosen here, once, from the library error the failure carries
//! ([`tics::Error::exit_code`]). clap gives usage errors 2 itself.

mod cli;

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches};

fn main() -> ExitCode {
    let matches = cli::Cli::command().get_matches();
    let args = cli::Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    match cli::dispatch(args, &matches) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::from(exit_code(&error))
        }
    }
}

/// The status of the first library error in the chain; a failure that carries none (writing
/// to stdout, say) is one while running.
fn exit_code(error: &anyhow::Error) -> u8 {
    error
        .chain()
        .find_map(|cause| cause.downcast_ref::<tics::Error>())
        .map_or(tics::error::EXIT_FAILURE, tics::Error::exit_code)
}
