//! Sweep files: grid expansion, validation messages, shards, the paper sweep.

use std::path::Path;

use tics::config::{Decision, DomainKind};
use tics::shell::sweep::{self, Shard, Sweep};

fn parse(text: &str) -> Result<Sweep, tics::Error> {
    sweep::parse("test.toml", text, Path::new(""))
}

/// The error's message, asserting it is a sweep error on `line`.
fn error_at(text: &str, line: Option<usize>) -> String {
    match parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(tics::Error::Sweep {
            line: l, message, ..
        }) => {
            assert_eq!(l, line, "{message}");
            message
        }
        Err(other) => panic!("not a sweep error: {other}"),
    }
}

const GRID: &str = r#"
name = "grid"
seed = 9
[defaults]
episodes = 40
model = ["FB", "FB+PU"]
stable-episodes = 5

[[experiment]]
name = "first"
domain = ["sorting", "maze"]
instruction-rate = [1, 0.5, 0]

[[experiment]]
name = "second"
model = "RL"
max-steps = [50, 60]
"#;

#[test]
fn lists_expand_as_a_product_with_the_last_key_fastest() {
    let sweep = parse(GRID).unwrap();
    assert_eq!((sweep.name.as_str(), sweep.seed), ("grid", 9));
    assert_eq!(sweep.experiments, ["first", "second"]);
    // first: model (from the defaults, written first) × domain × instruction-rate.
    assert_eq!(sweep.points.len(), 2 * 2 * 3 + 2);
    let first: Vec<(String, DomainKind, f64)> = sweep.points[..12]
        .iter()
        .map(|p| {
            (
                p.config.model.to_string(),
                p.config.domain,
                p.config.instruction_rate,
            )
        })
        .collect();
    assert_eq!(first[0], ("FB".into(), DomainKind::Sorting, 1.0));
    assert_eq!(first[1], ("FB".into(), DomainKind::Sorting, 0.5));
    assert_eq!(first[3], ("FB".into(), DomainKind::Maze, 1.0));
    assert_eq!(first[6], ("FB+PU".into(), DomainKind::Sorting, 1.0));
    assert_eq!(first[11], ("FB+PU".into(), DomainKind::Maze, 0.0));
    for (i, p) in sweep.points.iter().enumerate() {
        assert_eq!(p.config_index as usize, i);
        assert_eq!(p.id(), format!("config-{i:04}"));
        // Defaults apply, the seed is the sweep's, the rest is Config's default.
        assert_eq!(p.config.episodes, 40);
        assert_eq!(p.config.stable_episodes, 5);
        assert_eq!(p.config.seed, 9);
        assert_eq!(p.config.decision, Decision::Arbitrate);
    }
    // second: the experiment's `model` overrides the defaults' list.
    let second = &sweep.points[12..];
    assert!(second.iter().all(|p| p.experiment == "second"));
    assert_eq!(second[0].config.model.to_string(), "RL");
    assert_eq!(
        (second[0].config.max_steps, second[1].config.max_steps),
        (50, 60)
    );
    assert_eq!(
        sweep.points[1].swept,
        vec![
            ("model".to_string(), "FB".to_string()),
            ("domain".to_string(), "sorting".to_string()),
            ("instruction-rate".to_string(), "0.5".to_string()),
        ]
    );
}

#[test]
fn shards_cover_the_grid_exactly_once() {
    let sweep = parse(GRID).unwrap();
    for n in 1..=5u32 {
        let mut seen = vec![0; sweep.points.len()];
        for k in 1..=n {
            let shard: Shard = format!("{k}/{n}").parse().unwrap();
            for p in sweep.shard(shard) {
                seen[p.config_index as usize] += 1;
                assert_eq!(p.config_index % n, k - 1);
            }
        }
        assert!(seen.iter().all(|&c| c == 1), "N = {n}: {seen:?}");
    }
}

#[test]
fn unknown_keys_are_reported_with_their_line() {
    let m = error_at(
        "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"e\"\ninstruction_rate = 0.5\n",
        Some(5),
    );
    assert!(
        m.contains("instruction_rate") && m.contains("instruction-rate"),
        "{m}"
    );
    let m = error_at(
        "name = \"x\"\nseed = 1\n[defaults]\nepisodes = 3\nbogus = 1\n[[experiment]]\nname = \"e\"\n",
        Some(5),
    );
    assert!(m.contains("`bogus`") && m.contains("[defaults]"), "{m}");
    let m = error_at("name = \"x\"\nseed = 1\nepisodes = 3\n", Some(3));
    assert!(m.contains("[defaults]"), "{m}");
}

#[test]
fn bad_values_name_the_experiment_and_the_line() {
    let m = error_at(
        "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"e\"\nfeedback-error = [0.5, 1.5]\n",
        Some(5),
    );
    assert!(
        m.contains("experiment `e`") && m.contains("feedback-error"),
        "{m}"
    );
    let m = error_at(
        "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"e\"\nmodel = [\"FB\",\n  \"XX\"]\n",
        Some(6),
    );
    assert!(m.contains("experiment `e`") && m.contains("XX"), "{m}");
    let m = error_at(
        "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"e\"\nepisodes = \"many\"\n",
        Some(5),
    );
    assert!(m.contains("experiment `e`"), "{m}");
    // A combination: the value is fine alone but not with the default episodes.
    let m = error_at(
        "name = \"x\"\nseed = 1\n[defaults]\nepisodes = 10\n[[experiment]]\nname = \"e\"\nstable-episodes = 20\n",
        Some(7),
    );
    assert!(m.contains("stable-episodes"), "{m}");
}

#[test]
fn empty_lists_duplicates_and_missing_parts_are_refused() {
    let m = error_at(
        "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"e\"\nmodel = []\n",
        Some(5),
    );
    assert!(m.contains("empty list"), "{m}");
    let m = error_at(
        "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"e\"\n[[experiment]]\nname = \"e\"\n",
        Some(6),
    );
    assert!(m.contains("already used on line 4"), "{m}");
    assert!(error_at("seed = 1\n[[experiment]]\nname = \"e\"\n", None).contains("`name`"));
    assert!(error_at("name = \"x\"\n[[experiment]]\nname = \"e\"\n", None).contains("`seed`"));
    assert!(error_at("name = \"x\"\nseed = 1\n", None).contains("no experiments"));
    let m = error_at(
        "name = \"x\"\nseed = 1\n[[experiment]]\ndomain = \"maze\"\n",
        Some(3),
    );
    assert!(m.contains("no `name`"), "{m}");
    let m = error_at(
        "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"a/b\"\n",
        Some(4),
    );
    assert!(m.contains("directory"), "{m}");
    let m = error_at(
        "name = \"x\"\nseed = 1\n[defaults]\nseed = 2\n[[experiment]]\nname = \"e\"\n",
        Some(4),
    );
    assert!(m.contains("seed is the sweep's"), "{m}");
    let m = error_at(
        "name = \"x\"\nseed = -1\n[[experiment]]\nname = \"e\"\n",
        Some(2),
    );
    assert!(m.contains("seed"), "{m}");
    let m = error_at("name = \"x\"\nseed = 1\n[[experiment]\n", Some(3));
    assert!(m.contains("TOML"), "{m}");
}

#[test]
fn bad_map_files_are_refused_with_the_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("nogoal.map"), "####\n#..#\n####\n").unwrap();
    std::fs::write(dir.path().join("ok.map"), "####\n#.G#\n####\n").unwrap();
    let text = "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"maps\"\ndomain = \"maze\"\nmap = [\"ok.map\",\n  \"nogoal.map\"]\n";
    let file = dir.path().join("s.toml");
    std::fs::write(&file, text).unwrap();
    match Sweep::load(&file) {
        Err(tics::Error::Sweep { line, message, .. }) => {
            assert_eq!(line, Some(7), "{message}");
            assert!(
                message.contains("experiment `maps`") && message.contains("goal"),
                "{message}"
            );
        }
        other => panic!("{other:?}"),
    }
    let missing = "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"maps\"\ndomain = \"maze\"\nmap = \"absent.map\"\n";
    std::fs::write(&file, missing).unwrap();
    assert!(matches!(
        Sweep::load(&file),
        Err(tics::Error::Sweep { line: Some(6), .. })
    ));
    // Relative paths are the sweep file's, so this one is found wherever the test runs.
    let fine = "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"maps\"\ndomain = \"maze\"\nmap = \"ok.map\"\n";
    std::fs::write(&file, fine).unwrap();
    let sweep = Sweep::load(&file).unwrap();
    assert_eq!(
        sweep.points[0].config.map.as_deref(),
        Some(dir.path().join("ok.map").as_path())
    );
}

#[test]
fn the_built_in_paper_sweep_is_the_file_and_has_every_experiment() {
    let on_disk =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/paper.toml")).unwrap();
    assert_eq!(sweep::PAPER, on_disk);
    let built_in = Sweep::paper().unwrap();
    let file = sweep::parse("paper.toml", &on_disk, Path::new("")).unwrap();
    assert_eq!(built_in.points, file.points);
    // The paper sweep's list: (experiment, values of the swept parameter, domains, models).
    let expected: [(&str, usize, usize, usize); 7] = [
        ("im-only-ideal", 1, 2, 6),
        ("full-ideal", 1, 2, 6),
        ("sparse-instructions", 7, 3, 3),
        ("erroneous-instructions", 7, 2, 3),
        ("sparse-feedback", 7, 2, 4),
        ("erroneous-feedback", 4, 2, 4),
        ("interaction-load", 1, 2, 2),
    ];
    assert_eq!(built_in.experiments, expected.map(|e| e.0));
    for (name, values, domains, models) in expected {
        let n = built_in
            .points
            .iter()
            .filter(|p| p.experiment == name)
            .count();
        assert_eq!(n, values * domains * models, "{name}");
    }
    let total: usize = expected.iter().map(|(_, v, d, m)| v * d * m).sum();
    assert_eq!(built_in.points.len(), total);
    for p in &built_in.points {
        assert_eq!((p.config.sessions, p.config.episodes), (1000, 1000));
        assert_eq!((p.config.max_steps, p.config.stable_episodes), (1000, 100));
        let im_only = p.experiment == "im-only-ideal";
        assert_eq!(p.config.decision == Decision::ImOnly, im_only);
    }
    let quick = Sweep::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sweeps/quick.toml"
    )))
    .unwrap();
    assert_eq!(quick.points.len(), total);
    for (q, p) in quick.points.iter().zip(&built_in.points) {
        assert_eq!(q.experiment, p.experiment);
        assert_eq!(
            (
                q.config.sessions,
                q.config.episodes,
                q.config.stable_episodes
            ),
            (100, 300, 100)
        );
        let same_shape = tics::config::Config {
            sessions: p.config.sessions,
            episodes: p.config.episodes,
            ..q.config.clone()
        };
        assert_eq!(same_shape, p.config);
    }
}

#[test]
fn record_episodes_is_an_experiment_key_outside_the_configuration() {
    let text = r#"
name = "rec"
seed = 3
[defaults]
record-episodes = true
episodes = 10
stable-episodes = 5
[[experiment]]
name = "inherits"
model = ["FB", "FB+PU"]
[[experiment]]
name = "declines"
record-episodes = false
model = "FB+PU"
"#;
    let sweep = parse(text).unwrap();
    let recorded: Vec<bool> = sweep.points.iter().map(|p| p.record_episodes).collect();
    assert_eq!(recorded, [true, true, false]);
    // Not a parameter: the configuration, and so its random stream, are those of a sweep
    // without the key.
    assert_eq!(sweep.points[1].config, sweep.points[2].config);
    assert!(sweep.points[0]
        .swept
        .iter()
        .all(|(k, _)| k != "record-episodes"));
    let without = parse(&text.replace("record-episodes = true\n", "")).unwrap();
    assert!(!without.points[0].record_episodes);
    assert_eq!(without.points[0].config, sweep.points[0].config);
}

#[test]
fn bad_record_episodes_values_are_refused_with_their_line() {
    let block = |value: &str| {
        format!("name = \"x\"\nseed = 1\n[[experiment]]\nname = \"e\"\nrecord-episodes = {value}\n")
    };
    for value in ["\"yes\"", "1", "[true, false]", "[true]"] {
        let message = error_at(&block(value), Some(5));
        assert!(
            message.contains("`record-episodes` in an [[experiment]] takes `true` or `false`"),
            "{value}: {message}"
        );
    }
    let message = error_at(
        "name = \"x\"\nseed = 1\n[defaults]\nrecord-episodes = \"on\"\n[[experiment]]\nname = \"e\"\n",
        Some(4),
    );
    assert!(
        message.contains("in [defaults] takes `true` or `false`"),
        "{message}"
    );
    let message = error_at(
        "name = \"x\"\nseed = 1\nrecord-episodes = true\n[[experiment]]\nname = \"e\"\n",
        Some(3),
    );
    assert!(
        message.contains("put it under `[defaults]` or in an `[[experiment]]`"),
        "{message}"
    );
    let message = error_at(
        "name = \"x\"\nseed = 1\n[[experiment]]\nname = \"e\"\nrecord_episodes = true\n",
        Some(5),
    );
    assert!(
        message.contains("unknown key `record_episodes`"),
        "{message}"
    );
}

/// `tics run --episodes-out` records its configuration as a sweep file: read back, it is the
/// same configuration, whatever its values.
#[test]
fn a_run_recorded_as_a_sweep_reads_back_as_its_configuration() {
    use tics::config::Config;
    let configs = [
        Config::default(),
        Config {
            domain: DomainKind::Maze,
            model: "RL+FB+RU".parse().unwrap(),
            decision: Decision::ImOnly,
            instruction_rate: 0.3,
            feedback_error: 0.1,
            epsilon_decay: 1e-7,
            gamma: 0.95,
            sessions: 17,
            max_steps: 333,
            seed: u64::MAX,
            ..Config::default()
        },
    ];
    for config in configs {
        let sweep = Sweep::of_run(&config).unwrap();
        assert_eq!((sweep.name.as_str(), sweep.seed), ("run", config.seed));
        assert_eq!(sweep.points.len(), 1);
        assert_eq!(sweep.points[0].config, config, "{}", sweep.text);
        assert_eq!(sweep.points[0].experiment, "run");
        assert!(sweep.points[0].record_episodes);
    }
}

/// Every sweep file the repository ships loads — its maps and task files found and checked —
/// so that a file a README tells users to run cannot rot unnoticed.
#[test]
fn every_shipped_sweep_file_loads() {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps"));
    let mut loaded = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let sweep = Sweep::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!sweep.points.is_empty(), "{}", path.display());
            loaded.push(path.file_name().unwrap().to_string_lossy().into_owned());
        }
    }
    loaded.sort();
    assert!(loaded.contains(&"gymnasium.toml".to_string()), "{loaded:?}");
    assert!(loaded.len() >= 10, "{loaded:?}");
}
