//! A model-based test of the results directory (sweeps/README.md "The results directory"):
//! random sequences of what users do to one directory — run the sweep, SIGKILL it at a random
//! moment, edit it, run a shard or a session range, run another version of it at the same
//! time, copy a foreign or truncated file in — each followed by two checks of what `tics`
//! left there. Black-box: it drives the `tics` binary and reads files and reports only.
//!
//! **The model** is the smallest state that says what the directory should show:
//! * the sweep file as it now stands ([`Spec`]: sessions, each experiment's values, comments),
//!   and every text ever given to `tics` (the directory's `sweep.toml` must be one of them);
//! * for any sweep text, its *reference*: a fresh, uninterrupted run into a directory of its
//!   own, with its report (computed once per text, comments aside);
//! * the *archive*: every Parquet file ever seen published under `sessions/`, `curves/`,
//!   `episodes/`, by path and bytes (looked at after each operation, and every few
//!   milliseconds while a `tics` it started runs). Files the test itself overwrites are
//!   forgotten.
//!
//! **The operations** ([`Op`]): a run, a shard and a session range (one half of a
//! configuration's sessions, so that parts never overlap) must exit 0; a run to kill is
//! SIGKILLed once it has published k new files, or after a delay (if it ends first, it must
//! have exited 0); two versions at once — this one and an edit of it, started 0 to 400 ms
//! apart — must each exit 0 or 2, not both 2, and the directory's `sweep.toml` then says
//! which is the sweep as it stands; an edit changes the sweep file alone; a foreign pair
//! (the same sweep with seed 2) is copied over a configuration's files or into a phantom
//! experiment's directory, a truncated file over a configuration's.
//!
//! It needs no model of which configurations are complete: that is what `tics` is asked.
//! Each report is judged against the directory's own version of the sweep (its
//! `sweep.toml`: an edit not yet run changes nothing there). After each operation:
//! * (a) `tics report DIR --format csv` either exits 2 naming a file (`….parquet`; or
//!   naming none, when no configuration has a whole sessions file), or exits 0 with exactly
//!   the report of the reference restricted to the configurations its stderr does not name
//!   (`EXPERIMENT/config-XXXX`): whatever it shows is right, whatever it leaves out it says;
//! * (b) every archived file is at its place with its bytes, or byte for byte under
//!   `DIR/superseded/`.
//!
//! At the end a plain run completes the directory: it exits 0, its report equals the
//! reference's with no warning, (b) holds, and no temporary file is left.
//!
//! `TICS_MODEL_CASES` sets the number of sequences (default 12, about half a minute),
//! `TICS_MODEL_SHRINK` the shrinking steps after a failure (default 0: each step reruns a
//! sequence); `TICS_MODEL_KEEP_GOING=1` notes each failure and goes on, to list every kind
//! found. Run with `--nocapture` to see the operations executed and what each check found.

mod common;

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use common::store::{self, Archive, Done};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};

/// The experiments a sweep can hold: the first two always, the others once appended.
/// (name, swept key, the values it may take, models, domains.)
type Pool = (
    &'static str,
    &'static str,
    &'static [&'static str],
    &'static str,
    &'static str,
);
const POOL: [Pool; 4] = [
    (
        "a",
        "feedback-rate",
        &["1", "0.8"],
        r#"["FB+PU", "RL"]"#,
        r#"["sorting", "maze"]"#,
    ),
    (
        "b",
        "instruction-rate",
        &["1", "0.5", "0.3"],
        // RL ignores the instruction rate: its points are one configuration (and the same as
        // a's sorting RL), written under each.
        r#"["FB+PU", "RL"]"#,
        r#""sorting""#,
    ),
    (
        "c",
        "feedback-error",
        &["0", "0.2"],
        r#"["FB"]"#,
        r#""sorting""#,
    ),
    (
        "d",
        "instruction-error",
        &["0", "0.3"],
        r#"["RL+PU"]"#,
        r#""maze""#,
    ),
];

/// The values of `sessions` an edit chooses from.
const SESSIONS: [u32; 3] = [16, 20, 24];

/// A sweep file, as the model holds it.
#[derive(Clone, Debug, PartialEq)]
struct Spec {
    sessions: u32,
    /// Per experiment present (a prefix of [`POOL`]): the indices of its values.
    values: Vec<Vec<usize>>,
    /// Comment lines, each before the experiment of its index (or at the end).
    comments: Vec<(usize, u32)>,
}

impl Spec {
    fn new() -> Spec {
        Spec {
            sessions: SESSIONS[0],
            values: vec![vec![0], vec![0, 1]],
            comments: Vec::new(),
        }
    }

    fn text(&self) -> String {
        let mut text = format!(
            "name = \"model\"\nseed = 1\n\n[defaults]\nsessions = {}\nepisodes = 60\nstable-episodes = 10\n",
            self.sessions
        );
        let comments = |text: &mut String, at: usize| {
            for (_, n) in self.comments.iter().filter(|(i, _)| *i == at) {
                text.push_str(&format!("# note {n}: nothing to run\n"));
            }
        };
        for (i, values) in self.values.iter().enumerate() {
            comments(&mut text, i);
            let (name, key, all, models, domains) = POOL[i];
            let list: Vec<&str> = values.iter().map(|&v| all[v]).collect();
            text.push_str(&format!(
                "\n[[experiment]]\nname = \"{name}\"\n{key} = [{}]\ndomain = {domains}\nmodel = {models}\n",
                list.join(", ")
            ));
        }
        comments(&mut text, self.values.len());
        text
    }

    /// How many points the grid has (at most 18, so that a message listing the missing
    /// configurations lists them all).
    fn points(&self) -> usize {
        let items = |list: &str| list.matches('"').count() / 2;
        self.values
            .iter()
            .enumerate()
            .map(|(i, v)| v.len() * items(POOL[i].3) * items(POOL[i].4))
            .sum()
    }

    /// Applies an edit; `false` when it changes nothing (a value already in its list, no
    /// experiment left to append).
    fn edit(&mut self, edit: &Edit) -> bool {
        match *edit {
            Edit::Sessions(to) => {
                let to = SESSIONS[to % SESSIONS.len()];
                std::mem::replace(&mut self.sessions, to) != to
            }
            Edit::Value { exp, slot, to } => {
                let exp = exp % self.values.len();
                let all = POOL[exp].2;
                let to = to % all.len();
                let values = &mut self.values[exp];
                let slot = slot % (values.len() + 1);
                if values.contains(&to) {
                    false
                } else if slot == values.len() {
                    values.push(to); // an appended value
                    true
                } else {
                    values[slot] = to;
                    true
                }
            }
            Edit::Comment(at) => {
                let n = self.comments.len() as u32;
                self.comments.push((at % (self.values.len() + 1), n));
                true
            }
            Edit::Append => {
                let n = self.values.len();
                if n == POOL.len() {
                    return false;
                }
                self.values.push(vec![0, 1]);
                true
            }
        }
    }
}

#[derive(Clone, Debug)]
enum Edit {
    Sessions(usize),
    Value { exp: usize, slot: usize, to: usize },
    Comment(usize),
    Append,
}

/// When a run is killed.
#[derive(Clone, Copy, Debug)]
enum KillAt {
    /// Once this many new files are published (0: while it starts).
    Files(usize),
    Millis(u64),
}

#[derive(Clone, Debug)]
enum Op {
    Run,
    Kill(KillAt),
    Edit(Edit),
    Shard {
        k: u32,
        n: u32,
    },
    Range {
        config: usize,
        second_half: bool,
    },
    /// Another version (this one with `edit`) started `delay_ms` after this one, into the
    /// same directory.
    Concurrent {
        edit: Edit,
        delay_ms: u64,
    },
    /// A configuration's files from the same sweep with another seed, copied over its own
    /// (or into a phantom experiment's directory).
    Foreign {
        config: usize,
        phantom: bool,
    },
    /// The first half of a configuration's sessions (or curves) file, over its own.
    Truncated {
        config: usize,
        curves: bool,
    },
}

fn edit_strategy() -> impl Strategy<Value = Edit> {
    prop_oneof![
        2 => (0..SESSIONS.len()).prop_map(Edit::Sessions),
        4 => (0..4usize, 0..4usize, 0..4usize)
            .prop_map(|(exp, slot, to)| Edit::Value { exp, slot, to }),
        1 => (0..4usize).prop_map(Edit::Comment),
        2 => Just(Edit::Append),
    ]
}

fn op_strategy() -> impl Strategy<Value = Op> {
    prop_oneof![
        3 => Just(Op::Run),
        2 => (0..4usize).prop_map(|k| Op::Kill(KillAt::Files(k))),
        1 => (0..300u64).prop_map(|ms| Op::Kill(KillAt::Millis(ms))),
        4 => edit_strategy().prop_map(Op::Edit),
        2 => (2..=3u32).prop_flat_map(|n| (1..=n).prop_map(move |k| Op::Shard { k, n })),
        2 => (0..20usize, any::<bool>())
            .prop_map(|(config, second_half)| Op::Range { config, second_half }),
        2 => (edit_strategy(), 0..400u64)
            .prop_map(|(edit, delay_ms)| Op::Concurrent { edit, delay_ms }),
        1 => (0..20usize, any::<bool>())
            .prop_map(|(config, phantom)| Op::Foreign { config, phantom }),
        1 => (0..20usize, any::<bool>())
            .prop_map(|(config, curves)| Op::Truncated { config, curves }),
    ]
}

/// What was executed and found, over every sequence.
static COUNTS: Mutex<BTreeMap<String, usize>> = Mutex::new(BTreeMap::new());

fn count(what: impl Into<String>) {
    *COUNTS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .entry(what.into())
        .or_default() += 1;
}

/// A fresh, uninterrupted run of one sweep text, and what is read from it.
struct Reference {
    dir: PathBuf,
    /// `EXPERIMENT/config-XXXX` of every configuration, in the directory's order.
    configs: Vec<String>,
    /// `tics report --format csv`.
    report: String,
}

/// References and restricted reports, shared by every sequence (they depend on the text
/// alone, comments aside).
struct References {
    root: tempfile::TempDir,
    by_text: HashMap<String, Reference>,
    subsets: HashMap<(String, Vec<String>), Result<String, String>>,
}

/// The text without its comment lines: what the results depend on.
fn uncommented(text: &str) -> String {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .collect::<Vec<_>>()
        .join("\n")
}

impl References {
    fn new() -> References {
        References {
            root: tempfile::tempdir().unwrap(),
            by_text: HashMap::new(),
            subsets: HashMap::new(),
        }
    }

    fn of(&mut self, text: &str) -> Result<&Reference, String> {
        let key = uncommented(text);
        if !self.by_text.contains_key(&key) {
            let n = self.by_text.len();
            let file = self.root.path().join(format!("ref-{n}.toml"));
            std::fs::write(&file, text).unwrap();
            let dir = self.root.path().join(format!("ref-{n}"));
            let file_arg = file.to_string_lossy().into_owned();
            let dir_arg = dir.to_string_lossy().into_owned();
            let done = store::run(
                self.root.path(),
                &["sweep", &file_arg, "--out", &dir_arg, "--no-report"],
            );
            if done.code() != Some(0) {
                return Err(format!("the reference run failed: {}", done.stderr));
            }
            let report = store::run(self.root.path(), &["report", &dir_arg, "--format", "csv"]);
            if report.code() != Some(0) {
                return Err(format!("the reference report failed: {}", report.stderr));
            }
            let configs = store::published(&dir)
                .keys()
                .filter(|p| p.starts_with("sessions"))
                .map(|p| config_name(p))
                .collect();
            self.by_text.insert(
                key.clone(),
                Reference {
                    dir,
                    configs,
                    report: report.stdout,
                },
            );
        }
        Ok(&self.by_text[&key])
    }

    /// The report of `text`'s reference restricted to `present` (a copy of its files of
    /// those configurations), or the reason it fails.
    fn subset(&mut self, text: &str, present: &[String]) -> Result<String, String> {
        let reference = self.of(text)?;
        if present.len() == reference.configs.len() {
            return Ok(reference.report.clone());
        }
        let from = reference.dir.clone();
        let key = (uncommented(text), present.to_vec());
        if let Some(known) = self.subsets.get(&key) {
            return known.clone();
        }
        let n = self.subsets.len();
        let dir = self.root.path().join(format!("subset-{n}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(from.join("sweep.toml"), dir.join("sweep.toml")).unwrap();
        for path in store::published(&from).keys() {
            if present.contains(&config_name(path)) {
                let to = dir.join(path);
                std::fs::create_dir_all(to.parent().unwrap()).unwrap();
                std::fs::copy(from.join(path), to).unwrap();
            }
        }
        let dir_arg = dir.to_string_lossy().into_owned();
        let done = store::run(self.root.path(), &["report", &dir_arg, "--format", "csv"]);
        let result = match done.code() {
            Some(0) => Ok(done.stdout),
            _ => Err(done.stderr),
        };
        self.subsets.insert(key, result.clone());
        result
    }
}

/// `a/config-0003` for `sessions/experiment=a/config-0003.parquet` (or a part of it).
fn config_name(path: &Path) -> String {
    let experiment = path
        .parent()
        .and_then(|p| p.file_name())
        .map(|n| {
            n.to_string_lossy()
                .trim_start_matches("experiment=")
                .to_string()
        })
        .unwrap_or_default();
    let name = path.file_name().unwrap().to_string_lossy();
    format!(
        "{experiment}/{}",
        &name[..name.find('.').unwrap_or(name.len())]
    )
}

/// One sequence's directory and model.
struct Model<'r> {
    work: tempfile::TempDir,
    spec: Spec,
    /// Every sweep text given to `tics` for the directory.
    texts: HashSet<String>,
    archive: Archive,
    refs: &'r mut References,
    log: Vec<String>,
}

const OUT: &str = "out";

impl<'r> Model<'r> {
    fn new(refs: &'r mut References) -> Model<'r> {
        let model = Model {
            work: tempfile::tempdir().unwrap(),
            spec: Spec::new(),
            texts: HashSet::new(),
            archive: Archive::default(),
            refs,
            log: Vec::new(),
        };
        model.save();
        model
    }

    fn out(&self) -> PathBuf {
        self.work.path().join(OUT)
    }

    fn save(&self) {
        std::fs::write(self.work.path().join("sweep.toml"), self.spec.text()).unwrap();
    }

    fn sweep(&mut self, file: &str, extra: &[&str]) -> std::process::Command {
        let text = std::fs::read_to_string(self.work.path().join(file)).unwrap();
        self.texts.insert(text);
        let mut args = vec!["sweep", file, "--out", OUT, "--threads", "1", "--no-report"];
        args.extend_from_slice(extra);
        store::tics_command(self.work.path(), &args)
    }

    /// Runs `command` to its end, watching what it publishes.
    fn finish(&mut self, command: std::process::Command, what: &str) -> Done {
        let out = self.out();
        store::watch(
            store::spawn(command),
            &out,
            &mut self.archive,
            &mut |_, _| false,
            what,
        )
        .expect("not killed")
    }

    fn expect_success(done: &Done, what: &str) -> Result<(), String> {
        match done.code() {
            Some(0) => Ok(()),
            _ => Err(format!("{what}: exit {:?}\n{}", done.status, done.stderr)),
        }
    }

    fn execute(&mut self, op: &Op) -> Result<(), String> {
        self.log.push(format!("{op:?}"));
        match op {
            Op::Run => {
                count("op: run");
                let command = self.sweep("sweep.toml", &[]);
                let done = self.finish(command, "run");
                Self::expect_success(&done, "run")?;
            }
            Op::Kill(at) => {
                let command = self.sweep("sweep.toml", &[]);
                let out = self.out();
                let at = *at;
                let killed = store::watch(
                    store::spawn(command),
                    &out,
                    &mut self.archive,
                    &mut |new, elapsed| match at {
                        KillAt::Files(k) => new >= k,
                        KillAt::Millis(ms) => elapsed >= Duration::from_millis(ms),
                    },
                    "run to kill",
                );
                match killed {
                    None => count("op: run, SIGKILLed"),
                    Some(done) => {
                        count("op: run to kill, finished first");
                        Self::expect_success(&done, "run to kill")?;
                    }
                }
            }
            Op::Edit(edit) => {
                if self.spec.edit(edit) {
                    count(format!("op: edit {}", edit_kind(edit)));
                    self.save();
                } else {
                    count("op: edit, no change");
                }
            }
            Op::Shard { k, n } => {
                count("op: shard");
                let shard = format!("{k}/{n}");
                let command = self.sweep("sweep.toml", &["--shard", &shard]);
                let done = self.finish(command, "shard");
                Self::expect_success(&done, "shard")?;
            }
            Op::Range {
                config,
                second_half,
            } => {
                count("op: session range");
                let index = (config % self.spec.points()).to_string();
                let (s, half) = (self.spec.sessions, self.spec.sessions / 2);
                let range = if *second_half {
                    format!("{half}..{s}")
                } else {
                    format!("0..{half}")
                };
                let command = self.sweep(
                    "sweep.toml",
                    &["--configs", &index, "--session-range", &range],
                );
                let done = self.finish(command, "session range");
                Self::expect_success(&done, "session range")?;
            }
            Op::Concurrent { edit, delay_ms } => self.concurrent(edit, *delay_ms)?,
            Op::Foreign { config, phantom } => self.foreign(*config, *phantom)?,
            Op::Truncated { config, curves } => self.truncated(*config, *curves)?,
        }
        self.check()
    }

    /// This version and another, started `delay_ms` apart into the directory: each is done
    /// or refused (exit 2), not both refused; the directory then holds one of them.
    fn concurrent(&mut self, edit: &Edit, delay_ms: u64) -> Result<(), String> {
        let mut other = self.spec.clone();
        if !other.edit(edit) {
            other.edit(&Edit::Comment(0));
        }
        std::fs::write(self.work.path().join("other.toml"), other.text()).unwrap();
        let first = store::spawn(self.sweep("sweep.toml", &[]));
        std::thread::sleep(Duration::from_millis(delay_ms));
        let command = self.sweep("other.toml", &[]);
        let second = self.finish(command, "the other version");
        let out = self.out();
        let first = store::watch(
            first,
            &out,
            &mut self.archive,
            &mut |_, _| false,
            "the first",
        )
        .expect("not killed");
        let codes = (first.code(), second.code());
        count(format!("op: two versions at once, exits {codes:?}"));
        match codes {
            (Some(0 | 2), Some(0 | 2)) if codes != (Some(2), Some(2)) => {}
            _ => {
                return Err(format!(
                    "two versions at once: exits {codes:?}\nfirst: {}\nsecond: {}",
                    first.stderr, second.stderr
                ))
            }
        }
        // Whichever the directory now holds is the sweep as it stands.
        if std::fs::read_to_string(out.join("sweep.toml")).ok() == Some(other.text()) {
            self.spec = other;
            self.save();
        }
        Ok(())
    }

    /// The text of the directory's `sweep.toml`, when it has one.
    fn manifest(&self) -> Option<String> {
        std::fs::read_to_string(self.out().join("sweep.toml")).ok()
    }

    /// Writes `bytes` at `relative` in the directory, forgetting what was there.
    fn plant(&mut self, relative: &Path, bytes: &[u8]) {
        let out = self.out();
        self.archive.forget(&out, relative);
        std::fs::create_dir_all(out.join(relative).parent().unwrap()).unwrap();
        std::fs::write(out.join(relative), bytes).unwrap();
    }

    fn foreign(&mut self, config: usize, phantom: bool) -> Result<(), String> {
        let Some(text) = self.manifest() else {
            count("op: foreign file, skipped (no directory yet)");
            return Ok(());
        };
        let foreign = text.replacen("seed = 1\n", "seed = 2\n", 1);
        let reference = self.refs.of(&foreign)?;
        let name = reference.configs[config % reference.configs.len()].clone();
        let files: Vec<(PathBuf, Vec<u8>)> = store::published(&reference.dir)
            .into_iter()
            .filter(|(p, _)| config_name(p) == name)
            .collect();
        for (path, bytes) in files {
            let path = if phantom {
                let experiment = name.split('/').next().unwrap();
                PathBuf::from(
                    path.to_string_lossy()
                        .replace(&format!("experiment={experiment}/"), "experiment=zzz/"),
                )
            } else {
                path
            };
            self.plant(&path, &bytes);
        }
        count(if phantom {
            "op: foreign file into a phantom experiment"
        } else {
            "op: foreign file over a configuration's"
        });
        Ok(())
    }

    fn truncated(&mut self, config: usize, curves: bool) -> Result<(), String> {
        let Some(text) = self.manifest() else {
            count("op: truncated file, skipped (no directory yet)");
            return Ok(());
        };
        let reference = self.refs.of(&text)?;
        let name = reference.configs[config % reference.configs.len()].clone();
        let kind = if curves { "curves" } else { "sessions" };
        let (path, bytes) = store::published(&reference.dir)
            .into_iter()
            .find(|(p, _)| p.starts_with(kind) && config_name(p) == name)
            .expect("the reference has every file");
        self.plant(&path, &bytes[..bytes.len() / 2]);
        count("op: truncated file");
        Ok(())
    }

    /// Checks (a) and (b) of the module doc.
    fn check(&mut self) -> Result<(), String> {
        let out = self.out();
        self.archive.record(&out);
        let lost = self.archive.lost(&out);
        if !lost.is_empty() {
            count("check (b): files lost");
            return Err(format!(
                "(b) files once published are neither in place nor under superseded/, byte for byte: {lost:?}"
            ));
        }
        let Some(text) = self.manifest() else {
            count("check (a): no directory yet");
            return Ok(());
        };
        if !self.texts.contains(&text) {
            return Err(format!(
                "(a) the directory's sweep.toml is no text given to tics:\n{text}"
            ));
        }
        let out_arg = out.to_string_lossy().into_owned();
        let report = store::run(self.work.path(), &["report", &out_arg, "--format", "csv"]);
        match report.code() {
            Some(0) => {
                let configs = self.refs.of(&text)?.configs.clone();
                let named = store::named_configs(&report.stderr, &configs);
                let present: Vec<String> = configs
                    .iter()
                    .filter(|c| !named.contains(c))
                    .cloned()
                    .collect();
                let expected = self.refs.subset(&text, &present).map_err(|e| {
                    format!(
                        "(a) the report succeeded, though every configuration is named missing (the reference restricted to none fails: {e})\nstderr: {}",
                        report.stderr
                    )
                })?;
                if report.stdout != expected {
                    count("check (a): report differs");
                    return Err(format!(
                        "(a) the report of {} configurations present (of {}) is not the reference's:\nreport:\n{}\nexpected:\n{}\nstderr: {}",
                        present.len(),
                        configs.len(),
                        report.stdout,
                        expected,
                        report.stderr
                    ));
                }
                count(if present.len() == configs.len() {
                    "check (a): report complete and right"
                } else {
                    "check (a): report partial, right, names the missing"
                });
            }
            Some(2) => {
                // With no whole sessions file (nothing, or parts only) there may be nothing
                // to report, which needs no file named.
                let whole = store::published(&out)
                    .keys()
                    .any(|p| p.starts_with("sessions") && !p.to_string_lossy().contains(".part-"));
                if !report.stderr.contains(".parquet") && whole {
                    return Err(format!(
                        "(a) the report refused without naming a file: {}",
                        report.stderr
                    ));
                }
                count("check (a): report refused, naming a file");
            }
            _ => {
                return Err(format!(
                    "(a) the report failed: {:?}\n{}",
                    report.status, report.stderr
                ))
            }
        }
        Ok(())
    }

    /// Forgets the files lost so far, so that a failure noted (`TICS_MODEL_KEEP_GOING`) is not
    /// found again at every later step.
    fn rebase(&mut self) {
        self.archive = Archive::default();
        self.archive.record(&self.out());
    }

    /// The end of a sequence: a plain run completes the directory to the reference.
    fn complete(&mut self) -> Result<(), String> {
        self.log.push("then the completing run".to_string());
        self.save();
        let command = self.sweep("sweep.toml", &[]);
        let done = self.finish(command, "the completing run");
        Self::expect_success(&done, "the completing run")?;
        self.check()?;
        let out = self.out();
        let out_arg = out.to_string_lossy().into_owned();
        let report = store::run(self.work.path(), &["report", &out_arg, "--format", "csv"]);
        let expected = self.refs.of(&self.spec.text())?.report.clone();
        if report.code() != Some(0)
            || report.stdout != expected
            || report.stderr.contains("warning")
        {
            count("final: report not the reference's");
            return Err(format!(
                "after the completing run the report is not the reference's:\nexit {:?}\n{}\nexpected:\n{expected}\nstderr: {}",
                report.status, report.stdout, report.stderr
            ));
        }
        let hidden: Vec<PathBuf> = store::tree(&out)
            .into_keys()
            .filter(|p| {
                !p.starts_with("superseded")
                    && p.file_name().unwrap().to_string_lossy().starts_with('.')
            })
            .collect();
        if !hidden.is_empty() {
            return Err(format!("temporary files left: {hidden:?}"));
        }
        count("final: complete and right");
        Ok(())
    }
}

fn edit_kind(edit: &Edit) -> &'static str {
    match edit {
        Edit::Sessions(_) => "sessions",
        Edit::Value { .. } => "a value",
        Edit::Comment(_) => "a comment",
        Edit::Append => "append an experiment",
    }
}

fn env_number(name: &str, default: u32) -> u32 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn random_operations_on_one_results_directory_keep_every_file_and_report_right() {
    let config = Config {
        cases: env_number("TICS_MODEL_CASES", 12),
        max_shrink_iters: env_number("TICS_MODEL_SHRINK", 0),
        failure_persistence: None,
        ..Config::default()
    };
    let seed: [u8; 32] = *b"tics results directory model 01\0";
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &seed));
    let keep_going = std::env::var_os("TICS_MODEL_KEEP_GOING").is_some();
    let refs = Mutex::new(References::new());
    let sequences = Mutex::new(0usize);
    let failures = Mutex::new(Vec::<String>::new());
    let result = runner.run(&prop::collection::vec(op_strategy(), 4..12), |ops| {
        let mut refs = refs.lock().unwrap_or_else(|e| e.into_inner());
        *sequences.lock().unwrap() += 1;
        let mut model = Model::new(&mut refs);
        let steps = ops.iter().map(Some).chain([None]);
        for step in steps {
            let outcome = match step {
                Some(op) => model.execute(op),
                None => model.complete(),
            };
            let Err(e) = outcome else { continue };
            let failure = format!("{e}\noperations: {}", model.log.join(", "));
            if !keep_going {
                return Err(TestCaseError::fail(failure));
            }
            // Note it, and go on from the state reached, as if it were a new directory's.
            let kind = e.split(':').next().unwrap_or_default().to_string();
            count(format!("FAILED: {kind}"));
            eprintln!("FAILED: {failure}\n");
            failures.lock().unwrap().push(failure);
            model.rebase();
        }
        Ok(())
    });
    eprintln!("{} sequences", sequences.lock().unwrap());
    for (what, n) in COUNTS.lock().unwrap().iter() {
        eprintln!("{n:5}  {what}");
    }
    if let Err(e) = result {
        panic!("{e}");
    }
    let failures = failures.into_inner().unwrap();
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n\n")
    );
}
