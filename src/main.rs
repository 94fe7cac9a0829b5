//! The `tics` command line: the shell around the library (CLI, threads, files, progress).

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse();
    match cli::dispatch(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            // A parameter the user must change exits 2, as clap's usage errors do.
            let input = error
                .chain()
                .any(|e| matches!(e.downcast_ref(), Some(tics::Error::Param { .. })));
            std::process::ExitCode::from(if input { 2 } else { 1 })
        }
    }
}
