//! The library's one error type.
//!
//! Every message names the problem and, where there is one, the fix, so that the CLI can show
//! it as it is. Most errors are raised while validating input, before any simulation starts;
//! [`Error::is_input`] tells those, which the user must fix, from failures while running,
//! and [`Error::exit_code`] turns that into the process's exit status (2 or 1).

use std::path::PathBuf;

/// Everything that can go wrong in the library.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A maze map that cannot be used; `at` is `", line L, column C"` (1-based) when the
    /// problem has a place, empty when it is the whole map's.
    #[error("map {source_name}{at}: {message}")]
    Map {
        source_name: String,
        at: String,
        message: String,
    },
    /// A task file that cannot be used (SPEC §10): the message names the line (a syntax error,
    /// an unknown key, a value of the wrong type) or the state and action.
    #[error("task {source_name}: {message}")]
    Task {
        source_name: String,
        message: String,
    },
    /// A configuration value outside its range, or a combination that makes no sense.
    #[error("invalid parameter `{name}`: {message}")]
    Param { name: String, message: String },
    /// A model name that is not one of the nine of SPEC §4.5.
    #[error("unknown model `{0}`: write the components with `+`, one of RL, FB, RL+FB, RL+PU, FB+PU, RL+FB+PU, RL+RU, FB+RU, RL+FB+RU")]
    Model(String),
    /// A sweep file that cannot be run: a syntax error, an unknown key, a bad value
    /// or a grid that expands to nothing. `line` is 1-based, `None` when the problem is the
    /// whole file's.
    #[error("sweep {file}{}: {message}", line.map_or_else(String::new, |l| format!(", line {l}")))]
    Sweep {
        file: String,
        line: Option<usize>,
        message: String,
    },
    /// A results directory, or a Parquet file in it, that cannot be used as it is: owned by
    /// another sweep, or holding files that are not what `tics sweep` writes.
    #[error("{path}: {message}")]
    Dataset { path: PathBuf, message: String },
    /// A file the user named (a map file, a sweep file) that does not exist or cannot be read.
    ///
    /// The operating system's reason is part of the message and not a `source`, so that a
    /// chain of causes (`{:#}`) does not say it twice.
    #[error("cannot read {path}: {cause}; check the path")]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// A file the user named (a map file, a sweep file, a plan) that is not UTF-8 text: a
    /// binary file, or text in another encoding; `offset` is the first byte that is not.
    #[error("{path} is not text: a {what} must be UTF-8 text, and byte {offset} of it is not; check that the path names the {what}, or save it as UTF-8")]
    NotText {
        path: PathBuf,
        what: &'static str,
        offset: usize,
    },
    /// A run stopped through [`crate::engine::RunOptions::cancel`] before its sessions ended;
    /// the configurations it had not finished are dropped.
    #[error("cancelled before the sessions ended; the unfinished configurations were dropped, run again to get them")]
    Cancelled,
    /// A file that could not be read or written while running (the reason is in the message,
    /// as for [`Error::Read`]).
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
}

/// The exit status of a run whose input the user must fix (the status clap gives a usage
/// error).
pub const EXIT_INPUT: u8 = 2;

/// The exit status of a run that failed while running, its input being fine.
pub const EXIT_FAILURE: u8 = 1;

impl Error {
    /// Whether the user must fix the input: a flag's value, a map, a sweep file, the paths
    /// given. Only I/O failures while running are not, and of those only the ones a working
    /// file system can give for paths that are fine: a path that runs through a regular file
    /// (`--out` naming a file, or a directory under one) is the user's to fix.
    pub fn is_input(&self) -> bool {
        match self {
            Error::Map { .. }
            | Error::Task { .. }
            | Error::Param { .. }
            | Error::Model(_)
            | Error::Sweep { .. }
            | Error::Dataset { .. }
            | Error::Read { .. }
            | Error::NotText { .. } => true,
            Error::Io { cause, .. } => cause.kind() == std::io::ErrorKind::NotADirectory,
            Error::Cancelled => false,
        }
    }

    /// [`EXIT_INPUT`] for an input error, [`EXIT_FAILURE`] for a failure while running.
    pub fn exit_code(&self) -> u8 {
        if self.is_input() {
            EXIT_INPUT
        } else {
            EXIT_FAILURE
        }
    }

    /// A file the user named could not be read.
    pub fn read(path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        Error::Read {
            path: path.into(),
            cause,
        }
    }

    /// Reading or writing a file while running failed.
    pub fn io(path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            cause,
        }
    }

    /// A results file or directory is not what the shell expects.
    pub fn dataset(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Dataset {
            path: path.into(),
            message: message.into(),
        }
    }

    /// A parameter's value is not allowed.
    pub fn param(name: &str, message: impl Into<String>) -> Self {
        Error::Param {
            name: name.to_string(),
            message: message.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::ErrorKind;

    #[test]
    fn input_errors_exit_2_and_running_failures_1() {
        let input = [
            Error::param("alpha", "too big"),
            Error::Model("PU".into()),
            Error::dataset("out", "holds another sweep"),
            Error::read("map.txt", ErrorKind::NotFound.into()),
            Error::NotText {
                path: "map.txt".into(),
                what: "map file",
                offset: 0,
            },
            Error::io("out/x", ErrorKind::NotADirectory.into()),
        ];
        for e in &input {
            assert_eq!(e.exit_code(), EXIT_INPUT, "{e}");
        }
        for kind in [
            ErrorKind::StorageFull,
            ErrorKind::PermissionDenied,
            ErrorKind::ReadOnlyFilesystem,
        ] {
            let e = Error::io("out/x", kind.into());
            assert_eq!(e.exit_code(), EXIT_FAILURE, "{e}");
        }
    }
}
