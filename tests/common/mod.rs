//! Helpers shared by the tests that run the real `tics` binary on results directories.

#![allow(dead_code)] // each test file uses its own subset

pub mod store;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tics::shell::table::{Reader, Table};

/// The `tics` binary, run in `dir`.
pub fn command(dir: &Path, args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_tics"));
    command.current_dir(dir).args(args);
    command
}

/// `tics ARGS` in `dir`, to its end.
pub fn tics(dir: &Path, args: &[&str]) -> Output {
    command(dir, args).output().unwrap()
}

/// Asserts that `out` succeeded, showing its stderr if not; returns the stderr.
pub fn succeeded(out: &Output) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    stderr
}

/// Every file under `root` whose name satisfies `keep`, by path relative to `root`, sorted.
pub fn files_where(root: &Path, keep: &dyn Fn(&str) -> bool) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if keep(&path.file_name().unwrap().to_string_lossy()) {
                out.push(path.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

/// The published Parquet files of a results directory (not those moved aside).
pub fn dataset_files(root: &Path) -> Vec<PathBuf> {
    files_where(root, &|n| !n.starts_with('.') && n.ends_with(".parquet"))
        .into_iter()
        .filter(|p| !p.starts_with("superseded"))
        .collect()
}

/// Hidden files (the writers' temporary files) anywhere under `root`.
pub fn hidden_files(root: &Path) -> Vec<PathBuf> {
    files_where(root, &|n| n.starts_with('.'))
}

/// A Parquet file's rows, a table per row group, without the provenance (which holds the
/// wall time).
pub fn rows(path: &Path) -> Vec<Table> {
    let reader = Reader::open(File::open(path).unwrap()).unwrap();
    (0..reader.num_row_groups())
        .map(|i| reader.read_row_group(i).unwrap())
        .collect()
}

/// Asserts that two results directories publish the same files with the same rows; returns
/// how many files were compared.
pub fn assert_same_rows(expected: &Path, actual: &Path) -> usize {
    let files = dataset_files(expected);
    assert!(!files.is_empty());
    assert_eq!(files, dataset_files(actual), "{}", actual.display());
    for f in &files {
        assert_eq!(
            rows(&expected.join(f)),
            rows(&actual.join(f)),
            "{}",
            f.display()
        );
    }
    files.len()
}
