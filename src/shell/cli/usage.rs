//! Usage errors that name the fix where clap's own tip would mislead.
//!
//! clap reads a word that starts with `-` as a flag, so `--beta -0` is refused as an unknown
//! argument `-0`, and clap's tip, `-- -0`, would make `-0` a positional argument. The fix is
//! to join the value to its flag with `=`; [`parse`] says so, naming the flag.

use std::ffi::OsString;

use clap::error::{ContextKind, ContextValue, ErrorKind};
use clap::{CommandFactory, Parser};

/// Parses the command line as [`Parser::parse`] does — a usage error is printed and exits
/// with status 2, `--help` prints and exits with 0 — with the tip of [`negative_value`].
pub(super) fn parse<P: Parser>() -> P {
    let args: Vec<OsString> = std::env::args_os().collect();
    P::try_parse_from(&args).unwrap_or_else(|error| negative_value::<P>(error, &args).exit())
}

/// `error` with a tip when it refuses a number that starts with `-` (`-0`, `-0.5`) written
/// after a flag that takes a value: write `--flag=-0`.
fn negative_value<P: CommandFactory>(mut error: clap::Error, args: &[OsString]) -> clap::Error {
    if error.kind() != ErrorKind::UnknownArgument {
        return error;
    }
    let Some(ContextValue::String(invalid)) = error.get(ContextKind::InvalidArg) else {
        return error;
    };
    // clap names the whole word (`-0`), or only the short flags it read at its start (`-0`
    // of `-0.5`).
    let Some(k) = args.iter().position(|a| {
        a.to_str()
            .is_some_and(|w| w.starts_with(invalid.as_str()) && w.parse::<f64>().is_ok())
    }) else {
        return error;
    };
    let Some((flag, value)) = k
        .checked_sub(1)
        .and_then(|before| Some((args[before].to_str()?, args[k].to_str()?)))
        .filter(|(flag, _)| takes_value::<P>(args, flag))
    else {
        return error;
    };
    let tip = format!(
        "'{value}' starts with '-', so it is read as a flag, not as {flag}'s value: write '{flag}={value}'"
    );
    error.insert(
        ContextKind::Suggested,
        ContextValue::StyledStrs(vec![tip.into()]),
    );
    error
}

/// Whether `flag` (`--beta`, without `=`) is a flag of the subcommand `args` name, or of the
/// top-level command, that takes a value.
fn takes_value<P: CommandFactory>(args: &[OsString], flag: &str) -> bool {
    let Some(long) = flag.strip_prefix("--").filter(|l| !l.contains('=')) else {
        return false;
    };
    let command = P::command();
    let scope = args
        .get(1)
        .and_then(|a| a.to_str())
        .and_then(|name| command.find_subcommand(name))
        .unwrap_or(&command);
    let takes = scope
        .get_arguments()
        .any(|a| a.get_long() == Some(long) && a.get_action().takes_values());
    takes
}
