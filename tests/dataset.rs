//! The Parquet dataset of `tics sweep` and the report read from it.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;

use tics::shell::table::{Column, DataType, Reader, Table};

use tics::engine::{self, EngineKind, RunOptions};
use tics::shell::dataset;
use tics::shell::report::{self, Format};
use tics::shell::store::{self, ResultsDir};
use tics::shell::sweep::{self, Sweep};

/// Tiny, so that the whole file runs in well under a second; experiments are not in name
/// order, to check the CSV's sort.
const TINY: &str = r#"
name = "tiny"
seed = 5
[defaults]
sessions = 5
episodes = 20
stable-episodes = 5
[[experiment]]
name = "zeta"
domain = ["sorting", "maze"]
model = ["FB+PU", "RL"]
[[experiment]]
name = "alpha"
feedback-rate = [1, 0.3]
model = ["FB", "RL+FB+PU"]
"#;

fn tics(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tics"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

/// A file's row groups and its `tics.*` footer keys.
fn read(path: &Path) -> (Vec<Table>, BTreeMap<String, String>) {
    let reader = Reader::open(File::open(path).unwrap()).unwrap();
    let metadata = reader
        .key_value_metadata()
        .iter()
        .filter(|kv| kv.key.starts_with("tics."))
        .map(|kv| (kv.key.clone(), kv.value.clone().unwrap_or_default()))
        .collect();
    let batches = (0..reader.num_row_groups())
        .map(|i| reader.read_row_group(i).unwrap())
        .collect();
    (batches, metadata)
}

/// Row `i` of `column`, `None` where it is null.
fn cell<T: Copy>(column: &Column, values: &[T], i: usize) -> Option<T> {
    column.is_valid(i).then(|| values[i])
}

/// Every Parquet file under `root`, by path relative to it.
fn parquet_files(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "parquet") {
                out.push(path.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

fn hidden_files(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.file_name().unwrap().to_string_lossy().starts_with('.') {
                out.push(path);
            }
        }
    }
    out
}

/// Asserts that two results directories hold the same data, with the same provenance but
/// for the wall time.
fn assert_same_results(a: &Path, b: &Path) {
    let files = parquet_files(a);
    assert_eq!(files, parquet_files(b));
    assert!(!files.is_empty());
    for f in &files {
        let (batches_a, mut meta_a) = read(&a.join(f));
        let (batches_b, mut meta_b) = read(&b.join(f));
        assert_eq!(batches_a, batches_b, "{}", f.display());
        assert!(meta_a.remove("tics.wall_seconds").is_some());
        assert!(meta_b.remove("tics.wall_seconds").is_some());
        assert_eq!(meta_a, meta_b, "{}", f.display());
    }
}

#[test]
fn schemas_are_pinned() {
    use DataType::*;
    let config: Vec<(&str, DataType, bool)> = vec![
        ("config_index", UInt32, false),
        ("domain", Utf8, false),
        ("map", Utf8, true),
        ("model", Utf8, false),
        // Null where the model ignores the parameter (SPEC §6).
        ("decision", Utf8, true),
        ("protocol", Utf8, true),
        ("signal_choice", Utf8, true),
        ("teacher_policy", Utf8, true),
        ("contingency", Utf8, true),
        ("feedback_update", Utf8, true),
        ("representation", Utf8, true),
        ("learner", Utf8, false),
        ("ties", Utf8, true),
        ("instruction_rate", Float64, true),
        ("instruction_error", Float64, true),
        ("feedback_rate", Float64, true),
        ("feedback_error", Float64, true),
        ("gamma", Float64, true),
        ("alpha", Float64, true),
        // Null for q-robot, which has no actor and does not explore.
        ("beta", Float64, true),
        ("epsilon", Float64, true),
        ("epsilon_decay", Float64, true),
        ("ask_below", Float64, true),
        ("q_rate", Float64, true),
        ("shaping_rate", Float64, true),
        ("sessions", UInt32, false),
        ("episodes", UInt32, false),
        ("max_steps", UInt32, false),
        ("signals_per_action", UInt32, true),
        ("seed", UInt64, false),
    ];
    let mut sessions = config.clone();
    sessions.extend([
        ("session", UInt32, false),
        ("criterion", Utf8, false),
        ("converged", Boolean, false),
        ("stable_episodes", UInt32, false),
        ("horizon", UInt32, true),
        ("convergence", Utf8, false),
        ("behaviour", Utf8, false),
        ("convergence_episode", UInt32, true),
        ("steps_to_convergence", UInt64, true),
        ("feedback_to_convergence", UInt64, true),
        ("instructions_total", UInt64, false),
        ("feedback_total", UInt64, false),
        ("steps_total", UInt64, false),
        ("episodes_cut", UInt32, false),
        ("diverged", Boolean, false),
        ("negative_feedback_total", UInt64, true),
        ("states_visited", UInt32, true),
        ("undesired_states_visited", UInt32, true),
        ("undesired_steps", UInt64, true),
        ("values_learned", UInt32, true),
    ]);
    let mut curves = config;
    curves.push(("stable_episodes", UInt32, false));
    curves.push(("horizon", UInt32, true));
    curves.push(("convergence", Utf8, false));
    curves.push(("behaviour", Utf8, false));
    curves.push(("episode", UInt32, false));
    for name in [
        "steps_median",
        "steps_min",
        "steps_max",
        "steps_p10",
        "steps_p90",
        "steps_mean",
        "feedback_mean",
        "instructions_mean",
    ] {
        curves.push((name, Float64, false));
    }
    let fields = |schema: tics::shell::table::SchemaRef| -> Vec<(String, DataType, bool)> {
        schema
            .fields()
            .iter()
            .map(|f| (f.name.clone(), f.data_type, f.nullable))
            .collect()
    };
    let owned = |v: Vec<(&str, DataType, bool)>| -> Vec<(String, DataType, bool)> {
        v.into_iter()
            .map(|(n, t, x)| (n.to_string(), t, x))
            .collect()
    };
    assert_eq!(fields(dataset::sessions_schema()), owned(sessions));
    assert_eq!(fields(dataset::curves_schema()), owned(curves));
}

#[test]
fn parquet_round_trip_keeps_the_experiment() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = sweep::parse("tiny.toml", TINY, Path::new("")).unwrap();
    let point = &sweep.points[0];
    let domain = tics::shell::maps::load_domain(&point.config).unwrap();
    let experiment =
        engine::run(&point.config, &domain, &RunOptions::new(EngineKind::Batch)).unwrap();
    let results = ResultsDir::new(dir.path());
    let identity = store::Identity::of(&sweep, point, &domain);
    let metadata = store::provenance(&sweep, point, &identity, &domain, 1.5);
    store::write_parquet(
        &results.sessions_path(point),
        &[dataset::sessions_batch(point, &domain, &experiment).unwrap()],
        metadata.clone(),
    )
    .unwrap();
    store::write_parquet(
        &results.curves_path(point),
        &[dataset::curves_batch(point, &experiment).unwrap()],
        metadata,
    )
    .unwrap();
    for kind in dataset::Kind::BOTH {
        let info = store::inspect(&results.path(kind, point));
        assert_eq!(store::judge(&info, &identity, kind), store::Verdict::Valid);
    }
    assert!(hidden_files(dir.path()).is_empty());

    let (batches, meta) = read(&results.sessions_path(point));
    assert_eq!(batches.len(), 1);
    let b = &batches[0];
    assert_eq!(b.schema().fields(), dataset::sessions_schema().fields());
    let criteria = &domain.criteria;
    assert_eq!(b.num_rows(), experiment.sessions.len() * criteria.len());
    let arr = |name: &str| b.column_by_name(name).unwrap();
    let u32col = |name: &str| (arr(name), arr(name).u32s().unwrap());
    let u64col = |name: &str| (arr(name), arr(name).u64s().unwrap());
    let session = arr("session").u32s().unwrap();
    let criterion = arr("criterion").strs().unwrap();
    let converged = arr("converged").bools().unwrap();
    let episode = u32col("convergence_episode");
    let steps = u64col("steps_to_convergence");
    let feedback = u64col("feedback_to_convergence");
    let (instructions, feedback_total, steps_total) = (
        u64col("instructions_total").1,
        u64col("feedback_total").1,
        u64col("steps_total").1,
    );
    let cut = arr("episodes_cut").u32s().unwrap();
    let diverged = arr("diverged").bools().unwrap();
    let negative = u64col("negative_feedback_total");
    let visited = u32col("states_visited");
    let learned = u32col("values_learned");
    // Sorting names no undesired state: null, not 0.
    for name in ["undesired_states_visited", "undesired_steps"] {
        assert_eq!(arr(name).null_count(), b.num_rows(), "{name}");
    }
    let map = arr("map");
    assert_eq!(map.null_count(), b.num_rows());
    let mut row = 0;
    for s in &experiment.sessions {
        for (c, crit) in criteria.iter().enumerate() {
            assert_eq!(session[row], s.session);
            assert_eq!(criterion.value(row), crit.name);
            let conv = s.convergence[c];
            assert_eq!(converged[row], conv.is_some());
            let opt32 = |(c, v): (&Column, &[u32])| cell(c, v, row);
            let opt64 = |(c, v): (&Column, &[u64])| cell(c, v, row);
            assert_eq!(opt32(episode), conv.map(|k| k.episode));
            assert_eq!(opt64(steps), conv.map(|k| k.steps));
            assert_eq!(opt64(feedback), conv.map(|k| k.feedback));
            assert_eq!(instructions[row], s.instructions_total);
            assert_eq!(feedback_total[row], s.feedback_total);
            assert_eq!(steps_total[row], s.steps_total);
            assert_eq!(cut[row], s.episodes_cut);
            assert_eq!(diverged[row], s.diverged);
            assert_eq!(opt64(negative), s.behaviour.negative_feedback_total);
            assert_eq!(opt32(visited), s.behaviour.states_visited);
            assert_eq!(opt32(learned), s.behaviour.values_learned);
            row += 1;
        }
    }
    assert_eq!(meta["tics.sweep"], TINY);
    assert_eq!(meta["tics.sweep_name"], "tiny");
    assert_eq!(meta["tics.seed"], "5");
    assert_eq!(meta["tics.version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(meta["tics.wall_seconds"], "1.500");
    let config: tics::config::Config = serde_json::from_str(&meta["tics.config"]).unwrap();
    assert_eq!(config, point.config);

    let (batches, _) = read(&results.curves_path(point));
    let b = &batches[0];
    assert_eq!(b.schema().fields(), dataset::curves_schema().fields());
    let curves = experiment.curves.curves();
    assert_eq!(b.num_rows(), curves.len());
    let floats = |name: &str| b.column_by_name(name).unwrap().f64s().unwrap().to_vec();
    assert_eq!(
        floats("steps_median"),
        curves.iter().map(|c| c.median).collect::<Vec<_>>()
    );
    assert_eq!(
        floats("steps_max"),
        curves.iter().map(|c| c.max).collect::<Vec<_>>()
    );
    assert_eq!(
        floats("instructions_mean"),
        curves
            .iter()
            .map(|c| c.mean_instructions)
            .collect::<Vec<_>>()
    );
    assert!(curves
        .iter()
        .all(|c| c.sessions == u64::from(point.config.sessions)));
}

#[test]
fn an_interrupted_sweep_resumes_to_identical_files() {
    let work = tempfile::tempdir().unwrap();
    std::fs::write(work.path().join("tiny.toml"), TINY).unwrap();
    let full = tics(
        work.path(),
        &["sweep", "tiny.toml", "--out", "full", "--threads", "2"],
    );
    assert!(
        full.status.success(),
        "{}",
        String::from_utf8_lossy(&full.stderr)
    );

    // An "interrupted" run: half the grid by shard, then one configuration lost halfway
    // (its sessions file missing, a stale temporary file left), another missing its curves.
    let first = tics(
        work.path(),
        &[
            "sweep",
            "tiny.toml",
            "--out",
            "resumed",
            "--shard",
            "1/2",
            "--threads",
            "1",
        ],
    );
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let resumed = work.path().join("resumed");
    let sessions = resumed.join("sessions/experiment=zeta/config-0002.parquet");
    std::fs::remove_file(&sessions).unwrap();
    // A temporary file of a process that no longer runs (pid 2^22 + 1 is above Linux's
    // pid_max default), and one of an older tics without a pid in its name.
    let stale = sessions.with_file_name(".config-0002.parquet.4194305-0.tmp");
    std::fs::write(&stale, b"PAR1 half a file").unwrap();
    std::fs::write(
        sessions.with_file_name(".config-0002.parquet.tmp"),
        b"PAR1 half",
    )
    .unwrap();
    std::fs::remove_file(resumed.join("curves/experiment=alpha/config-0004.parquet")).unwrap();
    let second = tics(work.path(), &["sweep", "tiny.toml", "--out", "resumed"]);
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(second.status.success(), "{stderr}");
    assert!(stderr.contains("resuming"), "{stderr}");
    assert!(
        stderr.contains("2 of 8 configurations already done"),
        "{stderr}"
    );
    assert!(
        hidden_files(&resumed).is_empty(),
        "{:?}",
        hidden_files(&resumed)
    );
    assert_same_results(&work.path().join("full"), &resumed);

    // A finished sweep run again does nothing and reports again.
    let again = tics(work.path(), &["sweep", "tiny.toml", "--out", "resumed"]);
    assert!(String::from_utf8_lossy(&again.stderr).contains("8 of 8 configurations already done"));
    assert_eq!(
        again.stdout,
        tics(work.path(), &["report", "resumed"]).stdout
    );
}

#[test]
fn another_sweep_is_refused_without_force_and_moved_aside_with_it() {
    let work = tempfile::tempdir().unwrap();
    std::fs::write(work.path().join("tiny.toml"), TINY).unwrap();
    std::fs::write(
        work.path().join("reseeded.toml"),
        TINY.replace("seed = 5", "seed = 6"),
    )
    .unwrap();
    let out = tics(work.path(), &["sweep", "tiny.toml", "--out", "dir"]);
    assert!(out.status.success());
    let before = parquet_files(&work.path().join("dir"));

    let refused = tics(work.path(), &["sweep", "reseeded.toml", "--out", "dir"]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success());
    assert!(
        stderr.contains("--force") && stderr.contains("seed 5") && stderr.contains("seed 6"),
        "{stderr}"
    );
    assert_eq!(parquet_files(&work.path().join("dir")), before);
    assert_eq!(
        std::fs::read_to_string(work.path().join("dir/sweep.toml")).unwrap(),
        TINY
    );

    // A directory that is not a sweep's is refused too.
    std::fs::create_dir(work.path().join("mine")).unwrap();
    std::fs::write(work.path().join("mine/notes.txt"), "precious").unwrap();
    let refused = tics(work.path(), &["sweep", "tiny.toml", "--out", "mine"]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--force"));

    let forced = tics(
        work.path(),
        &["sweep", "reseeded.toml", "--out", "dir", "--force"],
    );
    let stderr = String::from_utf8_lossy(&forced.stderr);
    assert!(forced.status.success(), "{stderr}");
    assert!(stderr.contains("moved the previous contents"), "{stderr}");
    let aside: Vec<PathBuf> = std::fs::read_dir(work.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("dir.old-")
        })
        .collect();
    assert_eq!(aside.len(), 1);
    assert_eq!(parquet_files(&aside[0]), before);
    assert_eq!(
        std::fs::read_to_string(aside[0].join("sweep.toml")).unwrap(),
        TINY
    );
    let (_, meta) = read(
        &work
            .path()
            .join("dir/sessions/experiment=zeta/config-0000.parquet"),
    );
    assert_eq!(meta["tics.seed"], "6");
}

/// `tics run` on each configuration of a sweep prints the figures that `tics report` prints
/// for it from the dataset: one summary path, fed sessions by the one and Parquet rows by the
/// other.
#[test]
fn tics_run_and_tics_report_print_the_same_figures() {
    let work = tempfile::tempdir().unwrap();
    std::fs::write(work.path().join("tiny.toml"), TINY).unwrap();
    let out = tics(work.path(), &["sweep", "tiny.toml", "--out", "dir"]);
    assert!(out.status.success());
    let rendered = report::render(
        &work.path().join("dir"),
        Format::Csv,
        99.0,
        report::Options::default(),
    )
    .unwrap();
    assert!(rendered.warnings.is_empty(), "{:?}", rendered.warnings);
    let csv = rendered.text;
    let cli = tics(work.path(), &["report", "dir", "--format", "csv"]);
    assert_eq!(String::from_utf8(cli.stdout).unwrap(), csv);

    let sweep = sweep::parse("tiny.toml", TINY, Path::new("")).unwrap();
    let mut points: Vec<&sweep::Point> = sweep.points.iter().collect();
    points.sort_by_key(|p| (p.experiment.clone(), p.config_index));
    let runs: Vec<serde_json::Value> = points
        .iter()
        .map(|p| {
            // TINY's seed and [defaults], then the point's own values.
            let mut args: Vec<String> = [
                "run",
                "--json",
                "--seed",
                "5",
                "--sessions",
                "5",
                "--episodes",
                "20",
                "--stable-episodes",
                "5",
            ]
            .map(String::from)
            .to_vec();
            for (key, value) in &p.swept {
                args.extend([format!("--{key}"), value.clone()]);
            }
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let out = tics(work.path(), &args);
            assert!(
                out.status.success(),
                "{args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            serde_json::from_slice(&out.stdout).unwrap()
        })
        .collect();
    for q in [50, 90, 99] {
        let out = tics(
            work.path(),
            &[
                "report",
                "dir",
                "--format",
                "csv",
                "--percentile",
                &q.to_string(),
            ],
        );
        assert!(out.status.success());
        let csv = String::from_utf8(out.stdout).unwrap();
        let mut expected = vec![report::CSV_HEADER.to_string()];
        for (p, run) in points.iter().zip(&runs) {
            let (parameter, value) = if p.experiment == "alpha" {
                ("feedback_rate", format!("{}", p.config.feedback_rate))
            } else {
                ("", String::new())
            };
            for c in run["criteria"].as_array().unwrap() {
                let n = |key: &str| c[key].as_u64().map_or(String::new(), |v| v.to_string());
                let steps = c[format!("p{q}")]
                    .as_f64()
                    .map_or(String::new(), |v| format!("{v:.2}"));
                expected.push(format!(
                    "{},{},{},{},{},{parameter},{value},{},{},{q},{steps},{},{},{}",
                    p.experiment,
                    p.config.domain,
                    c["criterion"].as_str().unwrap(),
                    // Models without PU or RU ignore the decision rule: null, an empty cell.
                    if p.config.model.interprets() {
                        p.config.decision.name()
                    } else {
                        ""
                    },
                    p.config.model,
                    n("sessions"),
                    n("not_converged"),
                    n("max_feedback"),
                    n("max_instructions"),
                    n("max_signals"),
                ));
            }
        }
        assert_eq!(csv.lines().collect::<Vec<_>>(), expected, "p{q}");
    }
    assert!(csv
        .lines()
        .nth(1)
        .unwrap()
        .starts_with("alpha,sorting,sort4,,FB,feedback_rate,1,5,"));
    assert!(csv.contains(",feedback_rate,0.3,"));

    // The tables show the same cells.
    let table = report::render(
        &work.path().join("dir"),
        Format::Table,
        99.0,
        report::Options::default(),
    )
    .unwrap()
    .text;
    assert!(
        table.contains("feedback_rate=0.3") && table.contains("interaction load"),
        "{table}"
    );
}

#[test]
fn sweep_refuses_before_simulating() {
    let work = tempfile::tempdir().unwrap();
    std::fs::write(
        work.path().join("bad.toml"),
        TINY.replace("episodes = 20", "episodes = 20\nbogus = 3"),
    )
    .unwrap();
    let out = tics(work.path(), &["sweep", "bad.toml"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 7"));
    assert!(!work.path().join("results").exists());
    let sweep = Sweep::load(&work.path().join("bad.toml"));
    assert!(sweep.is_err());
}

/// Runs `tics sweep FILE --out DIR` in `work`, which must succeed; its stderr.
fn sweep_into(work: &Path, file: &str, dir: &str) -> String {
    let out = tics(work, &["sweep", file, "--out", dir]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    stderr
}

#[test]
fn resume_compares_meaning_not_text() {
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    std::fs::write(w.join("tiny.toml"), TINY).unwrap();
    sweep_into(w, "tiny.toml", "dir");

    // Comments and whitespace: everything resumes, nothing runs.
    std::fs::write(
        w.join("tiny.toml"),
        format!(
            "# a comment\n{}\n\n",
            TINY.replace("seed = 5", "seed   =   5 # same")
        ),
    )
    .unwrap();
    let stderr = sweep_into(w, "tiny.toml", "dir");
    assert!(
        stderr.contains("8 of 8 configurations already done, 0 to run"),
        "{stderr}"
    );

    // A value appended in the middle experiment's list, and an experiment appended: the
    // points of `alpha` keep their indices, only the new points run.
    let extended = TINY.replace("feedback-rate = [1, 0.3]", "feedback-rate = [1, 0.3, 0.6]")
        + "[[experiment]]\nname = \"omega\"\nmodel = [\"RL+PU\"]\n";
    std::fs::write(w.join("tiny.toml"), &extended).unwrap();
    let stderr = sweep_into(w, "tiny.toml", "dir");
    assert!(
        stderr.contains("8 of 11 configurations already done, 3 to run"),
        "{stderr}"
    );
    std::fs::write(w.join("fresh.toml"), &extended).unwrap();
    sweep_into(w, "fresh.toml", "fresh");
    assert_same_results_rows(&w.join("fresh"), &w.join("dir"));

    // A value inserted before others moves points: they are copied, not simulated again.
    let inserted = extended.replace(
        "domain = [\"sorting\", \"maze\"]",
        "domain = [\"maze-simplified\", \"sorting\", \"maze\"]",
    );
    std::fs::write(w.join("tiny.toml"), &inserted).unwrap();
    let stderr = sweep_into(w, "tiny.toml", "dir");
    assert!(stderr.contains("2 to run"), "{stderr}");
    assert!(stderr.contains("is reused"), "{stderr}");
    assert!(stderr.contains("moved to"), "{stderr}");
    std::fs::write(w.join("fresh2.toml"), &inserted).unwrap();
    sweep_into(w, "fresh2.toml", "fresh2");
    assert_same_results_rows(&w.join("fresh2"), &w.join("dir"));

    // A configuration's parameters changed: it alone is recomputed, its old files kept aside.
    let changed = inserted.replace("model = [\"RL+PU\"]", "model = [\"RL+PU\"]\nbeta = 0.3");
    std::fs::write(w.join("tiny.toml"), &changed).unwrap();
    let stderr = sweep_into(w, "tiny.toml", "dir");
    assert!(stderr.contains("holds another configuration"), "{stderr}");
    assert!(stderr.contains("1 to run"), "{stderr}");
    assert!(w.join("dir/superseded").is_dir());
    let aside: Vec<_> = parquet_files(&w.join("dir/superseded"));
    assert!(!aside.is_empty());
}

/// The published files of two directories hold the same rows.
fn assert_same_results_rows(expected: &Path, actual: &Path) {
    let published = |root: &Path| -> Vec<PathBuf> {
        parquet_files(root)
            .into_iter()
            .filter(|p| !p.starts_with("superseded"))
            .collect()
    };
    let files = published(expected);
    assert_eq!(files, published(actual));
    for f in &files {
        assert_eq!(
            read(&expected.join(f)).0,
            read(&actual.join(f)).0,
            "{}",
            f.display()
        );
    }
}

#[test]
fn bad_files_are_redone_on_resume_and_named_by_the_report() {
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    std::fs::write(w.join("tiny.toml"), TINY).unwrap();
    sweep_into(w, "tiny.toml", "full");
    sweep_into(w, "tiny.toml", "dir");
    let dir = w.join("dir");
    let zero = dir.join("sessions/experiment=zeta/config-0001.parquet");
    let truncated = dir.join("curves/experiment=zeta/config-0002.parquet");
    let foreign = dir.join("sessions/experiment=alpha/config-0005.parquet");
    std::fs::write(&zero, b"").unwrap();
    let bytes = std::fs::read(&truncated).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    // A real Parquet file, of the right shape, that tics did not write: no provenance.
    let (batches, _) = read(&dir.join("sessions/experiment=alpha/config-0004.parquet"));
    let file = File::create(&foreign).unwrap();
    let props = parquet::file::properties::WriterProperties::builder().build();
    tics::shell::table::write(file, batches[0].schema().clone(), &batches, props).unwrap();

    let report = tics(w, &["report", "dir"]);
    let stderr = String::from_utf8_lossy(&report.stderr);
    assert!(!report.status.success());
    for f in [&zero, &truncated, &foreign] {
        let name = f.strip_prefix(w).unwrap().display().to_string();
        assert!(stderr.contains(&name), "{name}: {stderr}");
    }
    assert!(stderr.contains("--skip-bad"), "{stderr}");
    let skipped = tics(w, &["report", "dir", "--skip-bad"]);
    let warnings = String::from_utf8_lossy(&skipped.stderr);
    assert!(skipped.status.success(), "{warnings}");
    assert!(warnings.contains("skipped (--skip-bad)"), "{warnings}");
    assert!(warnings.contains("zeta/config-0001"), "{warnings}");

    let stderr = sweep_into(w, "tiny.toml", "dir");
    assert!(stderr.contains("zero bytes"), "{stderr}");
    assert!(stderr.contains("not a complete Parquet file"), "{stderr}");
    assert!(
        stderr.contains("was not written by `tics sweep`"),
        "{stderr}"
    );
    assert!(stderr.contains("3 to run"), "{stderr}");
    assert_same_results_rows(&w.join("full"), &dir);

    // A file of another results version is not merged without --allow-mixed.
    let old = dir.join("sessions/experiment=zeta/config-0003.parquet");
    let (batches, meta) = read(&old);
    let kv: Vec<parquet::file::metadata::KeyValue> = meta
        .into_iter()
        .map(|(k, v)| {
            let v = if k == "tics.results_version" {
                "1".to_string()
            } else {
                v
            };
            parquet::file::metadata::KeyValue::new(k, v)
        })
        .collect();
    // A results file is never published over another: the old one goes first.
    std::fs::remove_file(&old).unwrap();
    store::write_parquet(&old, &batches, kv).unwrap();
    let mixed = tics(w, &["report", "dir"]);
    let stderr = String::from_utf8_lossy(&mixed.stderr);
    assert!(!mixed.status.success());
    assert!(
        stderr.contains("version 1: ") && stderr.contains("config-0003"),
        "{stderr}"
    );
    assert!(stderr.contains("--allow-mixed"), "{stderr}");
    assert!(tics(w, &["report", "dir", "--allow-mixed"])
        .status
        .success());
    let stderr = sweep_into(w, "tiny.toml", "dir");
    assert!(stderr.contains("results version 1"), "{stderr}");
    assert_same_results_rows(&w.join("full"), &dir);

    // A partial directory: the report covers what is there and names what is missing.
    std::fs::remove_file(dir.join("sessions/experiment=alpha/config-0006.parquet")).unwrap();
    let partial = tics(w, &["report", "dir"]);
    let stderr = String::from_utf8_lossy(&partial.stderr);
    assert!(partial.status.success(), "{stderr}");
    assert!(
        stderr.contains("1 of the sweep's 8 configurations"),
        "{stderr}"
    );
    assert!(stderr.contains("alpha/config-0006"), "{stderr}");
}

#[test]
fn a_map_is_recorded_relative_to_the_sweep_file() {
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    std::fs::create_dir_all(w.join("sweeps/maps")).unwrap();
    std::fs::create_dir_all(w.join("elsewhere")).unwrap();
    std::fs::write(
        w.join("sweeps/maps/small.map"),
        "#####\n#..G#\n#...#\n#####\n",
    )
    .unwrap();
    let text = "name = \"m\"\nseed = 1\n[[experiment]]\nname = \"e\"\ndomain = \"maze\"\nmap = \"./maps/../maps/small.map\"\nmodel = \"FB\"\nsessions = 4\nepisodes = 10\nstable-episodes = 2\n";
    std::fs::write(w.join("sweeps/m.toml"), text).unwrap();
    // Run from another directory, with the sweep file given by a relative path.
    sweep_into(&w.join("elsewhere"), "../sweeps/m.toml", "../out");
    let (batches, meta) = read(&w.join("out/sessions/experiment=e/config-0000.parquet"));
    let map = batches[0]
        .column_by_name("map")
        .unwrap()
        .strs()
        .unwrap()
        .value(0)
        .to_string();
    assert_eq!(map, "maps/small.map");
    assert!(
        meta["tics.config"].contains("\"map\":\"maps/small.map\""),
        "{}",
        meta["tics.config"]
    );
    assert!(
        meta["tics.domain"].contains("#..G#"),
        "{}",
        meta["tics.domain"]
    );
    // The FB model ignores the decision rule and the instruction rates: null.
    let decision = batches[0].column_by_name("decision").unwrap();
    assert_eq!(decision.null_count(), decision.len());
}

/// `--ci` adds interval columns after the default CSV's, whose cells stay as they were, and
/// intervals to the tables' cells; without it nothing changes.
#[test]
fn report_ci_appends_interval_columns_and_cells() {
    let work = tempfile::tempdir().unwrap();
    std::fs::write(work.path().join("tiny.toml"), TINY).unwrap();
    assert!(tics(work.path(), &["sweep", "tiny.toml", "--out", "dir"])
        .status
        .success());
    let stdout = |args: &[&str]| {
        let out = tics(work.path(), args);
        assert!(out.status.success(), "{args:?}");
        String::from_utf8(out.stdout).unwrap()
    };
    let plain = stdout(&["report", "dir", "--format", "csv"]);
    let with = stdout(&["report", "dir", "--format", "csv", "--ci", "95"]);
    assert!(!plain.contains(",lo,"));
    let (plain, with): (Vec<&str>, Vec<&str>) = (plain.lines().collect(), with.lines().collect());
    assert_eq!(plain.len(), with.len());
    assert_eq!(
        with[0],
        format!("{},{}", report::CSV_HEADER, report::CSV_INTERVAL_COLUMNS)
    );
    let header: Vec<&str> = with[0].split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let mut intervals = 0;
    for (p, w) in plain[1..].iter().zip(&with[1..]) {
        let cells: Vec<&str> = w.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{w}");
        assert_eq!(cells[..14].join(","), *p);
        assert_eq!(cells[at("ci")], "95");
        let number = |name: &str| cells[at(name)].parse::<f64>().ok();
        if let Some(steps) = number("steps") {
            let (lo, hi) = (number("lo").unwrap(), number("hi").unwrap());
            assert!(lo <= steps + 0.01 && steps <= hi + 0.01, "{w}");
            let iqm = number("iqm").unwrap();
            assert!(number("iqm_lo").unwrap() <= iqm && iqm <= number("iqm_hi").unwrap());
            intervals += 1;
        } else {
            assert_eq!((cells[at("lo")], cells[at("iqm")]), ("", ""), "{w}");
        }
        let share = number("not_converged").unwrap() / number("sessions").unwrap();
        let (lo, hi) = (
            number("not_converged_lo").unwrap(),
            number("not_converged_hi").unwrap(),
        );
        assert!(
            lo <= share && share <= hi && (0.0..=1.0).contains(&hi),
            "{w}"
        );
    }
    assert!(intervals > 0);
    let table = stdout(&["report", "dir", "--ci", "95"]);
    assert!(
        table.contains("95 % percentile-bootstrap interval"),
        "{table}"
    );
    assert!(table.contains("interquartile mean"), "{table}");
    assert!(
        table.contains("sessions not converged (Wilson interval)"),
        "{table}"
    );
    let markdown = stdout(&["report", "dir", "--ci", "90", "--format", "markdown"]);
    assert!(
        markdown.contains("### alpha: interquartile mean"),
        "{markdown}"
    );
    assert!(!stdout(&["report", "dir"]).contains(" ["));
}

/// The columns of `batches` (one file's), concatenated over batches.
fn column_u32(batches: &[Table], name: &str) -> Vec<u32> {
    batches
        .iter()
        .flat_map(|b| b.column_by_name(name).unwrap().u32s().unwrap().to_vec())
        .collect()
}

fn column_f64(batches: &[Table], name: &str) -> Vec<f64> {
    batches
        .iter()
        .flat_map(|b| b.column_by_name(name).unwrap().f64s().unwrap().to_vec())
        .collect()
}

fn column_text(batches: &[Table], name: &str) -> Vec<String> {
    batches
        .iter()
        .flat_map(|b| {
            let a = b.column_by_name(name).unwrap().strs().unwrap();
            a.iter().map(str::to_string).collect::<Vec<_>>()
        })
        .collect()
}

/// TINY with its first experiment recording episodes.
fn tiny_recording() -> String {
    TINY.replacen(
        "name = \"zeta\"\n",
        "name = \"zeta\"\nrecord-episodes = true\n",
        1,
    )
}

#[test]
fn the_episodes_schema_is_pinned() {
    use DataType::*;
    let fields: Vec<(String, DataType, bool)> = dataset::episodes_schema()
        .fields()
        .iter()
        .map(|f| (f.name.clone(), f.data_type, f.nullable))
        .collect();
    // The configuration columns are those of the other datasets.
    let sessions = dataset::sessions_schema();
    let config = sessions.fields().iter().take_while(|f| f.name != "session");
    let mut expected: Vec<(String, DataType, bool)> = config
        .map(|f| (f.name.clone(), f.data_type, f.nullable))
        .collect();
    assert_eq!(expected.len(), 30);
    expected.push(("stable_episodes".to_string(), UInt32, false));
    expected.push(("horizon".to_string(), UInt32, true));
    expected.push(("convergence".to_string(), Utf8, false));
    expected.push(("behaviour".to_string(), Utf8, false));
    for (name, kind) in [
        ("session", UInt32),
        ("episode", UInt32),
        ("steps", UInt32),
        ("outcome", Utf8),
        ("return", Float64),
        ("feedback", UInt32),
        ("instructions", UInt32),
    ] {
        expected.push((name.to_string(), kind, false));
    }
    assert_eq!(fields, expected);
}

/// A sweep with `record-episodes = true` in one experiment: that experiment's
/// configurations get an episodes file whose rows are the engine's, session by session; the
/// other experiment's get none; the sessions and curves files are those of the sweep without
/// the key.
#[test]
fn recorded_episodes_are_the_sessions_episode_by_episode() {
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    std::fs::write(w.join("plain.toml"), TINY).unwrap();
    std::fs::write(w.join("recording.toml"), tiny_recording()).unwrap();
    sweep_into(w, "plain.toml", "plain");
    sweep_into(w, "recording.toml", "recording");
    let recording = w.join("recording");
    let episodes_files: Vec<PathBuf> = parquet_files(&recording)
        .into_iter()
        .filter(|p| p.starts_with("episodes"))
        .collect();
    let expected: Vec<PathBuf> = (0..4)
        .map(|i| PathBuf::from(format!("episodes/experiment=zeta/config-{i:04}.parquet")))
        .collect();
    assert_eq!(episodes_files, expected);
    for f in parquet_files(&w.join("plain")) {
        assert_eq!(
            read(&w.join("plain").join(&f)).0,
            read(&recording.join(&f)).0
        );
    }

    let sweep = sweep::parse("recording.toml", &tiny_recording(), Path::new("")).unwrap();
    for point in sweep.points.iter().filter(|p| p.record_episodes) {
        let domain = tics::shell::maps::load_domain(&point.config).unwrap();
        let experiment = engine::run_job(
            engine::Job::new(&point.config, &domain).recording_episodes(),
            &RunOptions::new(EngineKind::Reference),
        )
        .unwrap();
        let path = ResultsDir::new(&recording).episodes_path(point);
        let info = store::inspect(&path);
        let identity = store::Identity::of(&sweep, point, &domain);
        assert_eq!(
            store::judge(&info, &identity, dataset::Kind::Episodes),
            store::Verdict::Valid
        );
        let (batches, meta) = read(&path);
        assert_eq!(meta["tics.experiment"], "zeta");
        let rows = (point.config.sessions * point.config.episodes) as usize;
        assert_eq!(column_u32(&batches, "session").len(), rows);
        let (session, episode) = (
            column_u32(&batches, "session"),
            column_u32(&batches, "episode"),
        );
        let (steps, feedback, instructions) = (
            column_u32(&batches, "steps"),
            column_u32(&batches, "feedback"),
            column_u32(&batches, "instructions"),
        );
        let (outcome, returns) = (
            column_text(&batches, "outcome"),
            column_f64(&batches, "return"),
        );
        let mut row = 0;
        for (s, rows) in experiment.episodes.iter().enumerate() {
            for k in 0..rows.len() {
                let record = rows.record(k);
                assert_eq!((session[row], episode[row]), (s as u32, k as u32));
                assert_eq!(steps[row], record.steps);
                assert_eq!(outcome[row], record.outcome.name());
                assert_eq!(Some(returns[row]), record.return_);
                assert_eq!(feedback[row], record.feedback);
                assert_eq!(instructions[row], record.instructions);
                row += 1;
            }
        }
        assert!(outcome
            .iter()
            .all(|o| ["success", "failure", "goal", "cut"].contains(&o.as_str())));
    }
}

/// `record-episodes` added to a finished sweep: the configurations it covers lack their
/// episodes files, so they are simulated again and the directory ends as a fresh run's;
/// taken away again, the episodes files are moved aside, not deleted.
#[test]
fn a_missing_episodes_file_is_completed_on_resume() {
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    std::fs::write(w.join("tiny.toml"), TINY).unwrap();
    sweep_into(w, "tiny.toml", "dir");
    std::fs::write(w.join("tiny.toml"), tiny_recording()).unwrap();
    let stderr = sweep_into(w, "tiny.toml", "dir");
    assert!(
        stderr.contains("4 of 8 configurations already done, 4 to run"),
        "{stderr}"
    );
    std::fs::write(w.join("fresh.toml"), tiny_recording()).unwrap();
    sweep_into(w, "fresh.toml", "fresh");
    assert_same_results_rows(&w.join("fresh"), &w.join("dir"));

    // One episodes file lost: that configuration alone runs again.
    std::fs::remove_file(w.join("dir/episodes/experiment=zeta/config-0002.parquet")).unwrap();
    let stderr = sweep_into(w, "tiny.toml", "dir");
    assert!(
        stderr.contains("7 of 8 configurations already done, 1 to run"),
        "{stderr}"
    );
    assert_same_results_rows(&w.join("fresh"), &w.join("dir"));

    std::fs::write(w.join("tiny.toml"), TINY).unwrap();
    let stderr = sweep_into(w, "tiny.toml", "dir");
    assert!(
        stderr.contains("8 of 8 configurations already done"),
        "{stderr}"
    );
    assert!(!w
        .join("dir/episodes/experiment=zeta/config-0000.parquet")
        .exists());
    let aside = parquet_files(&w.join("dir/superseded"));
    assert_eq!(
        aside
            .iter()
            .filter(|p| p.to_string_lossy().contains("episodes"))
            .count(),
        4
    );
}

/// `tics run --episodes-out DIR`: the sweep's layout and rows for one configuration, into a
/// directory that is new, empty or this run's; any other is refused before anything runs.
#[test]
fn tics_run_writes_the_episodes_of_its_configuration() {
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    let args = [
        "run",
        "--domain",
        "maze",
        "--model",
        "FB+PU",
        "--sessions",
        "5",
        "--episodes",
        "20",
        "--stable-episodes",
        "5",
        "--seed",
        "5",
        "--episodes-out",
        "one",
    ];
    let out = tics(w, &args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let file = w.join("one/episodes/experiment=run/config-0000.parquet");
    let (batches, meta) = read(&file);
    assert_eq!(meta["tics.sweep_name"], "run");
    assert_eq!(column_u32(&batches, "steps").len(), 100);
    // The same configuration in a sweep gives the same rows, but for its `config_index`.
    let sweep_text = "name = \"s\"\nseed = 5\n[[experiment]]\nname = \"e\"\nrecord-episodes = true\n\
        domain = \"maze\"\nmodel = [\"FB\", \"FB+PU\"]\nsessions = 5\nepisodes = 20\nstable-episodes = 5\n";
    std::fs::write(w.join("s.toml"), sweep_text).unwrap();
    sweep_into(w, "s.toml", "swept");
    let (swept, _) = read(&w.join("swept/episodes/experiment=e/config-0001.parquet"));
    for name in ["session", "episode", "steps", "feedback", "instructions"] {
        assert_eq!(
            column_u32(&batches, name),
            column_u32(&swept, name),
            "{name}"
        );
    }
    assert_eq!(column_f64(&batches, "return"), column_f64(&swept, "return"));
    assert_eq!(
        column_text(&batches, "outcome"),
        column_text(&swept, "outcome")
    );

    // The same run again: the same data.
    let again = tics(w, &args);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_eq!(read(&file).0, batches);
    // Another configuration, a sweep's directory, a directory of other files, a file.
    let mut other = args.to_vec();
    other[4] = "FB";
    std::fs::create_dir(w.join("stuff")).unwrap();
    std::fs::write(w.join("stuff/notes.txt"), "mine").unwrap();
    std::fs::write(w.join("file"), "mine").unwrap();
    for (args, dir) in [
        (other.clone(), "one"),
        (args.to_vec(), "swept"),
        (args.to_vec(), "stuff"),
        (args.to_vec(), "file"),
    ] {
        let mut args = args;
        *args.last_mut().unwrap() = dir;
        let out = tics(w, &args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{dir}: {stderr}");
        assert!(
            stderr.contains("give a new or empty directory"),
            "{dir}: {stderr}"
        );
        assert!(!stderr.contains("session-steps"), "nothing ran: {stderr}");
    }
    assert_eq!(
        std::fs::read_to_string(w.join("stuff/notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(read(&file).0, batches);
}

/// Results written by the previous writer, Arrow's (`tests/fixtures/README.md`), read as
/// they did: the same columns, report and merged curves, and — while the results version is
/// the fixture's — the same rows as this version writes.
#[test]
fn files_written_by_arrows_writer_still_read() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    let old = w.join("old");
    for f in parquet_files(&fixtures.join("arrow-written")) {
        std::fs::create_dir_all(old.join(&f).parent().unwrap()).unwrap();
        std::fs::copy(fixtures.join("arrow-written").join(&f), old.join(&f)).unwrap();
    }
    std::fs::copy(
        fixtures.join("arrow-written/sweep.toml"),
        old.join("sweep.toml"),
    )
    .unwrap();
    let files = parquet_files(&old);
    assert_eq!(files.len(), 7);
    for f in &files {
        let reader = Reader::open(File::open(old.join(f)).unwrap()).unwrap();
        assert!(
            reader
                .key_value_metadata()
                .iter()
                .any(|kv| kv.key == "ARROW:schema"),
            "{}: not a file of Arrow's writer",
            f.display()
        );
        let kind = match f.iter().next().unwrap().to_str().unwrap() {
            "sessions" => dataset::Kind::Sessions,
            "curves" => dataset::Kind::Curves,
            _ => dataset::Kind::Episodes,
        };
        assert_eq!(reader.schema(), &kind.schema(), "{}", f.display());
        assert!(reader.read_all().unwrap().num_rows() > 0);
    }

    let report = tics(w, &["report", "old", "--format", "csv"]);
    assert!(
        report.status.success(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
    let expected = std::fs::read_to_string(fixtures.join("arrow-written.report.csv")).unwrap();
    assert_eq!(String::from_utf8(report.stdout).unwrap(), expected);

    // Curves merged from the old parts' histograms, as the old version merged them.
    let merged = tics(w, &["report", "old", "--curves", "curves.parquet"]);
    assert!(
        merged.status.success(),
        "{}",
        String::from_utf8_lossy(&merged.stderr)
    );
    assert_eq!(
        read(&w.join("curves.parquet")).0,
        read(&fixtures.join("arrow-written.curves.parquet")).0
    );

    if store::RESULTS_VERSION == 5 {
        std::fs::copy(fixtures.join("arrow-written.toml"), w.join("s.toml")).unwrap();
        for args in [
            &["--configs", "0"][..],
            &["--configs", "1", "--session-range", "0..2"],
            &["--configs", "1", "--session-range", "2..4"],
        ] {
            let mut all = vec!["sweep", "s.toml", "--out", "new", "--no-report"];
            all.extend_from_slice(args);
            let out = tics(w, &all);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        assert_eq!(parquet_files(&w.join("new")), files);
        for f in &files {
            let (old_rows, old_meta) = read(&old.join(f));
            let (new_rows, new_meta) = read(&w.join("new").join(f));
            assert_eq!(old_rows, new_rows, "{}", f.display());
            let keys = |m: &BTreeMap<String, String>| m.keys().cloned().collect::<Vec<_>>();
            assert_eq!(keys(&old_meta), keys(&new_meta), "{}", f.display());
        }
    }
}
