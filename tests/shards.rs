//! Concurrent shards: `tics sweep --shard K/N` processes started at the same
//! moment into one directory, as a job array does, all succeed and publish a dataset equal,
//! row for row, to one process's.

mod common;

use std::path::Path;
use std::process::Child;

use common::{assert_same_rows, command, hidden_files, succeeded, tics};

/// Eight configurations of 30 sessions × 60 episodes: each shard has two, and the sorting
/// RL of `b` repeats the one of `a` (RL ignores `decision`), so a duplicate is in the grid.
const SWEEP: &str = r#"
name = "shards"
seed = 11
[defaults]
sessions = 30
episodes = 60
stable-episodes = 10
[[experiment]]
name = "a"
domain = ["sorting", "maze"]
model = ["FB+PU", "RL"]
[[experiment]]
name = "b"
decision = "im-only"
model = ["FB+RU", "RL", "RL+PU", "FB"]
"#;

fn spawn(dir: &Path, out: &str, shard: &str) -> Child {
    command(
        dir,
        &[
            "sweep",
            "sweep.toml",
            "--out",
            out,
            "--shard",
            shard,
            "--threads",
            "1",
        ],
    )
    .stdout(std::process::Stdio::piped())
    .stderr(std::process::Stdio::piped())
    .spawn()
    .unwrap()
}

fn single(work: &Path) {
    std::fs::write(work.join("sweep.toml"), SWEEP).unwrap();
    succeeded(&tics(work, &["sweep", "sweep.toml", "--out", "single"]));
}

#[test]
fn four_shards_started_at_once_write_the_single_process_dataset() {
    let work = tempfile::tempdir().unwrap();
    single(work.path());
    // All four are started before any is waited for, so they claim the new directory and
    // write into it at the same time.
    let children: Vec<Child> = (1..=4)
        .map(|k| spawn(work.path(), "shared", &format!("{k}/4")))
        .collect();
    for child in children {
        let out = child.wait_with_output().unwrap();
        succeeded(&out);
    }
    let shared = work.path().join("shared");
    assert_eq!(assert_same_rows(&work.path().join("single"), &shared), 16);
    assert!(
        hidden_files(&shared).is_empty(),
        "{:?}",
        hidden_files(&shared)
    );
    assert_eq!(
        std::fs::read_to_string(shared.join("sweep.toml")).unwrap(),
        SWEEP
    );
    // Every shard's configurations are there, so the report is the single process's.
    assert_eq!(
        tics(work.path(), &["report", "shared"]).stdout,
        tics(work.path(), &["report", "single"]).stdout
    );
}

#[test]
fn two_processes_of_the_same_shard_never_publish_a_torn_file() {
    let work = tempfile::tempdir().unwrap();
    single(work.path());
    let children: Vec<Child> = ["1/2", "1/2", "2/2", "2/2", "1/2"]
        .iter()
        .map(|shard| spawn(work.path(), "same", shard))
        .collect();
    for child in children {
        succeeded(&child.wait_with_output().unwrap());
    }
    let same = work.path().join("same");
    assert_eq!(assert_same_rows(&work.path().join("single"), &same), 16);
    assert!(hidden_files(&same).is_empty(), "{:?}", hidden_files(&same));
    // A rerun finds every file complete and valid.
    let again = succeeded(&tics(
        work.path(),
        &["sweep", "sweep.toml", "--out", "same"],
    ));
    assert!(
        again.contains("8 of 8 configurations already done"),
        "{again}"
    );
}
