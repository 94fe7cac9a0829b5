//! Memory known before work: a run's estimated peak memory against what it measures, and a
//! run or a sweep that would not fit refused before it starts, with exit status 2 and the
//! flag that lowers it.

use std::path::Path;
use std::process::Command;

use tics::config::{Config, DomainKind};
use tics::engine::snapshot::{replay, SnapshotSpec};
use tics::engine::{self, memory, EngineKind, Job, RunOptions};

fn tics(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tics"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

/// A `kB` field of `/proc/self/status`, in bytes.
fn status_bytes(field: &str) -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("Linux's /proc/self/status");
    let line = status
        .lines()
        .find(|l| l.starts_with(field))
        .unwrap_or_else(|| panic!("no {field} in /proc/self/status"));
    let kb: u64 = line
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap();
    kb * 1024
}

/// The configurations measured: one where curves dominate — 5000 episodes of up to
/// 100 000 steps, where one bin per step would take 2 GB per accumulator, walked by a learner
/// that never learns (FB without feedback), so that its episodes stay long and the curves'
/// rows near their longest — and one where per-session results do, and one where recorded
/// episodes do, and one where snapshots do.
fn measured(which: &str) -> Config {
    match which {
        "curves" => Config {
            domain: DomainKind::Maze,
            model: "FB".parse().unwrap(),
            feedback_rate: 0.0,
            sessions: 4,
            episodes: 5000,
            max_steps: 100_000,
            stable_episodes: 10,
            ..Config::default()
        },
        "results" => Config {
            model: "FB".parse().unwrap(),
            sessions: 300_000,
            episodes: 10,
            max_steps: 100,
            stable_episodes: 1,
            ..Config::default()
        },
        // Recorded episodes dominate: 4000 × 500 rows of 21 bytes.
        "episodes" => Config {
            model: "FB+PU".parse().unwrap(),
            sessions: 4000,
            episodes: 500,
            max_steps: 100,
            stable_episodes: 1,
            ..Config::default()
        },
        // Snapshots dominate: 64 sessions' tables at each of 400 episodes' ends.
        "snapshots" => Config {
            domain: DomainKind::Maze,
            model: "RL+FB+PU".parse().unwrap(),
            sessions: 64,
            episodes: 400,
            max_steps: 200,
            stable_episodes: 1,
            ..Config::default()
        },
        other => panic!("no configuration `{other}`"),
    }
}

const CHILD: &str = "TICS_MEMORY_MEASURE";

/// Run by [`the_estimate_bounds_the_measured_peak_and_is_not_far_above_it`] in a fresh
/// process of this test binary, so that nothing else shares its peak: runs the configuration
/// named by `TICS_MEMORY_MEASURE` on one thread and prints its estimate (without the
/// program's base) and the growth of the peak resident memory.
#[test]
#[ignore = "a helper process of the_estimate_bounds_the_measured_peak_and_is_not_far_above_it"]
fn measure_one() {
    let which = std::env::var(CHILD).expect("run by another test, which sets TICS_MEMORY_MEASURE");
    let config = measured(&which);
    let domain = config.build_domain(None).unwrap();
    let spec = SnapshotSpec {
        episodes: (1..=config.episodes).collect(),
        sessions: config.sessions,
    };
    let job = Job {
        record_episodes: which == "episodes",
        ..Job::new(&config, &domain)
    }
    .snapshotted((which == "snapshots").then_some(&spec));
    let estimate = memory::estimate(&[job], EngineKind::Batch, 1);
    let before = status_bytes("VmRSS:");
    let options = RunOptions {
        threads: 1,
        ..RunOptions::new(EngineKind::Batch)
    };
    let experiment = engine::run_job(job, &options).unwrap();
    // As the shell does: the experiment is held while its sessions are replayed.
    let snapshots = job
        .snapshot
        .map(|spec| replay(&config, &domain, spec, 0..spec.sessions));
    let peak = status_bytes("VmHWM:");
    drop(snapshots);
    assert_eq!(experiment.sessions.len(), config.sessions as usize);
    println!(
        "estimate={} peak={}",
        estimate.total() - estimate.base,
        peak.saturating_sub(before)
    );
}

#[test]
fn the_estimate_bounds_the_measured_peak_and_is_not_far_above_it() {
    for which in ["curves", "results", "episodes", "snapshots"] {
        let out = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "measure_one", "--include-ignored", "--nocapture"])
            .env(CHILD, which)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{which}: {stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let figure = |name: &str| -> u64 {
            let start = stdout.find(name).unwrap_or_else(|| panic!("{stdout}")) + name.len();
            stdout[start..]
                .split_whitespace()
                .next()
                .unwrap()
                .parse()
                .unwrap()
        };
        let (estimate, peak) = (figure("estimate="), figure("peak="));
        // An upper bound, and not an idle one: only the pages touched count as resident,
        // the results vector holds one to three times its length, and a one-worker run
        // merges no curves.
        assert!(
            peak <= estimate,
            "{which}: peak {peak} > estimate {estimate}"
        );
        assert!(
            peak >= estimate / 3,
            "{which}: peak {peak} ≪ estimate {estimate}"
        );
        eprintln!("{which}: estimate {estimate} B, measured peak {peak} B");
    }
}

#[test]
fn a_run_that_cannot_fit_is_refused_before_it_starts_with_status_2() {
    let dir = tempfile::tempdir().unwrap();
    for (args, flag) in [
        // 2·10⁹ episodes of learning curves on every worker.
        (
            &[
                "--episodes",
                "2000000000",
                "--max-steps",
                "1",
                "--sessions",
                "1",
            ][..],
            "--episodes",
        ),
        // 4·10⁹ sessions' results.
        (
            &[
                "--sessions",
                "4000000000",
                "--episodes",
                "10",
                "--max-steps",
                "10",
            ][..],
            "--sessions",
        ),
    ] {
        let mut all = vec!["run", "--stable-episodes", "1", "--threads", "2"];
        all.extend(args);
        let out = tics(dir.path(), &all);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{all:?}: {stderr}");
        assert!(stderr.contains(flag), "{all:?}: {stderr}");
        assert!(stderr.contains("iB of memory but"), "{stderr}");
        assert!(stderr.contains("MemAvailable"), "{stderr}");
        assert!(out.stdout.is_empty(), "{all:?} printed results");
    }
}

#[test]
fn a_sweep_that_cannot_fit_is_refused_before_any_result_is_written() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("huge.toml"),
        r#"
name = "huge"
seed = 1
[defaults]
sessions = 2
stable-episodes = 1
max-steps = 1
[[experiment]]
name = "long"
episodes = [10, 2000000000]
"#,
    )
    .unwrap();
    let out = tics(
        dir.path(),
        &["sweep", "huge.toml", "--out", "out", "--threads", "1"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("`episodes` in a sweep file"), "{stderr}");
    let written: Vec<_> = walk(&dir.path().join("out"))
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect();
    assert!(written.is_empty(), "{written:?}");
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    entries
        .flatten()
        .flat_map(|e| {
            let path = e.path();
            if path.is_dir() {
                walk(&path)
            } else {
                vec![path]
            }
        })
        .collect()
}
