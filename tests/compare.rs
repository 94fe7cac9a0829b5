//! `tics compare` on real results directories: cells match by configuration, each side's
//! figures and intervals are the report's, a large effect is found and refused inputs exit 2.

mod common;

use std::collections::HashMap;
use std::path::Path;

use common::{succeeded, tics};

const BOTH: &str = "\"FB\", \"FB+PU\"";

/// A small sweep `file` (its results go to the directory of its stem) with seed `seed`:
/// sorting with `models` at two feedback error rates, and the maze.
fn sweep(dir: &Path, file: &str, seed: u64, models: &str, extra: &str) {
    let text = format!(
        "name = \"cmp\"\nseed = {seed}\n\n[defaults]\nsessions = 120\nepisodes = 250\nmax-steps = 300\nstable-episodes = 20\n\n[[experiment]]\nname = \"noisy\"\nmodel = [{models}]\nfeedback-error = [0, 0.3]\n{extra}\n[[experiment]]\nname = \"maze\"\ndomain = \"maze\"\nmodel = [\"RL+FB+PU\"]\n"
    );
    std::fs::write(dir.join(file), text).unwrap();
    let out = file.trim_end_matches(".toml");
    succeeded(&tics(dir, &["sweep", file, "--out", out, "--threads", "2"]));
}

/// CSV text as rows of named fields.
fn csv_rows(text: &str) -> Vec<HashMap<String, String>> {
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|line| {
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields.len(), header.len(), "{line}");
            header
                .iter()
                .cloned()
                .zip(fields.iter().map(|f| f.to_string()))
                .collect()
        })
        .collect()
}

fn stdout(out: &std::process::Output) -> String {
    succeeded(out);
    String::from_utf8(out.stdout.clone()).unwrap()
}

#[test]
fn two_seeds_match_cell_by_cell_with_the_reports_figures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    sweep(d, "a.toml", 1, BOTH, "");
    sweep(d, "b.toml", 2, BOTH, "");
    let rows = csv_rows(&stdout(&tics(d, &["compare", "a", "b", "--format", "csv"])));
    // 4 sorting configurations × 2 criteria + 1 maze configuration × 1, × 4 statistics.
    assert_eq!(rows.len(), 9 * 4);
    for side in ["a", "b"] {
        for q in ["50", "99"] {
            let report = csv_rows(&stdout(&tics(
                d,
                &[
                    "report",
                    side,
                    "--format",
                    "csv",
                    "--ci",
                    "95",
                    "--percentile",
                    q,
                ],
            )));
            for r in &report {
                let row = rows
                    .iter()
                    .find(|c| {
                        c["experiment"] == r["experiment"]
                            && c["criterion"] == r["criterion"]
                            && c["model"] == r["model"]
                            && c["value"] == r["value"]
                            && c["statistic"] == format!("p{q}")
                    })
                    .unwrap_or_else(|| panic!("no comparison row for {r:?}"));
                assert_eq!(row[side], r["steps"], "{side} p{q} {r:?}");
                assert_eq!(row[&format!("{side}_lo")], r["lo"]);
                assert_eq!(row[&format!("{side}_hi")], r["hi"]);
                assert_eq!(row[&format!("not_converged_{side}")], r["not_converged"]);
            }
        }
    }
    for row in &rows {
        let (a, b, ratio) = (&row["a"], &row["b"], &row["ratio"]);
        if let (Ok(a), Ok(b), Ok(ratio)) =
            (a.parse::<f64>(), b.parse::<f64>(), ratio.parse::<f64>())
        {
            if a > 0.0 {
                // Both sides are rounded to 2 decimals and the ratio to 4.
                assert!(
                    (ratio - b / a).abs() <= 1e-4 + 0.01 * (b + 1.0) / (a * a),
                    "{row:?}"
                );
            }
        }
        assert!(row["differs"] == "true" || row["differs"] == "false");
    }
    // The table says how many differ, out of all comparisons.
    let table = stdout(&tics(d, &["compare", "a", "b"]));
    let differ = rows.iter().filter(|r| r["differs"] == "true").count();
    assert!(
        table.contains(&format!("{differ} of 36 comparisons differ")),
        "{table}"
    );
}

#[test]
fn a_variant_against_its_baseline_differs_where_the_effect_is_large() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    sweep(d, "base.toml", 1, "\"FB\"", "");
    sweep(d, "variant.toml", 2, "\"FB+PU\"", "");
    let args = [
        "compare",
        "base",
        "variant",
        "--statistics",
        "p50,iqm",
        "--format",
        "csv",
    ];
    // Without --ignore model nothing but the maze matches.
    let maze_only = csv_rows(&stdout(&tics(d, &args)));
    assert!(
        maze_only.iter().all(|r| r["experiment"] == "maze"),
        "{maze_only:?}"
    );
    let mut with_ignore = args.to_vec();
    with_ignore.extend(["--ignore", "model"]);
    let rows = csv_rows(&stdout(&tics(d, &with_ignore)));
    let sorting: Vec<&HashMap<String, String>> =
        rows.iter().filter(|r| r["experiment"] == "noisy").collect();
    // 2 feedback error rates × 2 criteria × 2 statistics, FB (A) against FB+PU (B), which
    // the instructions make several times faster.
    assert_eq!(sorting.len(), 8, "{rows:?}");
    for r in sorting {
        assert_eq!(r["model"], "FB");
        let ratio: f64 = r["ratio"].parse().unwrap();
        assert!(ratio < 0.5, "{r:?}");
        assert_eq!(r["differs"], "true", "{r:?}");
        assert!(r["diff_hi"].parse::<f64>().unwrap() < 0.0);
        assert!(r["ratio_hi"].parse::<f64>().unwrap() < 1.0);
    }
}

#[test]
fn refused_comparisons_exit_2_naming_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    sweep(d, "a.toml", 1, BOTH, "");
    let refused = |args: &[&str], wanted: &[&str]| {
        let out = tics(d, args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        for w in wanted {
            assert!(stderr.contains(w), "{args:?}: {stderr} lacks {w}");
        }
    };
    refused(
        &["compare", "a", "a"],
        &["--experiment-a", "--experiment-b"],
    );
    refused(&["compare", "a", "missing"], &["missing"]);
    refused(
        &[
            "compare",
            "a",
            "a",
            "--experiment-a",
            "noisy",
            "--experiment-b",
            "nosy",
        ],
        &["nosy", "`noisy`", "`maze`"],
    );
    refused(
        &[
            "compare",
            "a",
            "a",
            "--experiment-a",
            "noisy",
            "--experiment-b",
            "maze",
        ],
        &["--ignore"],
    );
    refused(
        &["compare", "a", "a", "--ignore", "modle"],
        &["modle", "model"],
    );
    refused(
        &["compare", "a", "a", "--statistics", "median"],
        &["median", "p99"],
    );
    refused(&["compare", "a", "a", "--ci", "100"], &["confidence"]);
    // Different sessions per configuration still match: only the seed and the sessions may
    // differ without --ignore. Another number of episodes does not.
    sweep(d, "c.toml", 2, BOTH, "episodes = 200\n");
    let out = tics(
        d,
        &[
            "compare",
            "a",
            "c",
            "--experiment-a",
            "maze",
            "--experiment-b",
            "maze",
        ],
    );
    let table = stdout(&out);
    assert!(table.contains("RL+FB+PU"), "{table}");
    let out = tics(
        d,
        &[
            "compare",
            "a",
            "c",
            "--experiment-a",
            "noisy",
            "--experiment-b",
            "noisy",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
}

/// `tics report DIR | head -1`: the reader leaves early, which is not a failure.
#[test]
fn a_reader_that_leaves_early_is_not_a_failure() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    sweep(d, "a.toml", 1, BOTH, "");
    sweep(d, "b.toml", 2, BOTH, "");
    for args in [&["report", "a"][..], &["compare", "a", "b"]] {
        let mut child = common::command(d, args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(out.status.success(), "{args:?}: {stderr}");
    }
}
