//! What a session did on its way (the robot experiment's measures, SPEC §8), on the
//! shipped domains: the counts agree with what the teacher's rules imply, they are kept only
//! when asked for, and `tics run` and `tics report --behaviour` print them.

mod common;

use common::{succeeded, tics};
use tics::config::{Config, Switch};
use tics::engine::{self, EngineKind, Experiment, RunOptions};

fn run(config: &Config) -> Experiment {
    let domain = config.build_domain(None).unwrap();
    engine::run(config, &domain, &RunOptions::new(EngineKind::Batch)).unwrap()
}

/// `tics ARGS` in `dir`, which must succeed; its stdout.
fn stdout(dir: &std::path::Path, args: &[&str]) -> String {
    let out = tics(dir, args);
    succeeded(&out);
    String::from_utf8(out.stdout).unwrap()
}

/// Under the ideal transparent teacher a state is instructed exactly once, at its first
/// visit (the Contingency Model shows nothing there before, the right signal after), so a
/// session's instructions are the states it visited.
#[test]
fn an_ideal_teacher_instructs_each_visited_state_once() {
    for domain in ["sorting", "maze"] {
        let config = Config {
            domain: domain.parse().unwrap(),
            model: "FB+PU".parse().unwrap(),
            sessions: 40,
            episodes: 150,
            behaviour: Switch::On,
            ..Config::default()
        };
        let n_states = config.build_domain(None).unwrap().n_states as u32;
        for s in run(&config).sessions {
            let b = s.behaviour;
            let visited = b.states_visited.unwrap();
            assert_eq!(s.instructions_total, u64::from(visited), "{domain}");
            assert!(visited > 1 && visited <= n_states, "{domain}");
            assert!(
                b.negative_feedback_total.unwrap() < s.feedback_total,
                "{domain}"
            );
            assert_eq!(
                (b.undesired_states_visited, b.undesired_steps),
                (None, None)
            );
        }
    }
}

/// Error-free feedback moves a pair's preference the same way every time, so it never comes
/// back to 0: every visited state holds at least one learned value, and at most one per
/// action. A model without feedback perceives no negative feedback. Not asked for, nothing
/// is counted, and nothing else changes.
#[test]
fn values_learned_are_bounded_by_the_visited_states() {
    let fb = Config {
        model: "FB".parse().unwrap(),
        sessions: 40,
        episodes: 100,
        behaviour: Switch::On,
        ..Config::default()
    };
    let counted = run(&fb).sessions;
    for s in &counted {
        let b = s.behaviour;
        let visited = b.states_visited.unwrap();
        let learned = b.values_learned.unwrap();
        assert!(learned >= visited, "{b:?}");
        assert!(learned <= visited * 8, "{b:?}");
        assert!(
            b.negative_feedback_total.unwrap() > 0,
            "an untaught FB learner errs"
        );
    }
    let rl = Config {
        model: "RL".parse().unwrap(),
        ..fb.clone()
    };
    for s in run(&rl).sessions {
        assert_eq!(s.feedback_total, 0);
        assert_eq!(s.behaviour.negative_feedback_total, Some(0));
    }
    let plain = Config {
        behaviour: Switch::Off,
        ..fb
    };
    for (s, counted) in run(&plain).sessions.iter().zip(&counted) {
        assert_eq!(s.behaviour, Default::default());
        assert_eq!(s.convergence, counted.convergence);
        assert_eq!(s.steps_total, counted.steps_total);
    }
}

/// `tics run --behaviour on` prints the table, one line per measure, and `--json` carries
/// it; the undesired measures are NA on a domain that names no undesired state. `tics report
/// --behaviour` prints it per configuration, as a table and as CSV.
#[test]
fn run_and_report_print_the_table() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    let args = [
        "run",
        "--sessions",
        "30",
        "--episodes",
        "80",
        "--stable-episodes",
        "10",
    ];
    let plain = stdout(dir, &args);
    assert!(!plain.contains("states visited"), "{plain}");
    let with = stdout(dir, &[&args[..], &["--behaviour", "on"]].concat());
    for label in [
        "negative feedback",
        "states visited",
        "undesired states visited",
        "steps in undesired states",
        "values learned",
    ] {
        let line = with.lines().find(|l| l.starts_with(label)).unwrap();
        let words = label.split(' ').count();
        assert_eq!(line.split_whitespace().count(), words + 4, "{line}");
    }
    let json = stdout(dir, &[&args[..], &["--json", "--behaviour", "on"]].concat());
    let json: serde_json::Value = serde_json::from_str(&json).unwrap();
    let measures = json["behaviour"].as_array().unwrap();
    assert_eq!(measures.len(), 8);
    assert_eq!(measures[5]["measure"], "undesired states visited");
    assert!(measures[5]["mean"].is_null(), "{}", measures[5]);
    let (p50, p99) = (&measures[4]["p50"], &measures[4]["p99"]);
    assert!(p99.as_f64().unwrap() >= p50.as_f64().unwrap());

    std::fs::write(
        dir.join("sweep.toml"),
        "name = \"b\"\nseed = 3\n[defaults]\nsessions = 30\nepisodes = 80\nstable-episodes = 10\nbehaviour = \"on\"\n[[experiment]]\nname = \"e\"\nmodel = [\"FB\", \"FB+PU\"]\n",
    )
    .unwrap();
    succeeded(&tics(
        dir,
        &["sweep", "sweep.toml", "--out", "out", "--no-report"],
    ));
    let table = stdout(dir, &["report", "out", "--behaviour"]);
    let header = table
        .lines()
        .find(|l| l.starts_with("measure"))
        .unwrap_or_else(|| panic!("{table}"));
    assert!(
        header.contains("model=FB ") && header.ends_with("model=FB+PU"),
        "{header}"
    );
    let csv = stdout(dir, &["report", "out", "--behaviour", "--format", "csv"]);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "experiment,config_index,configuration,measure,sessions,mean,p50,p99"
    );
    assert_eq!(lines.len(), 1 + 2 * 8);
    assert!(
        lines.contains(&"e,0,model=FB,instructions,30,0,0,0"),
        "{csv}"
    );
    let undesired = lines
        .iter()
        .find(|l| l.contains(",steps in undesired states,"))
        .unwrap();
    assert!(undesired.ends_with(",0,,,"), "{undesired}");
    // Without the flag the report is what it was.
    let plain = stdout(dir, &["report", "out"]);
    assert!(!plain.contains("what the sessions did"), "{plain}");
}
