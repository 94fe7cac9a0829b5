//! Task files (SPEC §10): every built-in domain exported and read back runs the built-in's
//! sessions bit for bit under every model; every malformed file is refused with its place; a
//! task is identified by its values; and a task of 10^5 states × `MAX_ACTIONS` actions runs.

mod common;

use std::time::Instant;

use tics::config::{
    Config, DomainKind, LearnerKind, Model, Representation, SignalChoice, TeacherPolicy,
};
use tics::domain::{task, Domain, Outcome, MAX_ACTIONS};
use tics::engine::{self, memory, EngineKind, Experiment, Job, RunOptions};
use tics::measure::{EpisodeRecord, Measure, SessionRecorder};
use tics::shell::sweep;

use common::{succeeded, tics};

/// A map of our own, with a cell of two optimal actions, for `export maze --map`.
const MAP: &str = "#####\n#..G#\n#...#\n#####\n";

/// The corridor of SPEC §10.
const CORRIDOR: &str = r#"
tics-task = 1
name = "corridor"
actions = ["Left", "Right"]
states = 3
state-names = ["west", "middle", "east"]
starts = [0, 1]
criteria = [{ name = "optimal", slack = 0 }, { name = "within-6", horizon = 6 }]
next = [
  [0, 1],   # west
  [0, 2],   # middle
  [1, 2],   # east: Right leaves through the door
]
reward = [[-0.1, -0.1], [-0.1, -0.1], [-0.1, 1.0]]
outcome = ["cc", "cc", "cs"]
"#;

/// The configuration the pins use: small, with episodes cut and sessions that converge under
/// some criteria and not others.
fn base(model: &str) -> Config {
    Config {
        sessions: 16,
        episodes: 60,
        max_steps: 50,
        stable_episodes: 5,
        seed: 7,
        model: model.parse().unwrap(),
        ..Config::default()
    }
}

fn run(config: &Config, domain: &Domain, record: bool) -> Experiment {
    let job = Job {
        record_episodes: record,
        ..Job::new(config, domain)
    };
    engine::run_job(job, &RunOptions::new(EngineKind::Batch)).unwrap()
}

/// The built-in domains to export: (label, configuration, map text).
fn built_ins() -> Vec<(String, Config, Option<&'static str>)> {
    let mut out = Vec::new();
    for domain in DomainKind::ALL {
        let representations: &[Representation] = if domain == DomainKind::RobotSorting {
            Representation::ALL
        } else {
            &[Representation::Small]
        };
        for &representation in representations {
            let config = Config {
                domain,
                representation,
                ..Config::default()
            };
            out.push((format!("{domain} {representation}"), config, None));
        }
    }
    let map = Config {
        domain: DomainKind::Maze,
        map: Some("own.map".into()),
        ..Config::default()
    };
    out.push(("maze own.map".to_string(), map, Some(MAP)));
    out
}

/// The configuration of `model` on the built-in `domain`, and the same on its exported task.
fn pair(domain: &Config, model: &str) -> (Config, Config) {
    let builtin = Config {
        domain: domain.domain,
        map: domain.map.clone(),
        representation: domain.representation,
        ..base(model)
    };
    let mut exported = Config {
        domain: DomainKind::Task,
        map: Some("exported.toml".into()),
        ..base(model)
    };
    if builtin.presented_episodes().is_some() {
        // The robot fixes its episodes (its presentations): `episodes` at its default stands
        // for them; a task file's presentations must be given, and agree.
        let builtin = Config {
            episodes: Config::default().episodes,
            ..builtin
        };
        exported.episodes = builtin.normalized().episodes;
        exported.stable_episodes = builtin.normalized().stable_episodes;
        return (builtin, exported);
    }
    (builtin, exported)
}

#[test]
fn every_exported_domain_reads_back_to_its_tables() {
    for (label, config, map) in built_ins() {
        let builtin = config.build_domain(map).unwrap();
        let text = task::write(&builtin, &label.replace(' ', "-"));
        let back = task::parse("exported.toml", &text).unwrap_or_else(|e| panic!("{label}: {e}"));
        assert_eq!(back.action_names, builtin.action_names, "{label}");
        assert_eq!(back.n_states, builtin.n_states, "{label}");
        assert_eq!(back.next, builtin.next, "{label}");
        assert_eq!(back.reward, builtin.reward, "{label}");
        assert_eq!(back.outcome, builtin.outcome, "{label}");
        assert_eq!(back.starts, builtin.starts, "{label}");
        assert_eq!(back.target, builtin.target, "{label}");
        assert_eq!(back.distance, builtin.distance, "{label}");
        assert_eq!(back.teacher, builtin.teacher, "{label}");
        assert_eq!(back.optimal, builtin.optimal, "{label}");
        assert_eq!(back.criteria, builtin.criteria, "{label}");
        assert_eq!(back.learner_state, builtin.learner_state, "{label}");
        assert_eq!(back.n_learner_states, builtin.n_learner_states, "{label}");
        assert_eq!(back.presentations, builtin.presentations, "{label}");
        assert_eq!(back.undesired, builtin.undesired, "{label}");
        assert_eq!(back.fingerprint(), builtin.fingerprint(), "{label}");
        assert!(back.identity.is_some() && builtin.identity.is_none());
        // Writing the read task again gives the same text: the format says everything.
        assert_eq!(
            task::write(&back, &label.replace(' ', "-")),
            text,
            "{label}"
        );
    }
}

/// A change of a configuration, for a table of cases.
type Setting = Box<dyn Fn(&mut Config)>;

/// The strongest check that the format says everything a task is: each exported built-in,
/// read back, gives the built-in's sessions, curves and (recorded) episodes bit for bit,
/// under every model, q-robot's two and the teacher variants that read the teacher's table.
#[test]
fn every_exported_domain_runs_the_built_ins_sessions_for_every_model() {
    let mut compared = 0;
    for (label, config, map) in built_ins() {
        let builtin = config.build_domain(map).unwrap();
        let exported = task::parse("exported.toml", &task::write(&builtin, "x")).unwrap();
        let mut cases: Vec<(String, Setting)> = Model::ALL
            .iter()
            .map(|&m| {
                let set: Setting = Box::new(move |c| c.model = m.parse().unwrap());
                (m.to_string(), set)
            })
            .collect();
        cases.push((
            "q-robot FB+RU".into(),
            Box::new(|c| {
                c.learner = LearnerKind::QRobot;
                c.model = "FB+RU".parse().unwrap();
            }),
        ));
        cases.push((
            "any-optimal, 2 favourite signals FB+PU".into(),
            Box::new(|c| {
                c.teacher_policy = TeacherPolicy::AnyOptimal;
                c.signals_per_action = 2;
                c.signal_choice = SignalChoice::Favourite;
                c.instruction_rate = 0.7;
                c.feedback_rate = 0.8;
            }),
        ));
        for (name, set) in &cases {
            let (mut a, mut b) = pair(&config, "FB+PU");
            set(&mut a);
            set(&mut b);
            b.validate().unwrap();
            b.check_task(&exported).unwrap();
            assert_eq!(
                a.stream_key(&builtin),
                b.stream_key(&exported),
                "{label} {name}"
            );
            let record = name == "RL+FB+PU";
            let (x, y) = (run(&a, &builtin, record), run(&b, &exported, record));
            assert_eq!(x.sessions, y.sessions, "{label} {name}");
            assert_eq!(x.curves, y.curves, "{label} {name}");
            assert_eq!(x.episodes, y.episodes, "{label} {name}");
            assert_eq!(x.session_steps, y.session_steps, "{label} {name}");
            compared += 1;
        }
    }
    // 6 domains (sorting, the two mazes, a map, robot-sorting small and large) × 11 cases.
    assert_eq!(compared, 6 * 11);
}

/// `tics task export` and `tics run --domain task --task FILE` end to end: the same figures
/// as the built-in.
#[test]
fn the_exported_file_runs_from_the_command_line_as_the_built_in() {
    let dir = tempfile::tempdir().unwrap();
    for (domain, extra) in [
        ("sorting", &[][..]),
        ("robot-sorting", &["--representation", "large"][..]),
    ] {
        let mut export = vec!["task", "export", domain, "--out", "t.toml"];
        export.extend(extra);
        succeeded(&tics(dir.path(), &export));
        let flags = [
            "--sessions",
            "40",
            "--episodes",
            if domain == "sorting" { "200" } else { "18" },
            "--stable-episodes",
            "6",
            "--json",
        ];
        let mut builtin = vec!["run", "--domain", domain];
        builtin.extend(extra);
        builtin.extend(flags);
        let mut from_file = vec!["run", "--domain", "task", "--task", "t.toml"];
        from_file.extend(flags);
        let figures = |args: &[&str]| {
            let out = tics(dir.path(), args);
            succeeded(&out);
            let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            (json["criteria"].clone(), json["behaviour"].clone())
        };
        let (a, b) = (figures(&builtin), figures(&from_file));
        assert_eq!(a, b, "{domain}");
        assert!(a.0.as_array().unwrap().len() == 2, "{a:?}");
    }
    // Without --out, the file is printed.
    let out = tics(dir.path(), &["task", "export", "maze-simplified"]);
    succeeded(&out);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("# A tics task file") && text.contains("states = 39"));
}

/// A good file with one line replaced, and what its refusal must say.
fn refused(from: &str, to: &str) -> String {
    assert!(CORRIDOR.contains(from), "{from}");
    let text = CORRIDOR.replacen(from, to, 1);
    match task::parse("bad.toml", &text) {
        Ok(_) => panic!("accepted with {to:?}"),
        Err(e) => {
            assert!(e.to_string().starts_with("task bad.toml: "), "{e}");
            assert_eq!(e.exit_code(), 2);
            e.to_string()
        }
    }
}

#[test]
fn every_malformed_file_is_refused_with_its_place() {
    task::parse("good.toml", CORRIDOR).unwrap();
    let too_many = format!(
        "actions = [{}]",
        (0..=MAX_ACTIONS)
            .map(|a| format!("\"a{a}\""))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let cases: Vec<(&str, String, Vec<String>)> = vec![
        // The reader's errors name the line.
        (
            "starts = [0, 1]",
            "starts = [0, 1".into(),
            vec!["line 8".into(), "fix the file".into()],
        ),
        (
            "states = 3",
            "states = 3\ncolour = 1".into(),
            vec!["line 6".into(), "unknown field `colour`".into()],
        ),
        (
            "states = 3",
            "states = \"three\"".into(),
            vec!["line 5".into()],
        ),
        (
            "name = \"corridor\"\n",
            String::new(),
            vec!["missing field `name`".into()],
        ),
        (
            "tics-task = 1",
            "tics-task = 2".into(),
            vec!["tics-task = 1".into()],
        ),
        // The checks name the state and the action.
        (
            "[1, 2],   # east",
            "[1, 3],   # east".into(),
            vec![
                "`next` of state 2 (\"east\"), action 1 (Right): 3 is not a state".into(),
                "0 to 2".into(),
            ],
        ),
        (
            "[0, 2],   # middle",
            "[0, 2, 1],".into(),
            vec![
                "`next` of state 1 (\"middle\") has 3 entries".into(),
                "2 actions".into(),
            ],
        ),
        (
            "  [1, 2],   # east: Right leaves through the door\n",
            String::new(),
            vec!["`next` has 2 entries but the task has 3 states".into()],
        ),
        (
            "[-0.1, 1.0]]",
            "[-0.1, nan]]".into(),
            vec!["`reward` of state 2 (\"east\"), action 1 (Right) is NaN".into()],
        ),
        (
            "[\"cc\", \"cc\", \"cs\"]",
            "[\"cc\", \"cx\", \"cs\"]".into(),
            vec!["`outcome` of state 1 (\"middle\"), action 1 (Right): 'x' is no outcome".into()],
        ),
        (
            "[\"cc\", \"cc\", \"cs\"]",
            "[\"cc\", \"cc\", \"cc\"]".into(),
            vec!["no state-action pair ends in success".into()],
        ),
        (
            "[\"cc\", \"cc\", \"cs\"]",
            "[\"cc\", \"cg\", \"cs\"]".into(),
            vec!["mixes `s` and `g`".into()],
        ),
        (
            "starts = [0, 1]",
            "starts = [0, 5]".into(),
            vec!["`starts` entry 1: 5 is not a state".into()],
        ),
        (
            "starts = [0, 1]",
            "starts = [1, 1]".into(),
            vec!["`starts` lists 1 twice".into()],
        ),
        (
            "starts = [0, 1]",
            "starts = []".into(),
            vec!["`starts` is empty".into()],
        ),
        // A start from which success cannot be reached: west's Right now loops.
        (
            "[0, 1],   # west",
            "[0, 0],   # west".into(),
            vec!["start state 0 (\"west\") cannot reach success".into()],
        ),
        (
            "actions = [\"Left\", \"Right\"]",
            too_many,
            vec![format!("this tics takes 2 to {MAX_ACTIONS}")],
        ),
        (
            "actions = [\"Left\", \"Right\"]",
            "actions = [\"Left\", \"Left\"]".into(),
            vec!["action 1 is named \"Left\"".into()],
        ),
        (
            "{ name = \"within-6\", horizon = 6 }",
            "{ name = \"within-6\", horizon = 6, slack = 1 }".into(),
            vec!["criterion `within-6` needs exactly one of `horizon = H`".into()],
        ),
        (
            "{ name = \"within-6\", horizon = 6 }",
            "{ name = \"optimal\", horizon = 6 }".into(),
            vec!["criterion 1 is named \"optimal\"".into()],
        ),
        (
            "criteria = [{ name = \"optimal\", slack = 0 }, { name = \"within-6\", horizon = 6 }]",
            "criteria = []".into(),
            vec!["`criteria` is empty".into()],
        ),
        (
            "state-names = [\"west\", \"middle\", \"east\"]",
            "state-names = [\"west\"]".into(),
            vec!["`state-names` has 1 entries but the task has 3 states".into()],
        ),
        (
            "states = 3",
            "states = 3\nlearner-state = [0, 0, 1]".into(),
            vec!["`learner-state` and `learner-states` go together".into()],
        ),
        (
            "states = 3",
            "states = 3\nlearner-state = [0, 0, 2]\nlearner-states = 2".into(),
            vec!["`learner-state` of state 2 (\"east\"): 2 is not a learner state".into()],
        ),
        (
            "states = 3",
            "states = 3\nteacher = [[1], [1, 1], [1]]".into(),
            vec!["`teacher` of state 1 (\"middle\"): 1 is not an action or is listed twice".into()],
        ),
        (
            "states = 3",
            "states = 3\nteacher = [[1], [1], []]".into(),
            vec!["`teacher` of state 2 (\"east\") is empty".into()],
        ),
        // The teacher only goes left in the middle: west cannot reach success along it.
        (
            "states = 3",
            "states = 3\nteacher = [[1], [0], [1]]".into(),
            vec![
                "start state 0 (\"west\") cannot reach success along the actions `teacher` lists"
                    .into(),
            ],
        ),
        (
            "states = 3",
            "states = 3\npresentations = 0".into(),
            vec!["`presentations = 0` presents nothing".into()],
        ),
        (
            "states = 3",
            "states = 3\nundesired = [4]".into(),
            vec!["`undesired` entry 0: 4 is not a state".into()],
        ),
        (
            "states = 3",
            "states = 3\nstream-source = \"\"".into(),
            vec!["`stream-source` is empty".into()],
        ),
    ];
    for (from, to, wanted) in &cases {
        let message = refused(from, to);
        for w in wanted {
            assert!(
                message.contains(w.as_str()),
                "{to:?}: {message}\nwanted: {w}"
            );
        }
    }
    eprintln!("{} malformed files refused", cases.len());
}

#[test]
fn the_configuration_is_checked_against_the_task() {
    let corridor = task::parse("c.toml", CORRIDOR).unwrap();
    let on = |f: &dyn Fn(&mut Config)| {
        let mut c = Config {
            domain: DomainKind::Task,
            map: Some("c.toml".into()),
            ..Config::default()
        };
        f(&mut c);
        c.validate().and_then(|()| c.check_task(&corridor))
    };
    assert!(on(&|_| {}).is_ok());
    let message = |f: &dyn Fn(&mut Config)| on(f).unwrap_err().to_string();
    let m = message(&|c| c.signals_per_action = 128);
    assert!(
        m.contains("signals-per-action") && m.contains("give at most 127"),
        "{m}"
    );
    let m = message(&|c| c.horizon = Some(5));
    assert!(
        m.contains("horizon") && m.contains("sets its own criteria"),
        "{m}"
    );
    let m = message(&|c| c.convergence = tics::config::ConvergenceRule::TrailingMean);
    assert!(m.contains("threshold per start"), "{m}");
    let m = message(&|c| c.map = None);
    assert!(m.contains("--task FILE"), "{m}");
    let presented = task::parse(
        "p.toml",
        &CORRIDOR.replace("states = 3", "states = 3\npresentations = 4"),
    )
    .unwrap();
    let c = Config {
        domain: DomainKind::Task,
        map: Some("p.toml".into()),
        ..Config::default()
    };
    let m = c.check_task(&presented).unwrap_err().to_string();
    assert!(m.contains("a session has 8 episodes, not 1000"), "{m}");
    let c = Config {
        episodes: 8,
        stable_episodes: 2,
        ..c
    };
    assert!(c.check_task(&presented).is_ok());
}

#[test]
fn a_task_is_its_values_not_its_bytes() {
    let plain = task::parse("a.toml", CORRIDOR).unwrap();
    // Comments, spacing, key order and the spelling of a number change nothing.
    let respelled = CORRIDOR
        .replace("# west", "")
        .replace("[-0.1, 1.0]]", "[-1e-1, 1]]")
        .replace("states = 3\n", "")
        .replace(
            "tics-task = 1\n",
            "tics-task = 1\nstates = 3 # three cells\n",
        );
    let same = task::parse("elsewhere/b.toml", &respelled).unwrap();
    assert_eq!(same.identity, plain.identity);
    assert_eq!(same.fingerprint(), plain.fingerprint());
    assert!(plain.identity.as_deref().unwrap().starts_with("corridor@"));
    // Any value changes it, and the stream with it.
    for (from, to) in [
        ("[-0.1, 1.0]]", "[-0.1, 2.0]]"),
        ("\"middle\"", "\"centre\""),
        ("starts = [0, 1]", "starts = [1, 0]"),
        ("slack = 0", "slack = 1"),
    ] {
        let other = task::parse("c.toml", &CORRIDOR.replace(from, to)).unwrap();
        assert_ne!(other.identity, plain.identity, "{to}");
        assert_ne!(other.fingerprint(), plain.fingerprint(), "{to}");
    }
    // A shared `stream-source` shares the stream, never the identity.
    let seeded = |reward: &str| {
        let text = CORRIDOR
            .replace("states = 3", "states = 3\nstream-source = \"mine/v1\"")
            .replace("[-0.1, 1.0]]", reward);
        task::parse("s.toml", &text).unwrap()
    };
    let (a, b) = (seeded("[-0.1, 1.0]]"), seeded("[-0.1, 2.0]]"));
    assert_eq!((a.fingerprint(), b.fingerprint()), ("mine/v1", "mine/v1"));
    assert_ne!(a.identity, b.identity);
}

#[test]
fn a_sweep_records_the_task_by_its_identity_wherever_the_file_lies() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    std::fs::create_dir_all(root.join("tasks")).unwrap();
    std::fs::create_dir_all(root.join("moved/deeper")).unwrap();
    std::fs::write(root.join("tasks/corridor.toml"), CORRIDOR).unwrap();
    std::fs::write(root.join("moved/deeper/c.toml"), CORRIDOR).unwrap();
    let text = |path: &str| {
        format!(
            "name = \"t\"\nseed = 1\n[defaults]\nepisodes = 50\nstable-episodes = 5\n[[experiment]]\nname = \"e\"\ndomain = \"task\"\ntask = \"{path}\"\nmodel = [\"FB\", \"FB+PU\"]\n"
        )
    };
    let a = sweep::parse("a.toml", &text("tasks/corridor.toml"), root).unwrap();
    let b = sweep::parse("b.toml", &text("moved/deeper/c.toml"), root).unwrap();
    let identity = task::parse("c", CORRIDOR).unwrap().identity;
    assert_eq!(a.points[0].map, identity);
    assert_eq!(a.points[1].recorded_config(), b.points[1].recorded_config());
    assert_eq!(
        a.points[0].config.map.as_deref(),
        Some(root.join("tasks/corridor.toml").as_path())
    );
    // The file spelt with the other key, or a task that does not fit the configuration, is
    // refused at its line.
    let refused = |text: &str| match sweep::parse("s.toml", text, root) {
        Err(tics::Error::Sweep { line, message, .. }) => (line, message),
        other => panic!("{other:?}"),
    };
    let (line, m) = refused(&text("tasks/corridor.toml").replace("task =", "map ="));
    assert_eq!(line, Some(9));
    assert!(m.contains("takes its file as `task = \"FILE\"`"), "{m}");
    let (line, m) =
        refused(&text("tasks/corridor.toml").replace("domain = \"task\"", "domain = \"maze\""));
    assert_eq!(line, Some(9));
    assert!(m.contains("goes with `domain = \"task\"`"), "{m}");
    let (line, m) = refused(&text("tasks/corridor.toml").replace(
        "model = [\"FB\", \"FB+PU\"]",
        "model = \"FB+PU\"\nsignals-per-action = [1, 200]",
    ));
    assert_eq!(line, Some(11));
    assert!(m.contains("signals-per-action"), "{m}");
    std::fs::write(
        root.join("tasks/bad.toml"),
        CORRIDOR.replace("[0, 2],", "[0, 9],"),
    )
    .unwrap();
    let (line, m) = refused(&text("tasks/bad.toml"));
    assert_eq!(line, Some(9));
    assert!(m.contains("task ") && m.contains("9 is not a state"), "{m}");
}

#[test]
fn the_command_line_refuses_a_file_under_the_other_flag_and_a_bad_file_with_status_2() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.toml"), CORRIDOR).unwrap();
    std::fs::write(
        dir.path().join("bad.toml"),
        CORRIDOR.replace("\"cs\"", "\"cz\""),
    )
    .unwrap();
    let status = |args: &[&str]| {
        let out = tics(dir.path(), args);
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, m) = status(&["run", "--domain", "maze", "--task", "c.toml"]);
    assert_eq!(code, Some(2));
    assert!(m.contains("--task names a task file"), "{m}");
    let (code, m) = status(&["run", "--domain", "task", "--map", "c.toml"]);
    assert_eq!(code, Some(2));
    assert!(m.contains("not --map"), "{m}");
    let (code, m) = status(&["run", "--domain", "task", "--task", "bad.toml"]);
    assert_eq!(code, Some(2));
    assert!(
        m.contains("task bad.toml") && m.contains("'z' is no outcome"),
        "{m}"
    );
    let (code, m) = status(&["run", "--domain", "task", "--task", "missing.toml"]);
    assert_eq!(code, Some(2));
    assert!(m.contains("cannot read missing.toml"), "{m}");
    // `export --out` writes only over a regular file, and says so before building anything.
    std::fs::create_dir(dir.path().join("out")).unwrap();
    let (code, m) = status(&["task", "export", "sorting", "--out", "out"]);
    assert_eq!(code, Some(2));
    assert!(m.contains("--out"), "{m}");
    assert!(dir.path().join("out").read_dir().unwrap().next().is_none());
    let (code, _) = status(&[
        "run",
        "--domain",
        "task",
        "--task",
        "c.toml",
        "--sessions",
        "20",
        "--episodes",
        "100",
        "--stable-episodes",
        "5",
    ]);
    assert_eq!(code, Some(0));
}

/// A per-start criterion (`slack`) holds each episode to its own start's fewest steps.
#[test]
fn a_slack_criterion_measures_each_episode_against_its_start() {
    let corridor = task::parse("c.toml", CORRIDOR).unwrap();
    assert_eq!(corridor.distance, [3, 2, 1]);
    let config = Config {
        domain: DomainKind::Task,
        map: Some("c.toml".into()),
        stable_episodes: 1,
        ..Config::default()
    };
    let measure = Measure::new(&config, &corridor);
    let converged = |start: u32, steps: u32| {
        let mut recorder = SessionRecorder::new(&measure);
        recorder.begin_episode(start);
        let record = EpisodeRecord {
            steps,
            outcome: Outcome::Success,
            feedback: 0,
            instructions: 0,
            return_: None,
        };
        recorder.push(&record, &measure);
        let result = recorder.finish(0, false, Default::default());
        (
            result.convergence[0].is_some(),
            result.convergence[1].is_some(),
        )
    };
    // `optimal` (slack 0): 3 steps from the west, 2 from the middle; `within-6`: 6 from both.
    assert_eq!(converged(0, 3), (true, true));
    assert_eq!(converged(1, 3), (false, true));
    assert_eq!(converged(1, 2), (true, true));
    assert_eq!(converged(0, 7), (false, false));
    // In sessions: the stricter per-start criterion converges later, never earlier.
    let config = Config {
        episodes: 200,
        sessions: 64,
        stable_episodes: 10,
        model: "RL".parse().unwrap(),
        ..config
    };
    let experiment = run(&config, &corridor, false);
    let mut later = 0;
    for s in &experiment.sessions {
        let (optimal, within) = (s.convergence[0], s.convergence[1]);
        if let Some(optimal) = optimal {
            let within = within.expect("an optimal run is within 6 steps");
            assert!(within.episode <= optimal.episode);
            later += usize::from(within.episode < optimal.episode);
        }
    }
    let converged = experiment
        .sessions
        .iter()
        .filter(|s| s.convergence[0].is_some())
        .count();
    assert!(
        converged > 0 && later > 0,
        "{converged} converged, {later} later"
    );
}

/// A task of 10^5 states × `MAX_ACTIONS` actions — a line of cells, action `k` moving `k − 1`
/// cells on (action 0 one back), success on reaching the last — loads, its size is in the
/// memory estimate, and a short run of it finishes from the command line.
#[test]
fn a_task_of_a_hundred_thousand_states_loads_and_runs() {
    const N: usize = 100_000;
    let a = MAX_ACTIONS;
    let mut text = String::with_capacity(N * a * 12);
    text.push_str("tics-task = 1\nname = \"line\"\n");
    let names: Vec<String> = (0..a).map(|i| format!("\"step{i}\"")).collect();
    text.push_str(&format!("actions = [{}]\nstates = {N}\n", names.join(", ")));
    text.push_str("starts = [0, 1, 2, 3, 99000, 99990]\n");
    text.push_str(
        "criteria = [{ name = \"slack10\", slack = 10 }, { name = \"h200\", horizon = 200 }]\n",
    );
    let row = |f: &dyn Fn(usize, usize) -> String, s: usize| {
        (0..a).map(|k| f(s, k)).collect::<Vec<_>>().join(", ")
    };
    // Action k moves k − 1 cells on (action 0 one back), clamped at the last state.
    let to = |s: usize, k: usize| (s + k).saturating_sub(1).min(N - 1);
    text.push_str("next = [\n");
    for s in 0..N {
        text.push_str(&format!("  [{}],\n", row(&|s, k| to(s, k).to_string(), s)));
    }
    text.push_str("]\nreward = [\n");
    for s in 0..N {
        text.push_str(&format!(
            "  [{}],\n",
            row(
                &|s, k| if to(s, k) == N - 1 && s != N - 1 {
                    "1.0".into()
                } else {
                    "-0.01".into()
                },
                s
            )
        ));
    }
    text.push_str("]\noutcome = [\n");
    for s in 0..N {
        let letters: String = (0..a)
            .map(|k| {
                if to(s, k) == N - 1 && s != N - 1 {
                    's'
                } else {
                    'c'
                }
            })
            .collect();
        text.push_str(&format!("  \"{letters}\",\n"));
    }
    text.push_str("]\n");

    let started = Instant::now();
    let line = task::parse("line.toml", &text).unwrap();
    let seconds = started.elapsed().as_secs_f64();
    eprintln!(
        "a task of {N} states × {a} actions, {:.1} MB of TOML, loaded in {seconds:.2} s",
        text.len() as f64 / 1e6
    );
    assert_eq!((line.n_states, line.n_actions), (N, a));
    // The largest step, the last action's, is a − 2 cells: from state 0 the last state is
    // ⌈(N − 1)/(a − 2)⌉ steps away.
    assert_eq!(line.distance[0] as usize, (N - 1).div_ceil(a - 2));
    // The teacher's first step is on a shortest path, and the longest step is one of them.
    let first = line.next[line.teacher[0] as usize] as usize;
    assert_eq!(line.distance[first] + 1, line.distance[0]);
    assert_eq!(line.optimal[0] >> (a - 1) & 1, 1);

    let config = Config {
        domain: DomainKind::Task,
        map: Some("line.toml".into()),
        sessions: 16,
        episodes: 4,
        max_steps: 300,
        stable_episodes: 1,
        ..Config::default()
    };
    let pairs = (N * a) as u64;
    let estimate = memory::estimate(&[Job::new(&config, &line)], EngineKind::Batch, 2);
    // The task's own tables (next, reward, outcome, the plan's successors) and every lane's
    // preference table (16 lanes × 2 workers × pairs × 4 bytes) are in the estimate.
    assert!(
        estimate.tables >= pairs * (4 + 4 + 1 + 8) + 2 * 16 * pairs * 4,
        "{estimate:?}"
    );

    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("line.toml"), &text).unwrap();
    let out = tics(
        dir.path(),
        &[
            "run",
            "--domain",
            "task",
            "--task",
            "line.toml",
            "--sessions",
            "16",
            "--episodes",
            "4",
            "--max-steps",
            "300",
            "--stable-episodes",
            "1",
            "--threads",
            "2",
            "--json",
        ],
    );
    succeeded(&out);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["criteria"][0]["sessions"], 16);
    assert!(json["session_steps"].as_u64().unwrap() > 0);
}

/// A results directory knows a task by its values: a moved file is the same task, so nothing
/// reruns; a changed value is another task, whose results are recomputed.
#[test]
fn a_moved_task_file_keeps_its_results_and_a_changed_one_is_recomputed() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    std::fs::create_dir_all(root.join("tasks")).unwrap();
    std::fs::create_dir_all(root.join("elsewhere")).unwrap();
    std::fs::write(root.join("tasks/c.toml"), CORRIDOR).unwrap();
    let sweep = |path: &str| {
        let text = format!(
            "name = \"t\"\nseed = 1\n[defaults]\nsessions = 20\nepisodes = 50\nstable-episodes = 5\n[[experiment]]\nname = \"e\"\ndomain = \"task\"\ntask = \"{path}\"\nmodel = [\"FB\", \"FB+PU\"]\n"
        );
        std::fs::write(root.join("sweep.toml"), text).unwrap();
        let out = tics(root, &["sweep", "sweep.toml", "--out", "R"]);
        succeeded(&out)
    };
    sweep("tasks/c.toml");
    std::fs::rename(root.join("tasks/c.toml"), root.join("elsewhere/moved.toml")).unwrap();
    let log = sweep("elsewhere/moved.toml");
    assert!(
        log.contains("2 of 2 configurations already done, 0 to run"),
        "{log}"
    );
    let changed = CORRIDOR.replace("[-0.1, 1.0]]", "[-0.1, 2.0]]");
    std::fs::write(root.join("elsewhere/moved.toml"), changed).unwrap();
    let log = sweep("elsewhere/moved.toml");
    assert!(
        log.contains("0 of 2 configurations already done, 2 to run"),
        "{log}"
    );
    assert!(
        log.contains("holds another configuration (`map` \"corridor@"),
        "{log}"
    );
}
