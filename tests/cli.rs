//! The `tics` binary as a user meets it: `tics run`'s JSON, and bad input refused with a
//! message that names the problem.

use std::process::Command;

fn tics(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tics"))
        .args(args)
        .output()
        .unwrap()
}

/// `tics ARGS`, which must succeed, with its standard output read as JSON.
fn tics_json(args: &[&str]) -> serde_json::Value {
    let out = tics(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn run_json_has_every_figure() {
    let json = tics_json(&[
        "run",
        "--domain",
        "maze",
        "--model",
        "FB+PU",
        "--sessions",
        "20",
        "--episodes",
        "60",
        "--stable-episodes",
        "10",
        "--json",
    ]);
    let criteria = json["criteria"].as_array().unwrap();
    assert_eq!(criteria.len(), 1);
    let c = &criteria[0];
    assert_eq!(c["criterion"], "horizon");
    assert_eq!(c["sessions"], 20);
    for key in [
        "not_converged",
        "p50",
        "p90",
        "p99",
        "max_feedback",
        "max_instructions",
        "max_signals",
    ] {
        assert!(c.get(key).is_some(), "missing {key}");
    }
    assert!(json["session_steps"].as_u64().unwrap() >= 20 * 60);
    for key in [
        "wall_seconds",
        "session_steps_per_second",
        "lane_utilisation",
    ] {
        assert!(json[key].as_f64().unwrap() > 0.0, "{key}");
    }
}

#[test]
fn none_converged_prints_null_and_na() {
    // Feedback that is always flipped teaches the opposite of the task: nothing converges.
    let args = [
        "run",
        "--model",
        "FB",
        "--feedback-error",
        "1",
        "--sessions",
        "5",
        "--episodes",
        "30",
        "--stable-episodes",
        "5",
    ];
    let json = tics_json(&[&args[..], &["--json"]].concat());
    assert_eq!(json["criteria"][0]["not_converged"], 5);
    assert!(json["criteria"][0]["p99"].is_null());
    assert!(json["criteria"][0]["max_signals"].is_null());
    let table = String::from_utf8(tics(&args).stdout).unwrap();
    assert!(table.contains("NA"), "{table}");
}

#[test]
fn engines_print_the_same_figures() {
    let figures = |engine: &str| {
        let json = tics_json(&[
            "run",
            "--model",
            "RL+FB+RU",
            "--sessions",
            "19",
            "--episodes",
            "80",
            "--stable-episodes",
            "5",
            "--engine",
            engine,
            "--json",
        ]);
        json["criteria"].clone()
    };
    assert_eq!(figures("reference"), figures("batch"));
}

fn refused(args: &[&str], wanted: &[&str]) {
    let out = tics(args);
    assert!(!out.status.success(), "{args:?} was accepted");
    let message = String::from_utf8_lossy(&out.stderr);
    for w in wanted {
        assert!(message.contains(w), "{args:?}: {message:?} lacks {w:?}");
    }
}

#[test]
fn bad_input_is_refused_with_a_clear_message() {
    refused(&["run", "--model", "PU"], &["unknown model", "FB+PU"]);
    refused(
        &["run", "--instruction-rate", "1.5"],
        &["instruction-rate", "probability"],
    );
    refused(&["run", "--sessions", "0"], &["sessions", "at least 1"]);
    refused(&["run", "--map", "nowhere.txt"], &["map", "maze"]);
    refused(
        &["run", "--domain", "maze", "--map", "/nonexistent/map.txt"],
        &["/nonexistent/map.txt"],
    );
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("two-goals.txt");
    std::fs::write(&map, "####\n#GG#\n####\n").unwrap();
    refused(
        &["run", "--domain", "maze", "--map", map.to_str().unwrap()],
        &["line 2, column 3", "second goal"],
    );
}

#[test]
fn a_user_map_runs() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("corridor.txt");
    std::fs::write(&map, "#######\n#....G#\n#######\n").unwrap();
    let json = tics_json(&[
        "run",
        "--domain",
        "maze",
        "--map",
        map.to_str().unwrap(),
        "--model",
        "FB+PU",
        "--sessions",
        "10",
        "--episodes",
        "50",
        "--stable-episodes",
        "5",
        "--json",
    ]);
    assert_eq!(json["criteria"][0]["not_converged"], 0);
}
