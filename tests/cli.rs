//! The `tics` binary as a user meets it: `tics run`'s JSON and warnings, bad input refused
//! with a message that names the problem and exit status 2, a failure while running with 1,
//! and maps identified by their grid.

use std::path::Path;
use std::process::Command;

use tics::config::{Config, DomainKind};
use tics::engine::{self, EngineKind, RunOptions};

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

/// Runs `tics ARGS`, which must be refused as input the user must fix: exit status 2, and
/// a message on stderr holding every one of `wanted`.
fn refused(args: &[&str], wanted: &[&str]) {
    let out = tics(args);
    let message = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {message}");
    for w in wanted {
        assert!(message.contains(w), "{args:?}: {message:?} lacks {w:?}");
    }
}

/// The arguments of a small `tics run`, so that what is refused is only the extra flag.
const SMALL: [&str; 7] = [
    "run",
    "--sessions",
    "5",
    "--episodes",
    "30",
    "--stable-episodes",
    "5",
];

fn small(extra: &[&str]) -> Vec<String> {
    SMALL.iter().chain(extra).map(|s| s.to_string()).collect()
}

fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

#[test]
fn bad_flags_and_values_exit_2_naming_the_problem() {
    refused(&["run", "--model", "PU"], &["unknown model", "FB+PU"]);
    refused(&["run", "--model", "FB+RL"], &["unknown model"]);
    refused(&["run", "--domain", "moon"], &["moon", "sorting"]);
    refused(&["run", "--no-such-flag"], &["--no-such-flag"]);
    refused(&["run", "--sessions", "-3"], &["-3"]);
    refused(&["run", "--gamma", "high"], &["--gamma", "high"]);
    refused(
        &["run", "--instruction-rate", "1.5"],
        &["instruction-rate", "probability"],
    );
    refused(
        &["run", "--feedback-error=-0.1"],
        &["feedback-error", "probability"],
    );
    refused(&["run", "--epsilon", "2"], &["epsilon", "probability"]);
    refused(&["run", "--epsilon-decay=-1"], &["epsilon-decay", "≥ 0"]);
    refused(&["run", "--alpha", "5"], &["alpha", "step size", "0 to 1"]);
    refused(&["run", "--beta", "1.5"], &["beta", "step size"]);
    // Out of range is refused even where the model ignores the parameter.
    refused(
        &["run", "--model", "FB", "--alpha", "5"],
        &["alpha", "step size"],
    );
    refused(&["run", "--sessions", "0"], &["sessions", "at least 1"]);
    refused(&["run", "--max-steps", "0"], &["max-steps", "at least 1"]);
    refused(
        &["run", "--episodes", "50"],
        &["stable-episodes", "longer than the session"],
    );
    refused(&["run", "--map", "nowhere.txt"], &["map", "maze"]);
    refused(&["sweep", "x.toml", "--shard", "3/2"], &["3/2", "K/N"]);
    refused(
        &["report", "/nonexistent/results"],
        &["/nonexistent/results"],
    );
}

/// `tics run --domain maze --map FILE` with `text` in FILE, which must be refused.
fn map_refused(text: &[u8], wanted: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map.txt");
    std::fs::write(&map, text).unwrap();
    let path = map.to_str().unwrap();
    let wanted: Vec<&str> = wanted.iter().copied().chain([path]).collect();
    refused(&["run", "--domain", "maze", "--map", path], &wanted);
}

#[test]
fn bad_map_files_exit_2_naming_the_problem_and_its_place() {
    refused(
        &["run", "--domain", "maze", "--map", "/nonexistent/map.txt"],
        &["cannot read /nonexistent/map.txt", "check the path"],
    );
    let dir = tempfile::tempdir().unwrap();
    refused(
        &[
            "run",
            "--domain",
            "maze",
            "--map",
            dir.path().to_str().unwrap(),
        ],
        &["cannot read"],
    );
    map_refused(b"####\n#GG#\n####\n", &["line 2, column 3", "second goal"]);
    map_refused(b"#####\n#..G#\n####\n", &["line 3", "as long as the first"]);
    map_refused(b"####\n#..#\n####\n", &["no goal"]);
    map_refused(
        b"######\n#G#..#\n######\n",
        &["line 2, column 4", "cannot reach the goal"],
    );
    map_refused(
        b"####\n#Gx#\n####\n",
        &["line 2, column 3", "unknown character"],
    );
    map_refused(
        b"#####\n#G .#\n#####\n",
        &[
            "line 2, column 3",
            "spaces inside a row are not allowed",
            "`.`",
        ],
    );
    map_refused(b"####\n#G.#\n\n####\n", &["line 3", "empty line"]);
    map_refused(b"\n \n", &["empty"]);
    map_refused(
        b"G\xff.\n",
        &["is not text", "must be UTF-8 text", "byte 1"],
    );
}

#[test]
fn bad_sweep_files_and_results_directories_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let typo = dir.path().join("typo.toml");
    std::fs::write(
        &typo,
        "name = \"typo\"\nseed = 1\n[defaults]\nsesions = 10\n[[experiment]]\nname = \"a\"\n",
    )
    .unwrap();
    refused(
        &["sweep", typo.to_str().unwrap()],
        &["typo.toml", "line 4", "unknown key `sesions`"],
    );
    let missing = dir.path().join("missing.toml");
    refused(
        &["sweep", missing.to_str().unwrap()],
        &["cannot read", "missing.toml"],
    );
    // A sweep that would run, into an --out that is a file, or under one.
    let good = dir.path().join("good.toml");
    std::fs::write(
        &good,
        "name = \"good\"\nseed = 1\n[defaults]\nsessions = 2\nepisodes = 5\nstable-episodes = 1\n\
         [[experiment]]\nname = \"a\"\n",
    )
    .unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a directory").unwrap();
    for out in [file.clone(), file.join("results")] {
        refused(
            &[
                "sweep",
                good.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            &[file.to_str().unwrap()],
        );
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"not a directory");
}

#[test]
fn a_failure_while_running_exits_1() {
    // The input is fine; writing the report is what fails.
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        eprintln!("skipped: this system has no /dev/full");
        return;
    };
    let out = Command::new(env!("CARGO_BIN_EXE_tics"))
        .args(small(&["--json"]))
        .stdout(full)
        .output()
        .unwrap();
    let message = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{message}");
    assert!(message.contains("writing the report"), "{message}");
}

#[test]
fn help_states_the_exit_status() {
    let out = tics(&["--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(
        help.contains("Exit status: 0 on success; 2 when the input must be fixed"),
        "{help}"
    );
}

#[test]
fn ignored_parameters_given_on_the_command_line_are_warned_about() {
    let run = |extra: &[&str]| {
        let args = small(&[&["--json"], extra].concat());
        let out = tics(&strs(&args));
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        (
            String::from_utf8(out.stderr).unwrap(),
            json["criteria"].clone(),
        )
    };
    let (quiet, plain) = run(&["--model", "FB+PU"]);
    assert!(!quiet.contains("warning"), "{quiet}");
    let (warned, ignored) = run(&[
        "--model",
        "FB+PU",
        "--alpha",
        "0.3",
        "--gamma",
        "0.1",
        "--instruction-rate",
        "0.5",
    ]);
    assert!(
        warned.contains("warning: --alpha has no effect on model FB+PU (SPEC §6); it is ignored"),
        "{warned}"
    );
    assert!(
        warned.contains("warning: --gamma has no effect"),
        "{warned}"
    );
    // FB+PU is instructed: the instruction rate matters and changes the figures.
    assert!(!warned.contains("--instruction-rate"), "{warned}");
    let (_, rated) = run(&["--model", "FB+PU", "--instruction-rate", "0.5"]);
    assert_ne!(rated, plain);
    let (_, ignored_only) = run(&["--model", "FB+PU", "--alpha", "0.3", "--gamma", "0.1"]);
    assert_eq!(ignored_only, plain);
    assert_ne!(ignored, plain);
    // A flag given at its default value is still a flag given.
    let (warned, _) = run(&[
        "--model",
        "RL",
        "--decision",
        "arbitrate",
        "--feedback-rate",
        "0.2",
    ]);
    assert!(
        warned.contains("--decision has no effect on model RL")
            && warned.contains("--feedback-rate has no effect on model RL"),
        "{warned}"
    );
    // A parameter the configuration rules out, not the model, names that choice.
    let (warned, asked) = run(&[
        "--model",
        "FB+PU",
        "--ask-below",
        "0.5",
        "--signal-choice",
        "favourite",
    ]);
    assert!(
        warned.contains("--ask-below has no effect unless protocol = ask (it is transparent)")
            && warned.contains("--signal-choice has no effect unless signals-per-action > 1"),
        "{warned}"
    );
    assert_eq!(asked, plain);
    let (warned, _) = run(&[
        "--model",
        "FB+PU",
        "--protocol",
        "ask",
        "--ask-below",
        "0.5",
    ]);
    assert!(!warned.contains("--ask-below"), "{warned}");
}

/// No run that validation accepts diverges (α, β in [0, 1] keep the values finite), so the
/// count is 0 here; that it counts marked sessions is the unit test of the table's line
/// (`the_table_shows_diverged_sessions_only_when_there_are_some`), the same `Report` field.
#[test]
fn json_has_the_diverged_count_and_a_valid_run_has_none() {
    let json = tics_json(&strs(&small(&["--model", "RL+FB+RU", "--json"])));
    assert_eq!(json["diverged"].as_u64(), Some(0), "{json}");
}

/// The figures of `tics run` on the map `text` (with the same small size every time).
fn map_figures(dir: &Path, name: &str, text: &[u8]) -> serde_json::Value {
    let map = dir.join(name);
    std::fs::write(&map, text).unwrap();
    let args = small(&[
        "--domain",
        "maze",
        "--map",
        map.to_str().unwrap(),
        "--model",
        "RL+PU",
        "--json",
    ]);
    let json = tics_json(&strs(&args));
    serde_json::json!([json["criteria"], json["session_steps"]])
}

#[test]
fn a_map_is_its_grid_not_its_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let plain = "#######\n#.#...#\n#...#G#\n#######\n";
    let same = [
        plain.replace('\n', "\r\n"),
        plain.replace('\n', "  \t\n"),
        plain.trim_end().to_string(),
        format!("{plain}\n\n"),
    ];
    let figures = map_figures(dir.path(), "plain.txt", plain.as_bytes());
    for (i, text) in same.iter().enumerate() {
        let other = map_figures(dir.path(), &format!("same-{i}.txt"), text.as_bytes());
        assert_eq!(other, figures, "{text:?}");
    }
    // Through the library: the same stream key, the same sessions, bit for bit.
    let config_of = |name: &str| Config {
        domain: DomainKind::Maze,
        map: Some(dir.path().join(name)),
        model: "RL+PU".parse().unwrap(),
        sessions: 8,
        episodes: 40,
        stable_episodes: 5,
        ..Config::default()
    };
    let run = |config: &Config| {
        let domain = tics::shell::maps::load_domain(config).unwrap();
        let experiment = engine::run(config, &domain, &RunOptions::new(EngineKind::Batch));
        (config.stream_key(&domain), experiment.unwrap().sessions)
    };
    let (key, sessions) = run(&config_of("plain.txt"));
    for i in 0..same.len() {
        let (other_key, other_sessions) = run(&config_of(&format!("same-{i}.txt")));
        assert_eq!(other_key, key);
        assert_eq!(other_sessions, sessions);
    }
    // A different grid (one wall moved) is a different map.
    std::fs::write(
        dir.path().join("other.txt"),
        "#######\n#...#.#\n#.#..G#\n#######\n",
    )
    .unwrap();
    let (other_key, _) = run(&config_of("other.txt"));
    assert_ne!(other_key, key);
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

/// `--ci` adds each criterion's intervals to `--json`, around the estimates; without it the
/// object is as it was.
#[test]
fn run_ci_adds_intervals_to_json() {
    let args = [
        "run",
        "--sessions",
        "40",
        "--episodes",
        "100",
        "--stable-episodes",
        "10",
    ];
    let with = tics_json(&[&args[..], &["--json", "--ci", "95"]].concat());
    let plain = tics_json(&[&args[..], &["--json"]].concat());
    assert!(plain["criteria"][0].get("intervals").is_none());
    for (c, p) in with["criteria"]
        .as_array()
        .unwrap()
        .iter()
        .zip(plain["criteria"].as_array().unwrap())
    {
        let mut figures = c.clone();
        let intervals = figures
            .as_object_mut()
            .unwrap()
            .remove("intervals")
            .unwrap();
        assert_eq!(&figures, p);
        assert_eq!(intervals["ci"], 95.0);
        for q in ["p50", "p90", "p99"] {
            let (lo, hi) = (intervals[q]["lo"].as_f64(), intervals[q]["hi"].as_f64());
            let point = c[q].as_f64().unwrap();
            assert!(
                lo.unwrap() <= point && hi.is_none_or(|hi| point <= hi),
                "{c}"
            );
        }
        let iqm = intervals["iqm"].as_f64().unwrap();
        assert!(intervals["iqm_interval"]["lo"].as_f64().unwrap() <= iqm);
        let share = intervals["not_converged_share"].as_array().unwrap();
        assert!(share[0].as_f64().unwrap() <= share[1].as_f64().unwrap());
    }
    let table = tics(&[&args[..], &["--ci", "95"]].concat());
    let text = String::from_utf8(table.stdout).unwrap();
    assert!(
        text.contains("IQM") && text.contains("95 % percentile-bootstrap"),
        "{text}"
    );
}

#[test]
fn a_confidence_outside_0_to_100_exits_2_naming_the_flag() {
    let wanted = ["--ci", "percentage above 0 and below 100"];
    for bad in ["0", "100", "-5", "120", "ninety"] {
        let flag = format!("--ci={bad}");
        refused(&strs(&small(&[&flag])), &wanted);
        refused(&["report", ".", &flag], &wanted);
    }
}
