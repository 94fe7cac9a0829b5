//! Units below a configuration: `--session-range` parts run as separate
//! processes into one directory hold exactly the whole run's sessions, the report merges
//! them into the whole run's figures, and `--adopt` publishes a worker's files verified.

mod common;

use std::path::{Path, PathBuf};

use common::{command, dataset_files, rows, succeeded, tics};
use tics::shell::table::Table;

/// Four configurations of 37 sessions; 1 and 2 are the ones split.
const SWEEP: &str = r#"
name = "parts"
seed = 5
[defaults]
sessions = 37
episodes = 60
stable-episodes = 10
[[experiment]]
name = "a"
domain = ["sorting", "maze"]
model = ["FB+PU", "RL"]
"#;

fn setup() -> tempfile::TempDir {
    let work = tempfile::tempdir().unwrap();
    std::fs::write(work.path().join("sweep.toml"), SWEEP).unwrap();
    succeeded(&tics(
        work.path(),
        &["sweep", "sweep.toml", "--out", "whole", "--no-report"],
    ));
    work
}

/// Every row of `files` under `root`, one batch, in the order given.
fn all_rows(root: &Path, files: &[PathBuf]) -> Table {
    let batches: Vec<Table> = files.iter().flat_map(|f| rows(&root.join(f))).collect();
    Table::concat(batches[0].schema().clone(), &batches).unwrap()
}

fn report(dir: &Path, out: &str, extra: &[&str]) -> String {
    let mut args = vec!["report", out];
    args.extend_from_slice(extra);
    let output = tics(dir, &args);
    succeeded(&output);
    String::from_utf8(output.stdout).unwrap()
}

/// Runs configuration 1 as 3 parts and 2 as 4 (uneven), each part its own process, started
/// together, and the other two whole.
fn run_parts(dir: &Path, out: &str) {
    let mut children = Vec::new();
    for (configs, range) in [
        ("1", "0..5"),
        ("1", "5..30"),
        ("1", "30..37"),
        ("2", "0..1"),
        ("2", "1..12"),
        ("2", "12..36"),
        ("2", "36..37"),
    ] {
        children.push(
            command(
                dir,
                &[
                    "sweep",
                    "sweep.toml",
                    "--out",
                    out,
                    "--configs",
                    configs,
                    "--session-range",
                    range,
                    "--threads",
                    "1",
                    "--no-report",
                ],
            )
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
        );
    }
    for child in children {
        succeeded(&child.wait_with_output().unwrap());
    }
    let whole = tics(
        dir,
        &[
            "sweep",
            "sweep.toml",
            "--out",
            out,
            "--configs",
            "0,3",
            "--no-report",
        ],
    );
    let stdout = String::from_utf8_lossy(&whole.stdout).into_owned();
    succeeded(&whole);
    assert!(stdout.is_empty(), "--no-report printed {stdout}");
}

#[test]
fn parts_run_apart_hold_the_whole_run_and_report_as_it() {
    let work = setup();
    let dir = work.path();
    run_parts(dir, "parts");
    let (whole, parts) = (dir.join("whole"), dir.join("parts"));
    for (index, count) in [(1, 3), (2, 4)] {
        let stem = format!("config-{index:04}");
        let of = |root: &Path, kind: &str, whole: bool| -> Vec<PathBuf> {
            dataset_files(root)
                .into_iter()
                .filter(|f| f.starts_with(kind))
                .filter(|f| {
                    let name = f.file_name().unwrap().to_string_lossy().into_owned();
                    name.starts_with(&stem) && (name == format!("{stem}.parquet")) == whole
                })
                .collect()
        };
        let part_files = of(&parts, "sessions", false);
        assert_eq!(part_files.len(), count, "{part_files:?}");
        assert!(of(&parts, "sessions", true).is_empty());
        // The parts list in session order, so their rows put together are the whole's.
        assert_eq!(
            all_rows(&parts, &part_files),
            all_rows(&whole, &of(&whole, "sessions", true)),
            "{stem}"
        );
        assert_eq!(of(&parts, "curves", false).len(), count);
    }
    // Curves from the parts' merged histograms are the whole run's curves, configuration
    // for configuration (`tics report --curves`).
    let (merged, warnings) = tics::shell::curves::merged(&dir.join("parts")).unwrap();
    let (expected, _) = tics::shell::curves::merged(&dir.join("whole")).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(merged.len(), expected.len());
    for (merged, expected) in merged.iter().zip(&expected) {
        assert_eq!(merged.columns(), expected.columns(), "merged curves");
    }
    assert_eq!(report(dir, "parts", &[]), report(dir, "whole", &[]));
    let csv = ["--format", "csv", "--ci", "95"];
    assert_eq!(report(dir, "parts", &csv), report(dir, "whole", &csv));
    // What the sessions did merges session by session too.
    for behaviour in [&["--behaviour"][..], &["--behaviour", "--format", "csv"]] {
        let whole = report(dir, "whole", behaviour);
        assert!(whole.contains("states visited"), "{whole}");
        assert_eq!(report(dir, "parts", behaviour), whole);
    }

    // Everything is done: a whole rerun and a part rerun run nothing and move nothing.
    let before = dataset_files(&parts);
    let rerun = succeeded(&tics(
        dir,
        &["sweep", "sweep.toml", "--out", "parts", "--no-report"],
    ));
    assert!(
        rerun.contains("4 of 4 configurations already done, 0 to run"),
        "{rerun}"
    );
    let rerun = succeeded(&tics(
        dir,
        &[
            "sweep",
            "sweep.toml",
            "--out",
            "parts",
            "--configs",
            "2",
            "--session-range",
            "1..12",
            "--no-report",
        ],
    ));
    assert!(rerun.contains("1 of 1 units"), "{rerun}");
    assert!(rerun.contains("0 to run"), "{rerun}");
    assert_eq!(dataset_files(&parts), before);
    assert!(!parts.join("superseded").exists());
}

fn part(dir: &Path, out: &str, configs: &str, range: &str) {
    succeeded(&tics(
        dir,
        &[
            "sweep",
            "sweep.toml",
            "--out",
            out,
            "--configs",
            configs,
            "--session-range",
            range,
            "--no-report",
        ],
    ));
}

#[test]
fn overlapping_parts_are_refused_and_a_gap_is_reported_as_missing() {
    let work = setup();
    let dir = work.path();
    part(dir, "gap", "0-3", "0..20");
    part(dir, "gap", "1", "25..37");
    part(dir, "gap", "0", "20..37");
    let out = tics(dir, &["report", "gap"]);
    let stderr = succeeded(&out);
    assert!(
        stderr.contains("incomplete: a/config-0001 has parts for sessions 0..20, 25..37 of its 37"),
        "{stderr}"
    );
    assert!(
        stderr.contains("3 of the sweep's 4 configurations are not in"),
        "{stderr}"
    );

    part(dir, "gap", "1", "15..25");
    let out = tics(dir, &["report", "gap"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("hold the same sessions twice"), "{stderr}");
    assert!(
        stderr.contains("config-0001.part-00-20.parquet and")
            && stderr.contains("config-0001.part-15-25.parquet"),
        "{stderr}"
    );

    // A whole run never merges them: it computes the configuration whole and moves the
    // parts aside; the report then equals the whole run's.
    succeeded(&tics(
        dir,
        &["sweep", "sweep.toml", "--out", "gap", "--no-report"],
    ));
    assert_eq!(report(dir, "gap", &[]), report(dir, "whole", &[]));
    assert!(dir.join("gap/superseded").is_dir());
}

#[test]
fn configs_and_session_range_errors_exit_2_and_say_the_fix() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    std::fs::write(dir.join("sweep.toml"), SWEEP).unwrap();
    for (args, says) in [
        (vec!["--configs", "2,4"], "which has 4 configurations"),
        (vec!["--configs", "3-1"], "is not an index or a range A-B"),
        (vec!["--configs", "x"], "write e.g. `--configs 3,7-9`"),
        (
            vec!["--configs", "1", "--shard", "1/2"],
            "cannot be used with",
        ),
        (vec!["--session-range", "0..5"], "--configs"),
        (
            vec!["--configs", "1", "--session-range", "0..38"],
            "beyond configuration 1's 37 sessions",
        ),
        (vec!["--configs", "1", "--session-range", "5..5"], "A < B"),
        (vec!["--configs", "1", "--session-range", "5-9"], "A..B"),
        (vec!["--plan", "plan.json"], "needs --shard K/N"),
    ] {
        let mut all = vec!["sweep", "sweep.toml", "--out", "out"];
        all.extend(&args);
        let out = tics(dir, &all);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    assert!(!dir.join("out/sessions").exists());
}

#[test]
fn adopting_a_units_files_publishes_them_verified() {
    let work = setup();
    let dir = work.path();
    // A worker's unit, into a directory of its own.
    part(dir, "src", "2", "0..20");
    succeeded(&tics(
        dir,
        &[
            "sweep",
            "sweep.toml",
            "--out",
            "src",
            "--configs",
            "0,1,3",
            "--no-report",
        ],
    ));
    part(dir, "src", "2", "20..37");
    let adopted = succeeded(&tics(
        dir,
        &["sweep", "sweep.toml", "--out", "dest", "--adopt", "src"],
    ));
    assert!(adopted.contains("adopted 10 files"), "{adopted}");
    let files = dataset_files(&dir.join("src"));
    assert_eq!(files, dataset_files(&dir.join("dest")));
    for f in &files {
        assert_eq!(
            std::fs::read(dir.join("src").join(f)).unwrap(),
            std::fs::read(dir.join("dest").join(f)).unwrap(),
            "{}",
            f.display()
        );
    }
    assert_eq!(report(dir, "dest", &[]), report(dir, "whole", &[]));
    // Adopting again keeps what is there.
    let again = succeeded(&tics(
        dir,
        &["sweep", "sweep.toml", "--out", "dest", "--adopt", "src"],
    ));
    assert!(
        again.contains("10 already there and valid, kept"),
        "{again}"
    );

    // SRC of another sweep is refused.
    std::fs::write(
        dir.join("other.toml"),
        SWEEP.replace("seed = 5", "seed = 6"),
    )
    .unwrap();
    let out = tics(
        dir,
        &["sweep", "other.toml", "--out", "dest2", "--adopt", "src"],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is not the text of other.toml"));
    assert!(!dir.join("dest2").exists());

    // A corrupted file refuses the adoption before the destination is touched.
    let victim = dir.join("src/sessions/experiment=a/config-0002.part-20-37.parquet");
    let mut bytes = std::fs::read(&victim).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(&victim, bytes).unwrap();
    let out = tics(
        dir,
        &["sweep", "sweep.toml", "--out", "dest3", "--adopt", "src"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("config-0002.part-20-37.parquet"),
        "{stderr}"
    );
    assert!(stderr.contains("nothing was adopted"), "{stderr}");
    assert!(!dir.join("dest3").exists());
}
