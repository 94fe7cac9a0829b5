//! Helpers of the results-directory tests (`tests/store_model.rs`, `tests/store_defects.rs`):
//! `tics` run with a deadline (a hung child is killed and the test fails, never hangs), the
//! bytes of every published file, and the check that none of them is ever lost (README
//! "The results directory": files are moved to `DIR/superseded/`, never deleted).

use std::collections::{BTreeMap, BTreeSet, HashSet};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Long enough for any `tics` these tests start on two shared cores, short enough that a
/// hung one fails the test within minutes.
pub const DEADLINE: Duration = Duration::from_secs(120);

/// What a finished `tics` said.
#[derive(Debug)]
pub struct Done {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

impl Done {
    /// The exit code; `None` when a signal ended the process.
    pub fn code(&self) -> Option<i32> {
        self.status.code()
    }

    /// Panics, showing stderr, unless the exit code is `code`.
    #[track_caller]
    pub fn expect(&self, code: i32, what: &str) -> &Self {
        assert_eq!(
            self.code(),
            Some(code),
            "{what}: exit {:?}\nstderr: {}",
            self.status,
            self.stderr
        );
        self
    }
}

/// The `tics` binary with `args`, run in `dir`, with nothing on stdin.
pub fn tics_command(dir: &Path, args: &[&str]) -> Command {
    let mut command = super::command(dir, args);
    command.stdin(Stdio::null());
    command
}

/// Starts `command` with its stdout and stderr captured.
pub fn spawn(mut command: Command) -> Child {
    command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting tics")
}

/// Reads a child's pipe to its end on a thread of its own, so that a full pipe never blocks
/// the child while it is waited for.
fn drain(pipe: Option<impl Read + Send + 'static>) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut bytes = Vec::new();
        if let Some(mut pipe) = pipe {
            let _ = pipe.read_to_end(&mut bytes);
        }
        bytes
    })
}

/// Waits for `child` up to `deadline`; past it, kills it and panics naming `what`.
#[track_caller]
pub fn wait(mut child: Child, deadline: Duration, what: &str) -> Done {
    let stdout = drain(child.stdout.take());
    let stderr = drain(child.stderr.take());
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("waiting for tics") {
            break Some(status);
        }
        if start.elapsed() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let text = |h: std::thread::JoinHandle<Vec<u8>>| {
        String::from_utf8_lossy(&h.join().unwrap_or_default()).into_owned()
    };
    let (stdout, stderr) = (text(stdout), text(stderr));
    match status {
        Some(status) => Done {
            status,
            stdout,
            stderr,
        },
        None => panic!("{what}: still running after {deadline:?}, killed\nstderr: {stderr}"),
    }
}

/// `tics ARGS` in `dir`, to its end or [`DEADLINE`].
#[track_caller]
pub fn run(dir: &Path, args: &[&str]) -> Done {
    wait(
        spawn(tics_command(dir, args)),
        DEADLINE,
        &format!("tics {}", args.join(" ")),
    )
}

/// Every regular file under `root` (hidden ones too), by path relative to `root`, with its
/// bytes; empty when `root` does not exist.
pub fn tree(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if kind.is_dir() {
                stack.push(path);
            } else if kind.is_file() {
                // A file moved aside between the listing and the read is not an error.
                if let Ok(bytes) = std::fs::read(&path) {
                    let relative = path.strip_prefix(root).unwrap_or(&path).to_path_buf();
                    out.insert(relative, bytes);
                }
            }
        }
    }
    out
}

/// The datasets a results directory publishes into (README "The results directory").
pub const DATASETS: [&str; 3] = ["sessions", "curves", "episodes"];

/// The published files of `root`: every `*.parquet` not hidden (not a writer's temporary)
/// under `sessions/`, `curves/` and `episodes/`, with its bytes.
pub fn published(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    tree(root)
        .into_iter()
        .filter(|(path, _)| {
            let name = path.file_name().unwrap_or_default().to_string_lossy();
            DATASETS.iter().any(|d| path.starts_with(d))
                && name.ends_with(".parquet")
                && !name.starts_with('.')
        })
        .collect()
}

/// The bytes of every file under `root/superseded/`.
pub fn superseded(root: &Path) -> HashSet<Vec<u8>> {
    tree(&root.join("superseded")).into_values().collect()
}

/// Every file ever seen published in one results directory, by path and bytes.
#[derive(Default)]
pub struct Archive {
    seen: BTreeSet<(PathBuf, Vec<u8>)>,
}

impl Archive {
    /// Records what `root` publishes now; returns how many of its files are new.
    pub fn record(&mut self, root: &Path) -> usize {
        published(root)
            .into_iter()
            .filter(|entry| self.seen.insert(entry.clone()))
            .count()
    }

    /// Forgets what was at `path` now: the test itself replaced it.
    pub fn forget(&mut self, root: &Path, path: &Path) {
        if let Ok(bytes) = std::fs::read(root.join(path)) {
            self.seen.remove(&(path.to_path_buf(), bytes));
        }
    }

    /// How many files were ever seen.
    pub fn len(&self) -> usize {
        self.seen.len()
    }

    /// The files seen once that are neither at their place with the same bytes nor, byte for
    /// byte, anywhere under `root/superseded/`.
    pub fn lost(&self, root: &Path) -> Vec<PathBuf> {
        let here = published(root);
        let aside = superseded(root);
        self.seen
            .iter()
            .filter(|(path, bytes)| here.get(path) != Some(bytes) && !aside.contains(bytes))
            .map(|(path, _)| path.clone())
            .collect()
    }
}

/// Waits for `child` while recording, every few milliseconds, what `root` publishes (a file
/// replaced while the child runs is then seen, not only the last one); `stop` is asked after
/// each look, with how many new files the child published so far, whether to kill it
/// (SIGKILL) now. Returns the child's end, or `None` when it was killed.
#[track_caller]
pub fn watch(
    mut child: Child,
    root: &Path,
    archive: &mut Archive,
    stop: &mut dyn FnMut(usize, Duration) -> bool,
    what: &str,
) -> Option<Done> {
    let stdout = drain(child.stdout.take());
    let stderr = drain(child.stderr.take());
    let start = Instant::now();
    let mut new = 0;
    let status = loop {
        new += archive.record(root);
        if let Some(status) = child.try_wait().expect("waiting for tics") {
            break Some(status);
        }
        if stop(new, start.elapsed()) {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        assert!(
            start.elapsed() < DEADLINE,
            "{what}: still running after {DEADLINE:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    archive.record(root);
    let text = |h: std::thread::JoinHandle<Vec<u8>>| {
        String::from_utf8_lossy(&h.join().unwrap_or_default()).into_owned()
    };
    let (stdout, stderr) = (text(stdout), text(stderr));
    status.map(|status| Done {
        status,
        stdout,
        stderr,
    })
}

/// Lists the configurations `text` names as `EXPERIMENT/config-XXXX` (how `tics` names a
/// configuration in its messages), among `known`.
pub fn named_configs<'a>(text: &str, known: &'a [String]) -> Vec<&'a String> {
    known.iter().filter(|name| mentions(text, name)).collect()
}

/// Whether `text` holds `word` not followed by another digit (`a/config-0001`, not
/// `a/config-00012`).
pub fn mentions(text: &str, word: &str) -> bool {
    text.match_indices(word).any(|(at, _)| {
        !text[at + word.len()..]
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_digit())
    })
}
