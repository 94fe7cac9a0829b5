//! Faults: a sweep killed with SIGKILL at several moments, stopped with
//! Ctrl-C, or failing to write, keeps every result it published valid, and a rerun finishes
//! with the rows of an uninterrupted run and no temporary file left.

mod common;

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use common::{assert_same_rows, command, dataset_files, hidden_files, rows, succeeded, tics};

/// Six configurations of 40 sessions × 100 episodes on one thread: long enough (a second or
/// so) for the kills below to land while files are being computed and written.
const SWEEP: &str = r#"
name = "faults"
seed = 3
[defaults]
sessions = 40
episodes = 100
stable-episodes = 10
[[experiment]]
name = "a"
domain = ["sorting", "maze"]
model = ["FB+PU", "RL"]
[[experiment]]
name = "b"
model = ["RL+FB+RU", "FB"]
"#;

/// A part of a test that cannot run here: said on stderr, and a failure under CI (`CI` set and
/// neither empty, `0` nor `false`), where every part must run.
fn skipped(what: &str) {
    let ci = std::env::var("CI").unwrap_or_default();
    assert!(
        ["", "0", "false"].contains(&ci.as_str()),
        "{what}; CI is set, so this is a failure, not a skip"
    );
    eprintln!("SKIPPED: {what}");
}

fn start(dir: &Path, out: &str) -> Child {
    command(
        dir,
        &["sweep", "sweep.toml", "--out", out, "--threads", "1"],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap()
}

fn reference(work: &Path) {
    std::fs::write(work.join("sweep.toml"), SWEEP).unwrap();
    succeeded(&tics(
        work,
        &["sweep", "sweep.toml", "--out", "full", "--threads", "1"],
    ));
}

#[test]
fn sigkill_at_several_moments_then_rerun_gives_the_uninterrupted_rows() {
    let work = tempfile::tempdir().unwrap();
    reference(work.path());
    // A fixed set of moments, from during the claim to near the end; each directory is
    // killed once, and the last one twice (its rerun is killed too) before it is finished.
    let delays = [[5, 0], [60, 0], [200, 0], [450, 0], [150, 300]];
    for (n, kills) in delays.iter().enumerate() {
        let out = format!("killed-{n}");
        for &ms in kills.iter().filter(|&&ms| ms > 0) {
            let mut child = start(work.path(), &out);
            std::thread::sleep(Duration::from_millis(ms));
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            let dir = work.path().join(&out);
            let published = if dir.is_dir() {
                dataset_files(&dir).len()
            } else {
                0
            };
            eprintln!("{out}: killed after {ms} ms with {published} files published");
            // Whatever is published is complete: every file reads.
            if dir.is_dir() {
                for f in dataset_files(&dir) {
                    rows(&dir.join(f));
                }
            }
        }
        let rerun = succeeded(&tics(
            work.path(),
            &["sweep", "sweep.toml", "--out", &out, "--threads", "1"],
        ));
        let dir = work.path().join(&out);
        assert_eq!(
            assert_same_rows(&work.path().join("full"), &dir),
            12,
            "{rerun}"
        );
        assert!(
            hidden_files(&dir).is_empty(),
            "{out}: {:?}",
            hidden_files(&dir)
        );
    }
}

#[test]
fn ctrl_c_stops_says_what_was_kept_and_the_rerun_finishes() {
    let work = tempfile::tempdir().unwrap();
    reference(work.path());
    let child = start(work.path(), "stopped");
    // Wait until the first configuration is published, then press Ctrl-C.
    let first = work
        .path()
        .join("stopped/sessions/experiment=a/config-0000.parquet");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !first.exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    let pressed = Instant::now();
    let status = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    eprintln!("stopped {:?} after Ctrl-C", pressed.elapsed());
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        skipped("the Ctrl-C assertions: the sweep had finished before Ctrl-C reached it");
    } else {
        assert_eq!(out.status.code(), Some(130), "{stderr}");
        assert!(stderr.contains("interrupted"), "{stderr}");
        assert!(stderr.contains("a/config-0000"), "{stderr}");
    }
    let dir = work.path().join("stopped");
    assert!(hidden_files(&dir).is_empty(), "{:?}", hidden_files(&dir));
    for f in dataset_files(&dir) {
        assert_eq!(
            rows(&dir.join(&f)),
            rows(&work.path().join("full").join(&f))
        );
    }
    succeeded(&tics(
        work.path(),
        &["sweep", "sweep.toml", "--out", "stopped"],
    ));
    assert_eq!(assert_same_rows(&work.path().join("full"), &dir), 12);
}

/// Unmounts a tmpfs when the test ends, however it ends.
struct Mount(std::path::PathBuf);

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_fails_the_configuration_naming_the_file_and_keeps_the_rest() {
    let work = tempfile::tempdir().unwrap();
    reference(work.path());
    // The directory is claimed for the sweep, then experiment `b`'s curves partition is a
    // tiny tmpfs filled up: experiment `a` is written, `b`'s first configuration cannot be.
    let out = work.path().join("full-disk");
    let partition = out.join("curves/experiment=b");
    std::fs::create_dir_all(&partition).unwrap();
    std::fs::write(out.join("sweep.toml"), SWEEP).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=8k", "tmpfs"])
        .arg(&partition)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        skipped("the full-disk test: cannot mount a tmpfs here (needs root with CAP_SYS_ADMIN)");
        return;
    }
    let mount = Mount(partition.clone());
    let filler = std::fs::write(partition.join("filler"), vec![0u8; 1 << 20]);
    assert!(filler.is_err(), "an 8 KiB tmpfs took 1 MiB");
    let failed = tics(
        work.path(),
        &[
            "sweep",
            "sweep.toml",
            "--out",
            "full-disk",
            "--threads",
            "1",
        ],
    );
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert_eq!(failed.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("curves/experiment=b/config-0004.parquet"),
        "{stderr}"
    );
    assert!(stderr.contains("4 of 6 configurations"), "{stderr}");
    // Experiment `a` is complete and right, and nothing half-written is left.
    for f in dataset_files(&out)
        .iter()
        .filter(|f| f.to_string_lossy().contains("experiment=a"))
    {
        assert_eq!(rows(&out.join(f)), rows(&work.path().join("full").join(f)));
    }
    assert_eq!(
        dataset_files(&out)
            .iter()
            .filter(|f| f.to_string_lossy().contains("experiment=a"))
            .count(),
        8
    );
    assert!(hidden_files(&out).is_empty(), "{:?}", hidden_files(&out));
    std::fs::remove_file(partition.join("filler")).unwrap();
    drop(mount);
    succeeded(&tics(
        work.path(),
        &["sweep", "sweep.toml", "--out", "full-disk"],
    ));
    assert_eq!(assert_same_rows(&work.path().join("full"), &out), 12);
}
