//! The shell around the core: everything that reads or writes files, parses text or talks
//! to the user. The core ([`crate::config`], [`crate::domain`], [`crate::learner`],
//! [`crate::engine`], [`crate::measure`]) gets plain values from here and hands plain values
//! back.
//!
//! * [`maps`] reads map files into domains;
//! * [`sweep`] expands sweep files to a grid of configurations (SPEC §7);
//! * [`dataset`] writes their results as a Hive-partitioned Parquet dataset, atomically and
//!   resumably;
//! * [`report`] reads a dataset back into the paper's tables, and [`behaviour`] into the
//!   robot experiment's table of what sessions did;
//! * [`compare`] matches two datasets' cells and compares their figures;
//! * [`cli`] is the `tics` command line: flags, threads, progress bars, exit status.

pub mod behaviour;
pub mod cli;
pub mod compare;
pub mod dataset;
pub mod maps;
#[cfg(test)]
mod parameter_table;
pub mod report;
pub mod store;
pub mod sweep;
pub mod workload;

/// The text of the file at `path`, a `what` the user named (`"map file"`, `"sweep file"`):
/// refused, naming the path and what it must be, when it cannot be read or is not UTF-8.
pub(crate) fn read_text(
    path: &std::path::Path,
    what: &'static str,
) -> Result<String, crate::Error> {
    let bytes = std::fs::read(path).map_err(|e| crate::Error::read(path, e))?;
    String::from_utf8(bytes).map_err(|e| crate::Error::NotText {
        path: path.to_path_buf(),
        what,
        offset: e.utf8_error().valid_up_to(),
    })
}
