//! Regression tests of seven ways the results directory lost or mixed results, one test (or
//! a few) per way, each asserting what `tics` does instead: the exit status (0 success, 2
//! input to fix, 1 failure while running), what the message names, what is on disk.
//! Black-box: they drive the `tics` binary on temporary directories. Every child runs with a
//! deadline (killed and failed past it, never hung), and those that could grow without bound
//! with a cap on their address space.
//!
//! 1. A recomputed configuration moves *all* its files aside: sessions, curves, episodes.
//! 2. `--plan-out` refuses a path that is neither absent nor a regular file.
//! 3. `tics report` judges a file by what it holds, not by where it lies.
//! 4. One writer per version of a sweep: another version is refused while one runs.
//! 5. A refusal writes nothing.
//! 6. A closed or full stderr never panics, nor stops the work.
//! 7. Inputs that would hang or exhaust memory (a FIFO, huge counts, a huge grid) are refused
//!    up front.

mod common;

use std::os::unix::fs::FileTypeExt;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use common::store::{self, Archive, Done};
use common::{assert_same_rows, hidden_files};

/// Four configurations of 20 sessions, every file kind written.
const TINY: &str = r#"name = "tiny"
seed = 1

[defaults]
sessions = 20
episodes = 60
stable-episodes = 10
record-episodes = true

[[experiment]]
name = "a"
feedback-rate = [1, 0.5]
model = ["FB+PU", "RL+FB"]
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// `tics sweep FILE --out OUT --no-report` in `dir`, which must succeed.
fn sweep(dir: &Path, file: &str, out: &str) -> Done {
    let done = store::run(dir, &["sweep", file, "--out", out, "--no-report"]);
    done.expect(0, &format!("tics sweep {file} --out {out}"));
    done
}

fn mkfifo(path: &Path) {
    let status = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(status.success(), "mkfifo {}", path.display());
}

fn is_fifo(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_fifo())
}

/// `tics ARGS` in `dir` with at most 4 GiB of address space (a runaway allocation fails at
/// once instead of taking the machine's memory), to its end or `deadline`.
fn capped(dir: &Path, args: &[&str], deadline: Duration) -> Done {
    let mut command = store::tics_command(dir, args);
    // SAFETY: setrlimit is async-signal-safe, and the closure touches nothing else.
    unsafe {
        command.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: 4 << 30,
                rlim_max: 4 << 30,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    store::wait(
        store::spawn(command),
        deadline,
        &format!("tics {}", args.join(" ")),
    )
}

/// How many Parquet files are under `out/superseded/`.
fn moved_aside(out: &Path) -> usize {
    store::tree(&out.join("superseded"))
        .keys()
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .count()
}

// 1. -------------------------------------------------------------------------------------

/// Runs `before` into `out`, then `after` (an edit of it that recomputes some configurations),
/// and checks that every file `before` published is in place or under `superseded/`, byte for
/// byte, and that `after`'s results are those of a fresh run.
fn edit_moves_every_file_aside(before: &str, after: &str, recomputed: usize) {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    write(dir, "sweep.toml", before);
    sweep(dir, "sweep.toml", "out");
    let out = dir.join("out");
    let mut archive = Archive::default();
    assert_eq!(archive.record(&out), 12, "4 configurations × 3 kinds");
    write(dir, "sweep.toml", after);
    let rerun = sweep(dir, "sweep.toml", "out");
    assert_eq!(
        archive.lost(&out),
        Vec::<PathBuf>::new(),
        "files of the recomputed configurations overwritten, not moved aside\nstderr: {}",
        rerun.stderr
    );
    // Every file of the recomputed configurations went aside, together.
    assert_eq!(moved_aside(&out), 3 * recomputed, "{}", rerun.stderr);
    write(dir, "fresh.toml", after);
    sweep(dir, "fresh.toml", "fresh");
    assert_eq!(assert_same_rows(&dir.join("fresh"), &out), 12);
}

#[test]
fn d1_changing_sessions_moves_the_old_sessions_curves_and_episodes_aside() {
    edit_moves_every_file_aside(TINY, &TINY.replace("sessions = 20", "sessions = 21"), 4);
}

#[test]
fn d1_a_one_value_edit_moves_the_old_files_of_its_configurations_aside() {
    edit_moves_every_file_aside(
        TINY,
        &TINY.replace("feedback-rate = [1, 0.5]", "feedback-rate = [1, 0.7]"),
        2,
    );
}

#[test]
fn d1_a_map_change_moves_the_old_files_aside() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    let maze = TINY.replace("model = [", "domain = \"maze\"\nmap = \"m.map\"\nmodel = [");
    write(dir, "m.map", "#####\n#..G#\n#####\n");
    write(dir, "sweep.toml", &maze);
    sweep(dir, "sweep.toml", "out");
    let out = dir.join("out");
    let mut archive = Archive::default();
    assert_eq!(archive.record(&out), 12);
    write(dir, "m.map", "######\n#...G#\n######\n");
    let rerun = sweep(dir, "sweep.toml", "out");
    assert_eq!(
        archive.lost(&out),
        Vec::<PathBuf>::new(),
        "{}",
        rerun.stderr
    );
    assert_eq!(moved_aside(&out), 12, "{}", rerun.stderr);
}

// 2. -------------------------------------------------------------------------------------

fn plan_out(dir: &Path, target: &str) -> Done {
    store::wait(
        store::spawn(store::tics_command(
            dir,
            &[
                "sweep",
                "sweep.toml",
                "--plan",
                "--workers",
                "2",
                "--out",
                "out",
                "--plan-out",
                target,
            ],
        )),
        Duration::from_secs(60),
        &format!("--plan-out {target}"),
    )
}

#[test]
fn d2_plan_out_writes_a_new_file_but_refuses_a_fifo_and_a_symlink() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    write(dir, "sweep.toml", TINY);
    // A path that is absent is written, whole.
    plan_out(dir, "plan.json").expect(0, "--plan-out to a new path");
    let plan = std::fs::read_to_string(dir.join("plan.json")).unwrap();
    assert!(plan.trim_start().starts_with('{'), "{plan}");

    mkfifo(&dir.join("plan.fifo"));
    let fifo = plan_out(dir, "plan.fifo");
    fifo.expect(2, "--plan-out to a FIFO");
    assert!(fifo.stderr.contains("plan.fifo"), "{}", fifo.stderr);
    assert!(is_fifo(&dir.join("plan.fifo")), "the FIFO was replaced");

    write(dir, "precious.json", "precious");
    std::os::unix::fs::symlink("precious.json", dir.join("plan.link")).unwrap();
    let link = plan_out(dir, "plan.link");
    link.expect(2, "--plan-out to a symlink");
    assert!(link.stderr.contains("plan.link"), "{}", link.stderr);
    assert!(
        std::fs::symlink_metadata(dir.join("plan.link"))
            .unwrap()
            .file_type()
            .is_symlink(),
        "the symlink was replaced"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("precious.json")).unwrap(),
        "precious"
    );
    assert!(
        !dir.join("out").exists(),
        "--plan wrote the results directory"
    );
}

// 3. -------------------------------------------------------------------------------------

/// The report's CSV of `dir`.
fn report(work: &Path, dir: &str) -> Done {
    store::run(work, &["report", dir, "--format", "csv"])
}

/// Copies `from/relative` to `to/relative`.
fn copy(from: &Path, to: &Path, relative: &str) {
    let target = to.join(relative);
    std::fs::create_dir_all(target.parent().unwrap()).unwrap();
    std::fs::copy(from.join(relative), target).unwrap();
}

#[test]
fn d3_a_pair_copied_from_another_seed_is_not_reported_as_this_seeds() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    write(dir, "one.toml", TINY);
    write(dir, "two.toml", &TINY.replace("seed = 1", "seed = 2"));
    sweep(dir, "one.toml", "one");
    sweep(dir, "two.toml", "two");
    let honest = report(dir, "one");
    honest.expect(0, "report of seed 1");
    let other = report(dir, "two");
    let line_of = |csv: &str| csv.lines().nth(2).unwrap_or_default().to_string();
    assert_ne!(
        line_of(&honest.stdout),
        line_of(&other.stdout),
        "the seeds must give config-0001 other figures for this test to mean anything"
    );
    for relative in [
        "sessions/experiment=a/config-0001.parquet",
        "curves/experiment=a/config-0001.parquet",
    ] {
        copy(&dir.join("two"), &dir.join("one"), relative);
    }
    let mixed = report(dir, "one");
    assert!(
        store::mentions(&mixed.stderr, "config-0001"),
        "the foreign pair is not named\nexit {:?}\nstderr: {}",
        mixed.status,
        mixed.stderr
    );
    match mixed.code() {
        Some(2) => {}
        Some(0) => {
            // Reported without it: every line shown is seed 1's.
            for line in mixed.stdout.lines() {
                assert!(
                    honest.stdout.lines().any(|l| l == line),
                    "a line of seed 2 reported as seed 1's: {line}\nstderr: {}",
                    mixed.stderr
                );
            }
        }
        _ => panic!("exit {:?}: {}", mixed.status, mixed.stderr),
    }
}

#[test]
fn d3_a_file_copied_into_another_experiments_directory_is_no_experiment() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    write(dir, "sweep.toml", TINY);
    sweep(dir, "sweep.toml", "out");
    let out = dir.join("out");
    for kind in ["sessions", "curves"] {
        let to = out.join(format!("{kind}/experiment=zzz"));
        std::fs::create_dir_all(&to).unwrap();
        std::fs::copy(
            out.join(format!("{kind}/experiment=a/config-0000.parquet")),
            to.join("config-0000.parquet"),
        )
        .unwrap();
    }
    let phantom = report(dir, "out");
    assert!(
        !phantom.stdout.lines().any(|l| l.starts_with("zzz,")),
        "a phantom experiment zzz is reported:\n{}",
        phantom.stdout
    );
    assert!(
        phantom.stderr.contains("zzz"),
        "the misplaced file is not named\nexit {:?}\nstderr: {}",
        phantom.status,
        phantom.stderr
    );
    assert!(
        matches!(phantom.code(), Some(0 | 2)),
        "{:?}: {}",
        phantom.status,
        phantom.stderr
    );
}

#[test]
fn d3_without_sweep_toml_two_sweeps_files_do_not_merge_silently() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    write(dir, "alpha.toml", &TINY.replace("\"tiny\"", "\"alpha\""));
    write(
        dir,
        "beta.toml",
        &TINY
            .replace("\"tiny\"", "\"beta\"")
            .replace("name = \"a\"", "name = \"b\""),
    );
    sweep(dir, "alpha.toml", "alpha");
    sweep(dir, "beta.toml", "beta");
    let merged = dir.join("merged");
    for (from, experiment) in [("alpha", "a"), ("beta", "b")] {
        for kind in ["sessions", "curves"] {
            for index in 0..4 {
                copy(
                    &dir.join(from),
                    &merged,
                    &format!("{kind}/experiment={experiment}/config-{index:04}.parquet"),
                );
            }
        }
    }
    let report = report(dir, "merged");
    assert!(
        report.code() == Some(2) || report.stderr.contains("warning"),
        "merged silently: exit {:?}\nstderr: {}",
        report.status,
        report.stderr
    );
    assert!(
        report.stderr.contains("alpha") && report.stderr.contains("beta"),
        "the two sweeps are not named\nexit {:?}\nstderr: {}",
        report.status,
        report.stderr
    );
}

// 4. -------------------------------------------------------------------------------------

/// Long enough on one thread (several seconds) for another process to start while it runs.
const LONG: &str = r#"name = "long"
seed = 4

[defaults]
sessions = 200
episodes = 200
stable-episodes = 10

[[experiment]]
name = "a"
feedback-rate = [1, 0.9, 0.8, 0.7, 0.6, 0.5]
domain = ["sorting", "maze"]
model = ["FB+PU", "RL"]
"#;

#[test]
fn d4_another_version_is_refused_while_one_runs_and_replaces_none_of_its_files() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    write(dir, "first.toml", LONG);
    let second_text = LONG.replace("0.9, 0.8", "0.9, 0.85");
    write(dir, "second.toml", &second_text);
    let out = dir.join("out");
    let args = |file: &'static str| {
        store::tics_command(
            dir,
            &[
                "sweep",
                file,
                "--out",
                "out",
                "--threads",
                "1",
                "--no-report",
            ],
        )
    };
    let mut first = store::spawn(args("first.toml"));
    let pid = first.id().to_string();
    // Once the first has published a file it has surely claimed the directory.
    let deadline = std::time::Instant::now() + store::DEADLINE;
    while store::published(&out).is_empty() {
        assert!(
            first.try_wait().unwrap().is_none(),
            "the first version ended before publishing a file"
        );
        assert!(
            std::time::Instant::now() < deadline,
            "the first version published nothing"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut archive = Archive::default();
    archive.record(&out);
    let second = store::watch(
        store::spawn(args("second.toml")),
        &out,
        &mut archive,
        &mut |_, _| false,
        "the second version",
    )
    .unwrap();
    let first = store::watch(first, &out, &mut archive, &mut |_, _| false, "the first").unwrap();
    first.expect(0, "the first version");
    second.expect(2, "the second version, while the first runs");
    assert!(
        second.stderr.contains(&pid) || second.stderr.contains("running"),
        "the running version is not named: {}",
        second.stderr
    );
    assert_eq!(
        archive.lost(&out),
        Vec::<PathBuf>::new(),
        "{}",
        second.stderr
    );
    assert_eq!(
        std::fs::read_to_string(out.join("sweep.toml")).unwrap(),
        LONG
    );
    // The directory holds the first version's results, as a fresh run of it has them.
    write(dir, "fresh.toml", LONG);
    sweep(dir, "fresh.toml", "fresh");
    // 24 configurations, a sessions and a curves file each.
    assert_eq!(assert_same_rows(&dir.join("fresh"), &out), 48);
}

// 5. -------------------------------------------------------------------------------------

#[test]
fn d5_a_sweep_refused_by_the_memory_estimate_leaves_no_directory() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    write(dir, "sweep.toml", TINY);
    let refused = store::run(
        dir,
        &["sweep", "sweep.toml", "--out", "out", "--threads", "100000"],
    );
    refused.expect(2, "--threads 100000");
    assert!(
        !dir.join("out").exists(),
        "{:?}",
        store::tree(&dir.join("out")).keys()
    );
    // So another sweep may have the directory.
    write(dir, "other.toml", &TINY.replace("\"tiny\"", "\"other\""));
    sweep(dir, "other.toml", "out");
}

#[test]
fn d5_a_run_refused_for_its_sessions_leaves_no_episodes_directory() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    let refused = store::run(
        dir,
        &["run", "--sessions", "4294967295", "--episodes-out", "eps"],
    );
    refused.expect(2, "--sessions 4294967295 --episodes-out");
    assert!(!dir.join("eps").exists());
}

#[test]
fn d5_an_experiment_name_too_long_for_a_file_name_is_refused_before_anything_runs() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    let long = "x".repeat(300);
    write(
        dir,
        "sweep.toml",
        &TINY.replace("name = \"a\"", &format!("name = \"{long}\"")),
    );
    let refused = store::run(dir, &["sweep", "sweep.toml", "--out", "out"]);
    refused.expect(2, "a 300-character experiment name");
    assert!(
        refused.stderr.contains("name") && !refused.stderr.contains("run the same command"),
        "{}",
        refused.stderr
    );
    assert!(
        !dir.join("out").exists(),
        "{:?}",
        store::tree(&dir.join("out")).keys()
    );
}

// 6. -------------------------------------------------------------------------------------

#[test]
fn d6_a_sweep_whose_output_pipe_closes_does_not_panic_and_completes_its_files() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    write(dir, "sweep.toml", TINY);
    sweep(dir, "sweep.toml", "reference");
    // `tics sweep sweep.toml --out out 2>&1 | head -1`.
    let (reader, writer) = std::io::pipe().unwrap();
    let child = store::tics_command(
        dir,
        &["sweep", "sweep.toml", "--out", "out", "--threads", "1"],
    )
    .stdout(writer.try_clone().unwrap())
    .stderr(writer)
    .spawn()
    .unwrap();
    let mut first = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(reader), &mut first).unwrap();
    // The reader is gone: every later write to stdout or stderr fails (EPIPE).
    let done = store::wait(child, store::DEADLINE, "a sweep into a closed pipe");
    assert!(!first.is_empty());
    assert!(
        matches!(done.code(), Some(0 | 1)),
        "exit {:?} with its output closed after {first:?}",
        done.status
    );
    let out = dir.join("out");
    assert_eq!(assert_same_rows(&dir.join("reference"), &out), 12);
    assert!(hidden_files(&out).is_empty(), "{:?}", hidden_files(&out));
}

#[test]
fn d6_an_error_written_to_a_full_stderr_keeps_its_exit_status() {
    let work = tempfile::tempdir().unwrap();
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let child = store::tics_command(work.path(), &["run", "--sessions", "0"])
        .stdout(Stdio::null())
        .stderr(full)
        .spawn()
        .unwrap();
    let done = store::wait(
        child,
        Duration::from_secs(60),
        "tics run --sessions 0 2>/dev/full",
    );
    assert_eq!(done.code(), Some(2), "{:?}", done.status);
}

// 7. -------------------------------------------------------------------------------------

const SHORT: Duration = Duration::from_secs(60);

#[test]
fn d7_a_fifo_as_a_map_or_a_sweep_file_is_refused_not_waited_on() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    mkfifo(&dir.join("m.fifo"));
    let run = capped(
        dir,
        &[
            "run",
            "--domain",
            "maze",
            "--map",
            "m.fifo",
            "--sessions",
            "2",
        ],
        SHORT,
    );
    run.expect(2, "--map FIFO");
    assert!(run.stderr.contains("m.fifo"), "{}", run.stderr);

    write(
        dir,
        "sweep.toml",
        &TINY.replace(
            "model = [",
            "domain = \"maze\"\nmap = \"m.fifo\"\nmodel = [",
        ),
    );
    let sweep = capped(dir, &["sweep", "sweep.toml", "--out", "out"], SHORT);
    sweep.expect(2, "a sweep whose map is a FIFO");
    assert!(sweep.stderr.contains("m.fifo"), "{}", sweep.stderr);
    assert!(!dir.join("out").exists());

    mkfifo(&dir.join("s.fifo"));
    let file = capped(dir, &["sweep", "s.fifo", "--out", "out"], SHORT);
    file.expect(2, "a sweep file that is a FIFO");
    assert!(file.stderr.contains("s.fifo"), "{}", file.stderr);
    assert!(is_fifo(&dir.join("m.fifo")) && is_fifo(&dir.join("s.fifo")));
}

#[test]
fn d7_counts_from_flags_are_bounded_with_a_message() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    write(dir, "sweep.toml", TINY);
    let workers = capped(
        dir,
        &[
            "sweep",
            "sweep.toml",
            "--plan",
            "--workers",
            "4294967295",
            "--out",
            "out",
        ],
        SHORT,
    );
    workers.expect(2, "--workers 4294967295");
    assert!(workers.stderr.contains("workers"), "{}", workers.stderr);
    assert!(!dir.join("out").exists());

    let runs = capped(dir, &["bench", "--runs", "4294967295"], SHORT);
    runs.expect(2, "bench --runs 4294967295");
    assert!(runs.stderr.contains("runs"), "{}", runs.stderr);
}

#[test]
fn d7_a_grid_of_a_trillion_points_is_refused_up_front_with_its_count() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    // Six lists of 100 values: 10^12 points.
    let values: Vec<String> = (1..=100)
        .map(|i| format!("{}", i as f64 / 1000.0))
        .collect();
    let list = format!("[{}]", values.join(", "));
    let keys = [
        "instruction-rate",
        "instruction-error",
        "feedback-rate",
        "feedback-error",
        "gamma",
        "alpha",
    ];
    let mut text = String::from(
        "name = \"huge\"\nseed = 1\n\n[[experiment]]\nname = \"a\"\nmodel = \"RL+FB+PU\"\n",
    );
    for key in keys {
        text.push_str(&format!("{key} = {list}\n"));
    }
    write(dir, "huge.toml", &text);
    let refused = capped(dir, &["sweep", "huge.toml", "--out", "out"], SHORT);
    refused.expect(2, "a 10^12-point sweep");
    let digits: String = refused
        .stderr
        .chars()
        .filter(|c| !matches!(c, ',' | '_' | ' ' | '\u{2009}' | '\u{202f}'))
        .collect();
    assert!(
        digits.contains("1000000000000") || digits.contains("10^12") || digits.contains("1e12"),
        "the point count is not given: {}",
        refused.stderr
    );
    assert!(!dir.join("out").exists());
}
