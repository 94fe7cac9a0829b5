//! The library's one error type.
//!
//! Every message names the problem and, where there is one, the fix, so that the CLI can show
//! it as it is. Errors are raised while validating input, before any simulation starts.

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
    /// A file that could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn dataset(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Dataset {
            path: path.into(),
            message: message.into(),
        }
    }

    pub(crate) fn param(name: &str, message: impl Into<String>) -> Self {
        Error::Param {
            name: name.to_string(),
            message: message.into(),
        }
    }
}
