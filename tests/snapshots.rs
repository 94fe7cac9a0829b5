//! Snapshots of what the learner learned (SPEC §5.1): a replayed session is the batch engine's
//! session, episode for episode; what a snapshot holds is what the step does; bad values are
//! refused before anything runs; and `tics run` and `tics sweep` write the snapshots file with
//! the rows its schema promises.

mod common;

use std::path::Path;

use tics::config::{Config, DomainKind, LearnerKind};
use tics::engine::snapshot::{replay, table_sizes, SnapshotSpec};
use tics::engine::{run_job, EngineKind, Job, RunOptions};
use tics::shell::dataset;

fn config(domain: DomainKind, model: &str) -> Config {
    Config {
        domain,
        model: model.parse().unwrap(),
        sessions: 24,
        episodes: 80,
        max_steps: 200,
        stable_episodes: 5,
        seed: 11,
        ..Config::default()
    }
}

/// The configurations the replay is held to: every kind of Instruction Model and decision
/// rule, the weighted contingency, the opaque and asking teachers, several signals per action,
/// and q-robot.
fn scenarios() -> Vec<Config> {
    use tics::config::{Contingency, Decision, Protocol};
    let mut out = Vec::new();
    for model in [
        "RL", "FB", "FB+PU", "RL+PU", "RL+FB+PU", "RL+RU", "FB+RU", "RL+FB+RU",
    ] {
        for domain in [DomainKind::Sorting, DomainKind::Maze] {
            out.push(config(domain, model));
        }
    }
    out.push(Config {
        decision: Decision::ImOnly,
        ..config(DomainKind::Maze, "RL+PU")
    });
    out.push(Config {
        contingency: Contingency::Weighted,
        protocol: Protocol::Opaque,
        instruction_error: 0.3,
        ..config(DomainKind::Sorting, "FB+PU")
    });
    out.push(Config {
        protocol: Protocol::Ask,
        signals_per_action: 2,
        instruction_rate: 0.5,
        ..config(DomainKind::Maze, "RL+FB+PU")
    });
    out.push(Config {
        domain: DomainKind::RobotSorting,
        learner: LearnerKind::QRobot,
        model: "FB+RU".parse().unwrap(),
        sessions: 8,
        episodes: 12,
        stable_episodes: 6,
        ..Config::default()
    });
    out
}

/// SPEC §6 made use of: each replayed session's episodes — steps, outcome, return, feedback,
/// instructions — are the batch engine's recording of that session, bit for bit, and each
/// snapshot holds tables of the sizes the dataset counts.
#[test]
fn a_replayed_session_is_the_batch_engines_session_episode_for_episode() {
    for config in scenarios() {
        config.validate().unwrap();
        let domain = config.build_domain(None).unwrap();
        let episodes = config.normalized().episodes;
        let job = Job::new(&config, &domain).recording_episodes();
        let batch = run_job(job, &RunOptions::new(EngineKind::Batch)).unwrap();
        let spec = SnapshotSpec {
            episodes: vec![1, episodes / 2, episodes],
            sessions: 5,
        };
        spec.check(&config).unwrap();
        // Sessions 2..5 alone, as a part of a sweep replays them.
        let snapshots = replay(&config, &domain, &spec, 2..5);
        assert_eq!(snapshots.len(), 3);
        let sizes = table_sizes(&config, &domain);
        for s in &snapshots {
            let name = format!("{} {} session {}", domain.name, config.model, s.session);
            assert_eq!(s.episodes, batch.episodes[s.session as usize], "{name}");
            assert_eq!(s.im_steps.len(), episodes as usize, "{name}");
            assert!(s
                .im_steps
                .iter()
                .zip(&s.episodes.steps)
                .all(|(im, steps)| im <= steps));
            let episodes_at: Vec<u32> = s.tables.iter().map(|t| t.episode).collect();
            assert_eq!(episodes_at, [0, episodes / 2 - 1, episodes - 1], "{name}");
            for t in &s.tables {
                let got = [t.p.len(), t.v.len(), t.p_signal.len(), t.v_signal.len()];
                assert_eq!(got, sizes, "{name}");
            }
            // The tables grow from nothing: the first snapshot differs from the last.
            assert_ne!(s.tables[0].p, s.tables[2].p, "{name}");
            let mut signals = s.signal_action.clone();
            signals.sort_unstable();
            let per_action = if config.model.interprets() {
                config.signals_per_action as usize
            } else {
                1
            };
            let want: Vec<u8> = (0..domain.n_actions as u8)
                .flat_map(|a| std::iter::repeat_n(a, per_action))
                .collect();
            assert_eq!(signals, want, "{name}: each action has its signals");
        }
        let decided: u32 = snapshots.iter().flat_map(|s| &s.im_steps).sum();
        let arbitrates = config.model.interprets() && config.learner == LearnerKind::Tics;
        assert_eq!(decided > 0, arbitrates, "{} {}", domain.name, config.model);
    }
}

/// Under `im-only` the Instruction Model decides whenever the contingency model shows a
/// signal (SPEC §4.4). With every state instructable the transparent teacher instructs before
/// the decision wherever nothing is shown, so it decides every step; with none instructable,
/// never.
#[test]
fn under_im_only_the_instruction_model_decides_wherever_a_signal_is_shown() {
    for (rate, share) in [(1.0, 1.0), (0.0, 0.0)] {
        let config = Config {
            decision: tics::config::Decision::ImOnly,
            instruction_rate: rate,
            ..config(DomainKind::Sorting, "FB+PU")
        };
        let domain = config.build_domain(None).unwrap();
        let spec = SnapshotSpec {
            episodes: vec![80],
            sessions: 1,
        };
        let s = &replay(&config, &domain, &spec, 0..1)[0];
        assert!(
            (0..80).all(|k| s.im_share(k) == share),
            "p_i = {rate}: {:?}",
            s.im_steps
        );
    }
    // Under arbitration the first step of a session finds both models at 0, equally
    // unconfident, and the Task Model acts (the Instruction Model needs the larger κ); PU then
    // pools on a signal's row the updates of every state that shows it, so the Instruction
    // Model grows the more confident and decides more and more.
    let config = config(DomainKind::Sorting, "FB+PU");
    let domain = config.build_domain(None).unwrap();
    let spec = SnapshotSpec {
        episodes: vec![80],
        sessions: 4,
    };
    let snapshots = replay(&config, &domain, &spec, 0..4);
    assert!(snapshots
        .iter()
        .all(|s| s.im_steps[0] < s.episodes.steps[0]));
    let mean = |range: std::ops::Range<usize>| {
        let n = (range.len() * snapshots.len()) as f64;
        snapshots
            .iter()
            .flat_map(|s| range.clone().map(move |k| s.im_share(k)))
            .sum::<f64>()
            / n
    };
    let (early, late) = (mean(0..10), mean(70..80));
    assert!(0.0 < early && early < late, "{early} {late}");
}

#[test]
fn bad_snapshot_values_are_refused_with_the_key_and_the_fix() {
    let config = config(DomainKind::Maze, "FB+PU");
    let cases: [(&[u32], u32, &str, &str); 6] = [
        (&[0, 10], 4, "snapshot-episodes", "counted from 1"),
        (
            &[1, 81],
            4,
            "snapshot-episodes",
            "beyond the session's 80 episodes",
        ),
        (&[10, 1], 4, "snapshot-episodes", "increasing order"),
        (&[10, 10], 4, "snapshot-episodes", "list each episode once"),
        (&[], 4, "snapshot-episodes", "no episode"),
        (&[1], 25, "snapshot-sessions", "give 1 to 24"),
    ];
    for (episodes, sessions, key, fix) in cases {
        let spec = SnapshotSpec {
            episodes: episodes.to_vec(),
            sessions,
        };
        let message = spec.check(&config).unwrap_err().to_string();
        assert!(
            message.contains(key) && message.contains(fix),
            "{episodes:?} {sessions}: {message}"
        );
    }
    let zero = SnapshotSpec {
        episodes: vec![1],
        sessions: 0,
    };
    assert!(zero.check(&config).is_err());
}

/// The rows of one snapshots file, by column.
struct Rows {
    session: Vec<u32>,
    episode: Vec<Option<u32>>,
    table: Vec<String>,
    index: Vec<Option<u32>>,
    action: Vec<Option<u32>>,
    value: Vec<Option<f64>>,
}

fn read_rows(path: &Path) -> Rows {
    let mut rows = Rows {
        session: Vec::new(),
        episode: Vec::new(),
        table: Vec::new(),
        index: Vec::new(),
        action: Vec::new(),
        value: Vec::new(),
    };
    for batch in common::rows(path) {
        let column = |name: &str| batch.column_by_name(name).unwrap();
        let u32s = |name: &str| {
            let c = column(name);
            let values = c.u32s().unwrap();
            (0..c.len())
                .map(|i| c.is_valid(i).then(|| values[i]))
                .collect::<Vec<_>>()
        };
        rows.session
            .extend(u32s("session").into_iter().map(Option::unwrap));
        rows.episode.extend(u32s("episode"));
        rows.index.extend(u32s("index"));
        rows.action.extend(u32s("action"));
        rows.table
            .extend(column("table").strs().unwrap().iter().map(str::to_string));
        let v = column("value");
        let values = v.f64s().unwrap();
        rows.value
            .extend((0..v.len()).map(|i| v.is_valid(i).then(|| values[i])));
    }
    rows
}

/// `tics run --snapshot-episodes` writes the snapshots file beside the episodes file: the rows
/// the dataset counts, the replayed tables entry for entry, the teacher's actions and the
/// signals' meanings, the grid in the footer.
#[test]
fn tics_run_writes_the_snapshots_beside_the_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let args = [
        "run",
        "--domain",
        "maze",
        "--model",
        "FB+PU",
        "--sessions",
        "12",
        "--episodes",
        "40",
        "--stable-episodes",
        "5",
        "--seed",
        "3",
        "--snapshot-episodes",
        "1,10,40",
        "--snapshot-sessions",
        "3",
        "--snapshots-out",
        out.to_str().unwrap(),
        "--episodes-out",
        out.to_str().unwrap(),
    ];
    common::succeeded(&common::tics(dir.path(), &args));
    let path = out.join("snapshots/experiment=run/config-0000.parquet");
    let rows = read_rows(&path);
    let config = Config {
        domain: DomainKind::Maze,
        model: "FB+PU".parse().unwrap(),
        sessions: 12,
        episodes: 40,
        stable_episodes: 5,
        seed: 3,
        ..Config::default()
    };
    let domain = config.build_domain(None).unwrap();
    let spec = SnapshotSpec {
        episodes: vec![1, 10, 40],
        sessions: 3,
    };
    let want = dataset::snapshot_rows_per_session(&config, &domain, &spec) * 3;
    assert_eq!(rows.table.len() as u64, want);
    let snapshots = replay(&config, &domain, &spec, 0..3);
    let n = domain.n_actions;
    for (i, table) in rows.table.iter().enumerate() {
        let s = &snapshots[rows.session[i] as usize];
        let index = rows.index[i];
        match table.as_str() {
            "teacher" => {
                assert_eq!(rows.episode[i], None);
                let state = index.unwrap() as usize;
                assert_eq!(rows.action[i], Some(u32::from(domain.teacher[state])));
            }
            "meaning" => {
                let signal = index.unwrap() as usize;
                assert_eq!(rows.action[i], Some(u32::from(s.signal_action[signal])));
            }
            "im_share" => {
                let k = rows.episode[i].unwrap() as usize;
                assert_eq!(rows.value[i], Some(s.im_share(k)));
            }
            "preference" | "signal_preference" => {
                let k = rows.episode[i].unwrap();
                let t = s.tables.iter().find(|t| t.episode == k).unwrap();
                let table = if table == "preference" {
                    &t.p
                } else {
                    &t.p_signal
                };
                let entry = index.unwrap() as usize * n + rows.action[i].unwrap() as usize;
                assert_eq!(rows.value[i], Some(f64::from(table[entry])));
            }
            other => panic!("FB+PU has no table {other}"),
        }
    }
    let episodes: std::collections::BTreeSet<u32> =
        rows.episode.iter().flatten().copied().collect();
    assert_eq!(episodes.len(), 40, "im_share in every episode");
    // The footer: the spec, the action names, and the map's grid.
    let info = tics::shell::store::inspect(&path).unwrap();
    assert_eq!(
        info.get(dataset::SNAPSHOT_SPEC),
        "episodes=1,10,40;sessions=3"
    );
    assert_eq!(
        info.get(dataset::SNAPSHOT_ACTIONS),
        r#"["North","East","South","West"]"#
    );
    let grid: serde_json::Value = serde_json::from_str(info.get(dataset::SNAPSHOT_GRID)).unwrap();
    assert_eq!(
        (grid["rows"].as_u64(), grid["cols"].as_u64()),
        (Some(10), Some(10))
    );
    assert_eq!(grid["cells"].as_array().unwrap().len(), domain.n_states);
    // The first free cell of the standard map is row 1, column 1.
    assert_eq!(grid["cells"][0], serde_json::json!([1, 1]));
    assert!(out
        .join("episodes/experiment=run/config-0000.parquet")
        .exists());
}

#[test]
fn tics_run_refuses_bad_snapshot_values_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let base = [
        "run",
        "--episodes",
        "50",
        "--stable-episodes",
        "5",
        "--sessions",
        "10",
    ];
    let cases: [(&[&str], &str); 6] = [
        (
            &["--snapshot-episodes", "0,10", "--snapshots-out", out],
            "counted from 1",
        ),
        (
            &["--snapshot-episodes", "10,60", "--snapshots-out", out],
            "beyond the session's 50 episodes",
        ),
        (
            &["--snapshot-episodes", "10,5", "--snapshots-out", out],
            "increasing order",
        ),
        (
            &[
                "--snapshot-episodes",
                "5",
                "--snapshot-sessions",
                "11",
                "--snapshots-out",
                out,
            ],
            "snapshot-sessions",
        ),
        (&["--snapshot-episodes", "5"], "--snapshots-out"),
        (
            &["--snapshot-episodes", "five", "--snapshots-out", out],
            "five",
        ),
    ];
    for (extra, says) in cases {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        let output = common::tics(dir.path(), &args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{extra:?}: {stderr}");
        assert!(stderr.contains(says), "{extra:?}: {stderr}");
        assert!(!Path::new(out).exists(), "{extra:?} wrote {out}");
    }
}

/// A sweep's `snapshot-episodes` gives the experiment's configurations a snapshots file, a
/// value out of range is refused with its line before anything is written, and a resumed
/// sweep keeps the file it finds valid.
#[test]
fn a_sweep_writes_snapshots_for_the_experiments_that_ask() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = "name = \"s\"\nseed = 2\n[defaults]\nsessions = 6\nepisodes = 30\nstable-episodes = 5\n\
                 [[experiment]]\nname = \"pictured\"\nmodel = [\"FB+PU\", \"RL\"]\nsnapshot-episodes = [1, 30]\nsnapshot-sessions = 2\n\
                 [[experiment]]\nname = \"plain\"\nmodel = \"FB\"\n";
    std::fs::write(dir.path().join("s.toml"), sweep).unwrap();
    common::succeeded(&common::tics(
        dir.path(),
        &["sweep", "s.toml", "--out", "res"],
    ));
    let files = common::dataset_files(&dir.path().join("res"));
    let snapshots: Vec<_> = files
        .iter()
        .filter(|f| f.starts_with("snapshots"))
        .collect();
    assert_eq!(snapshots.len(), 2, "{files:?}");
    for (i, model) in ["FB+PU", "RL"].iter().enumerate() {
        let config = Config {
            model: model.parse().unwrap(),
            sessions: 6,
            episodes: 30,
            stable_episodes: 5,
            seed: 2,
            ..Config::default()
        };
        let domain = config.build_domain(None).unwrap();
        let spec = SnapshotSpec {
            episodes: vec![1, 30],
            sessions: 2,
        };
        let path = dir.path().join(format!(
            "res/snapshots/experiment=pictured/config-000{i}.parquet"
        ));
        let rows = read_rows(&path);
        assert_eq!(
            rows.table.len() as u64,
            2 * dataset::snapshot_rows_per_session(&config, &domain, &spec),
            "{model}"
        );
        // No grid for sorting.
        let info = tics::shell::store::inspect(&path).unwrap();
        assert_eq!(info.get(dataset::SNAPSHOT_GRID), "");
    }
    let before = std::fs::read(
        dir.path()
            .join("res/snapshots/experiment=pictured/config-0000.parquet"),
    )
    .unwrap();
    let again = common::succeeded(&common::tics(
        dir.path(),
        &["sweep", "s.toml", "--out", "res"],
    ));
    assert!(again.contains("3 of 3"), "{again}");
    let after = std::fs::read(
        dir.path()
            .join("res/snapshots/experiment=pictured/config-0000.parquet"),
    )
    .unwrap();
    assert_eq!(before, after);

    // Other episodes: each snapshots file is superseded (moved aside, not overwritten) and
    // written again; the sessions files stay.
    let file = |kind: &str| {
        dir.path().join(format!(
            "res/{kind}/experiment=pictured/config-0000.parquet"
        ))
    };
    let sessions = std::fs::read(file("sessions")).unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        sweep.replace("snapshot-episodes = [1, 30]", "snapshot-episodes = [2, 30]"),
    )
    .unwrap();
    let again = common::succeeded(&common::tics(
        dir.path(),
        &["sweep", "s.toml", "--out", "res"],
    ));
    assert!(
        again.contains("holds snapshots made with episodes=1,30;sessions=2"),
        "{again}"
    );
    let moved = common::files_where(&dir.path().join("res/superseded"), &|n| {
        n.ends_with(".parquet")
    });
    assert_eq!(moved.len(), 2, "{moved:?}");
    let rows = read_rows(&file("snapshots"));
    let at = |k| {
        rows.table
            .iter()
            .zip(&rows.episode)
            .any(|(t, e)| t == "preference" && *e == Some(k))
    };
    assert!(at(1) && at(29) && !at(0));
    assert_eq!(std::fs::read(file("sessions")).unwrap(), sessions);

    for (bad, says) in [
        (
            "snapshot-episodes = [1, 31]",
            "beyond the session's 30 episodes",
        ),
        ("snapshot-episodes = [0]", "counted from 1"),
        ("snapshot-episodes = 5", "takes a list of episode numbers"),
        ("snapshot-sessions = 2", "no `snapshot-episodes`"),
        (
            "snapshot-episodes = [5]\nsnapshot-sessions = 7",
            "give 1 to 6",
        ),
    ] {
        let text = format!("name = \"t\"\nseed = 2\n[defaults]\nsessions = 6\nepisodes = 30\nstable-episodes = 5\n[[experiment]]\nname = \"e\"\n{bad}\n");
        std::fs::write(dir.path().join("t.toml"), text).unwrap();
        let output = common::tics(dir.path(), &["sweep", "t.toml", "--out", "t-res"]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{bad}: {stderr}");
        assert!(
            stderr.contains(says) && stderr.contains("line"),
            "{bad}: {stderr}"
        );
        assert!(!dir.path().join("t-res").exists());
    }
}
