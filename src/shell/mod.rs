//! The shell around the core: everything that reads or writes files, parses text or talks
//! to the user. The core ([`crate::config`], [`crate::domain`], [`crate::learner`],
//! [`crate::engine`], [`crate::measure`]) gets plain values from here and hands plain values
//! back.
//!
//! * [`input`] reads the text files a user names, and [`maps`] map files into domains;
//! * [`sweep`] expands sweep files to a grid of configurations (SPEC §7);
//! * [`dataset`] lays their results out as a Hive-partitioned Parquet dataset, and [`store`]
//!   owns the results directory: what is complete, partial, superseded, foreign or corrupt;
//! * [`table`] holds the dataset's tables in memory and reads and writes them as Parquet;
//! * [`report`] reads a dataset back into the paper's tables, and [`behaviour`] into the
//!   robot experiment's table of what sessions did;
//! * [`curves`] gives each configuration's learning curves, a split one's parts merged;
//! * [`compare`] matches two datasets' cells and compares their figures;
//! * [`cli`] is the `tics` command line: flags, threads, progress bars, exit status.

pub mod behaviour;
pub mod cli;
pub mod compare;
pub mod curves;
pub mod dataset;
pub mod input;
pub mod maps;
#[cfg(test)]
mod parameter_table;
pub mod report;
pub mod store;
pub mod sweep;
pub mod table;
pub mod workload;
