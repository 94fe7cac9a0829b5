//! Sweep files: many configurations described once, expanded to a deterministic grid
//! (the format is documented in `sweeps/README.md`).
//!
//! A sweep file names itself, fixes the seed of every session it runs (SPEC §6), sets
//! optional `[defaults]` and lists `[[experiment]]` blocks. Every key other than `name`,
//! `seed` and [`RECORD_EPISODES`] is a [`Config`] key spelt as in `tics run`
//! (`instruction-rate`, `max-steps`, …), and any value of those may be a list:
//!
//! ```toml
//! name = "demo"
//! seed = 7
//! [defaults]
//! episodes = 300
//! [[experiment]]
//! name = "sparse"
//! domain = ["sorting", "maze"]
//! instruction-rate = [1, 0.5]
//! ```
//!
//! An experiment's keys are its defaults not overridden by the experiment, in the order
//! written under `[defaults]`, followed by the experiment's own keys in the order written.
//! Lists expand as a cartesian product over that key order, the **last key fastest**: the
//! example gives (sorting, 1), (sorting, 0.5), (maze, 1), (maze, 0.5). Experiments follow
//! each other in file order, and a configuration's [`Point::config_index`] is its position
//! in the whole sweep, so the grid, its file names and its shards never depend on anything
//! but the file's text.
//!
//! The keys and the types of their values come from the table of parameters
//! ([`crate::config::parameters`]): a key is a parameter's name, and a value is read as the
//! parameter's [`ValueKind`] (a number, a whole number or a string). [`parse`] checks the whole
//! file before anything is simulated: each expanded point goes through the table (unknown keys
//! and ill-typed values), [`Config::validate`] and [`super::maps::load_domain`], and every
//! error carries the line it comes from.
//!
//! A task file (SPEC §10) is given as `task = "FILE"` with `domain = "task"`: the key names
//! the `map` parameter under the name it has there ([`crate::config::TASK`]), and its path is
//! resolved like a map's. Its configuration records the task's identity, its name and
//! content digest, in place of its path ([`Point::map`]).
//!
//! ```
//! let sweep = tics::shell::sweep::parse("demo.toml", r#"
//! name = "demo"
//! seed = 7
//! [[experiment]]
//! name = "sparse"
//! domain = ["sorting", "maze"]
//! instruction-rate = [1, 0.5]
//! "#, std::path::Path::new(".")).unwrap();
//! assert_eq!(sweep.points.len(), 4);
//! assert_eq!(sweep.points[1].config.instruction_rate, 0.5);
//! ```

use std::borrow::Cow;
use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use toml::de::{DeTable, DeValue};
use toml::Spanned;

use crate::config::{
    parameter, Config, DomainKey, DomainKind, Parameter, Value, ValueKind, PARAMETERS, TASK,
};
use crate::domain::Domain;
use crate::engine::snapshot::{SnapshotSpec, DEFAULT_SNAPSHOT_SESSIONS};
use crate::engine::SessionRange;
use crate::Error;

/// The study's full sweep (`sweeps/paper.toml`), built into the binary so that `tics` with
/// no arguments reproduces every simulated experiment.
pub const PAPER: &str = include_str!("../../sweeps/paper.toml");

/// How [`PAPER`] is named in messages and in the `tics.sweep` provenance.
pub const PAPER_SOURCE: &str = "sweeps/paper.toml (built in)";

/// The experiment key that asks for the `DIR/episodes` dataset (`true` or `false`, never a
/// list), in an `[[experiment]]` or under `[defaults]`. It says what to write, not what to
/// simulate, so it is no parameter: it is not in the configuration, its stream key or its
/// `tics.config`, and an experiment's results are the same bits with it or without it.
pub const RECORD_EPISODES: &str = "record-episodes";

/// The experiment key that asks for the `DIR/snapshots` dataset (SPEC §5.1): the episodes,
/// 1-based, at whose ends the learner's tables are copied, `snapshot-episodes = [1, 10, 100]`.
/// Like [`RECORD_EPISODES`] it says what to write, so it is no parameter and not swept: its
/// list is one value.
pub const SNAPSHOT_EPISODES: &str = "snapshot-episodes";

/// How many sessions, the first of each configuration, [`SNAPSHOT_EPISODES`] snapshots
/// (default [`DEFAULT_SNAPSHOT_SESSIONS`]).
pub const SNAPSHOT_SESSIONS: &str = "snapshot-sessions";

/// The name of the sweep, and of its one experiment, that `tics run --episodes-out` writes.
pub const RUN: &str = "run";

/// A parsed and validated sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub name: String,
    pub seed: u64,
    /// The file's text, kept verbatim: it is the sweep's identity in a results directory and
    /// its provenance in every Parquet file.
    pub text: String,
    /// Where the text came from, for messages.
    pub source: String,
    /// Experiment names, in file order.
    pub experiments: Vec<String>,
    /// Every configuration, in grid order: `points[i].config_index == i`.
    pub points: Vec<Point>,
}

/// One configuration of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// Position in the whole sweep.
    pub config_index: u32,
    pub experiment: String,
    /// The complete configuration, the sweep's seed included.
    pub config: Config,
    /// The keys given as lists in this point's experiment, with this point's value, in key
    /// order (values as `tics.config` writes them, e.g. `FB+PU`, `0.5`).
    pub swept: Vec<(String, String)>,
    /// The map file as the dataset records it: relative to the sweep file's directory,
    /// whatever the working directory and however the path was typed, so that shards
    /// started from different directories record one map alike. A task file is recorded by
    /// its identity instead ([`Domain::identity`], SPEC §10), so that it is the same task
    /// wherever it lies (by its path in a grid read without its files, [`Sweep::grid`]).
    pub map: Option<String>,
    /// Its experiment sets [`RECORD_EPISODES`]: the point also has an episodes file.
    pub record_episodes: bool,
    /// Its experiment sets [`SNAPSHOT_EPISODES`]: the point also has a snapshots file.
    pub snapshot: Option<SnapshotSpec>,
}

impl Point {
    /// The stem of the point's file names: `config-0007`.
    pub fn id(&self) -> String {
        format!("config-{:04}", self.config_index)
    }

    /// The configuration as the dataset records and compares it: normalised (SPEC §6), with
    /// [`Point::map`] for its map. Two points with equal recorded configurations run the same
    /// sessions, so a sweep computes them once.
    pub fn recorded_config(&self) -> Config {
        let mut config = self.config.normalized();
        config.map = self.map.as_ref().map(PathBuf::from);
        config
    }
}

impl Sweep {
    /// Reads and validates a sweep file; relative map paths are taken from the file's
    /// directory.
    pub fn load(path: &Path) -> Result<Sweep, Error> {
        let text = super::input::read_text(path, "sweep file")?;
        let base = path.parent().unwrap_or_else(|| Path::new(""));
        parse(&path.display().to_string(), &text, base)
    }

    /// The built-in paper sweep; it has no map files, so no directory is involved.
    pub fn paper() -> Result<Sweep, Error> {
        parse(PAPER_SOURCE, PAPER, Path::new(""))
    }

    /// The grid of a sweep text without reading its map files, which may be elsewhere: what
    /// `tics report` needs to name the configurations a results directory still lacks.
    pub fn grid(source: &str, text: &str) -> Result<Sweep, Error> {
        parse_with(source, text, Path::new(""), false)
    }

    /// The units of work `selection` asks for, in grid order (a plan's in its order);
    /// checked against the grid: an index beyond it or a session range beyond a
    /// configuration's sessions is an input error.
    pub fn units(&self, selection: &Selection) -> Result<Vec<Unit>, Error> {
        let whole = |p: &Point| Unit {
            config_index: p.config_index,
            part: None,
        };
        match selection {
            Selection::Shard(shard) => Ok(self.shard(*shard).map(whole).collect()),
            Selection::Configs { configs, range } => {
                let n = self.points.len() as u32;
                if let Some(beyond) = configs.largest().filter(|&i| i >= n) {
                    return Err(Error::param(
                        "configs",
                        format!(
                            "configuration {beyond} is beyond the sweep, which has {n} configurations (indices 0 to {})",
                            n.saturating_sub(1)
                        ),
                    ));
                }
                let mut units = Vec::new();
                for point in self
                    .points
                    .iter()
                    .filter(|p| configs.contains(p.config_index))
                {
                    if let Some(r) = range {
                        check_range(*r, point)?;
                    }
                    units.push(Unit {
                        config_index: point.config_index,
                        part: *range,
                    });
                }
                Ok(units)
            }
            Selection::Units(units) => {
                for unit in units {
                    let point = self.points.get(unit.config_index as usize).ok_or_else(|| {
                        Error::param(
                            "plan",
                            format!(
                                "unit of configuration {} is beyond the sweep's {} configurations; make a new plan with --plan-out",
                                unit.config_index,
                                self.points.len()
                            ),
                        )
                    })?;
                    if let Some(r) = unit.part {
                        check_range(r, point)?;
                    }
                }
                Ok(units.clone())
            }
        }
    }

    /// The points that belong to `shard`, in grid order.
    pub fn shard(&self, shard: Shard) -> impl Iterator<Item = &Point> + '_ {
        self.points
            .iter()
            .filter(move |p| shard.contains(p.config_index))
    }

    /// The one-configuration sweep that `tics run --episodes-out DIR` records as `DIR`'s
    /// manifest, so that its files carry the same provenance as a sweep's: sweep and
    /// experiment named [`RUN`], `config`'s seed, [`RECORD_EPISODES`], and every parameter of
    /// `config` written out, so that the text pins the configuration whatever the defaults
    /// become. A relative map path is taken from the working directory, as `tics run` takes
    /// it.
    pub fn of_run(config: &Config) -> Result<Sweep, Error> {
        Sweep::of_run_writing(config, true, None)
    }

    /// [`Sweep::of_run`] for a run that writes its episodes when `record_episodes` and its
    /// snapshots (SPEC §5.1) when `snapshot` is given (`tics run --snapshots-out`).
    pub fn of_run_writing(
        config: &Config,
        record_episodes: bool,
        snapshot: Option<&SnapshotSpec>,
    ) -> Result<Sweep, Error> {
        let mut text = format!(
            "# `tics run --episodes-out`: its configuration as a sweep file\n\
             name = \"{RUN}\"\nseed = {}\n\n[[experiment]]\nname = \"{RUN}\"\n{RECORD_EPISODES} = {record_episodes}\n",
            config.seed
        );
        if let Some(spec) = snapshot {
            let episodes: Vec<String> = spec.episodes.iter().map(u32::to_string).collect();
            text.push_str(&format!(
                "{SNAPSHOT_EPISODES} = [{}]\n{SNAPSHOT_SESSIONS} = {}\n",
                episodes.join(", "),
                spec.sessions
            ));
        }
        for p in PARAMETERS.iter().filter(|p| p.kind != ValueKind::Seed) {
            let value = match p.get(config) {
                None => continue,
                Some(Value::Text(text)) => toml::Value::String(text).to_string(),
                Some(number) => number.to_string(),
            };
            text.push_str(&format!("{} = {value}\n", key_of(p, config.domain)));
        }
        parse("tics run", &text, Path::new(""))
    }
}

/// `--shard K/N`: point `i` belongs to shard `K` (1-based) iff `i % N == K − 1`, so `N`
/// machines given `1/N` … `N/N` cover the grid exactly once, with each shard's work spread
/// over every experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// `K`, from 1 to `count`.
    pub index: u32,
    /// `N`, at least 1.
    pub count: u32,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    pub fn contains(self, config_index: u32) -> bool {
        config_index % self.count == self.index - 1
    }
}

impl FromStr for Shard {
    type Err = Error;

    fn from_str(text: &str) -> Result<Shard, Error> {
        let bad = || {
            Error::param(
                "shard",
                format!("`{text}` is not K/N with 1 ≤ K ≤ N, e.g. `--shard 2/4`"),
            )
        };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let index: u32 = k.trim().parse().map_err(|_| bad())?;
        let count: u32 = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// `--configs LIST`: configuration indices (`config_index`) and inclusive ranges, comma
/// separated: `3,7-9` is 3, 7, 8 and 9, inclusive like Slurm's `--array`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigList {
    /// Inclusive `(first, last)` pairs, as written.
    ranges: Vec<(u32, u32)>,
}

impl ConfigList {
    pub fn contains(&self, config_index: u32) -> bool {
        self.ranges
            .iter()
            .any(|&(a, b)| (a..=b).contains(&config_index))
    }

    /// The largest index listed, found without walking the ranges.
    pub fn largest(&self) -> Option<u32> {
        self.ranges.iter().map(|&(_, b)| b).max()
    }
}

impl FromStr for ConfigList {
    type Err = Error;

    fn from_str(text: &str) -> Result<ConfigList, Error> {
        let bad = |what: &str| {
            Error::param(
                "configs",
                format!("`{what}` in `{text}` is not an index or a range A-B with A ≤ B; write e.g. `--configs 3,7-9`"),
            )
        };
        let mut ranges = Vec::new();
        for item in text.split(',') {
            let item = item.trim();
            let (a, b) = item.split_once('-').unwrap_or((item, item));
            let a: u32 = a.trim().parse().map_err(|_| bad(item))?;
            let b: u32 = b.trim().parse().map_err(|_| bad(item))?;
            if a > b {
                return Err(bad(item));
            }
            ranges.push((a, b));
        }
        Ok(ConfigList { ranges })
    }
}

/// `--session-range A..B`: sessions `A` to `B − 1` (0-based, half-open).
pub fn parse_session_range(text: &str) -> Result<SessionRange, Error> {
    let bad = || {
        Error::param(
            "session-range",
            format!("`{text}` is not A..B with A < B (0-based, B excluded); write e.g. `--session-range 0..250`"),
        )
    };
    let (a, b) = text.split_once("..").ok_or_else(bad)?;
    let range = SessionRange {
        start: a.trim().parse().map_err(|_| bad())?,
        end: b.trim().parse().map_err(|_| bad())?,
    };
    if range.is_empty() {
        return Err(bad());
    }
    Ok(range)
}

/// Refuses a range beyond `point`'s sessions.
fn check_range(range: SessionRange, point: &Point) -> Result<(), Error> {
    if range.end > point.config.sessions {
        return Err(Error::param(
            "session-range",
            format!(
                "{range} goes beyond configuration {}'s {} sessions; give B ≤ {}",
                point.config_index, point.config.sessions, point.config.sessions
            ),
        ));
    }
    Ok(())
}

/// What one `tics sweep` process runs of its sweep.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Selection {
    /// `--shard K/N` (the whole grid being `1/1`): whole configurations `i % N == K − 1`.
    Shard(Shard),
    /// `--configs LIST`, all sessions or `--session-range A..B` of each.
    Configs {
        configs: ConfigList,
        range: Option<SessionRange>,
    },
    /// The units a plan gives one worker (`--shard K/N --plan FILE`).
    Units(Vec<Unit>),
}

impl Selection {
    /// The whole grid.
    pub const ALL: Selection = Selection::Shard(Shard::ALL);

    /// Whether files named for `config_index` are this selection's to look after: a
    /// process moves aside only files of its own configurations, so processes sharing a
    /// directory never move each other's.
    pub fn covers(&self, config_index: u32) -> bool {
        match self {
            Selection::Shard(shard) => shard.contains(config_index),
            Selection::Configs { configs, .. } => configs.contains(config_index),
            Selection::Units(units) => units.iter().any(|u| u.config_index == config_index),
        }
    }
}

impl fmt::Display for Selection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Selection::Shard(shard) => write!(f, "shard {shard}"),
            Selection::Configs { configs, range } => {
                let list: Vec<String> = configs
                    .ranges
                    .iter()
                    .map(|&(a, b)| {
                        if a == b {
                            a.to_string()
                        } else {
                            format!("{a}-{b}")
                        }
                    })
                    .collect();
                write!(f, "configurations {}", list.join(","))?;
                match range {
                    Some(r) => write!(f, ", sessions {r}"),
                    None => Ok(()),
                }
            }
            Selection::Units(units) => write!(f, "{} units of the plan", units.len()),
        }
    }
}

/// One unit of work: a configuration, or a part of its sessions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Unit {
    pub config_index: u32,
    /// `None`: every session, published as whole files.
    pub part: Option<SessionRange>,
}

/// The longest sweep or experiment name, in characters: a name becomes a directory name
/// (`experiment=NAME`, `results/NAME`, `DIR.old-<time>`), and file systems take 255 bytes.
pub const MAX_NAME_LEN: usize = 200;

/// The most configurations a sweep may expand to. Each one is a point held in memory and a
/// unit of the survey, plan and report; a million is far beyond any study, and keeps a sweep's
/// own bookkeeping within a few hundred megabytes and seconds.
pub const MAX_POINTS: u64 = 1_000_000;

/// Whether `name` can be a directory name everywhere: `[A-Za-z0-9_.-]+`, at most
/// [`MAX_NAME_LEN`] characters, and not `.` or `..`, which would point elsewhere.
pub fn is_valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= MAX_NAME_LEN
        && name != "."
        && name != ".."
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-'))
}

/// Parses and validates a sweep's `text`. `source` names it in errors; relative `map`
/// paths are joined to `base`.
pub fn parse(source: &str, text: &str, base: &Path) -> Result<Sweep, Error> {
    parse_with(source, text, base, true)
}

/// [`parse`], building (so checking) each point's domain only when `load_maps`.
fn parse_with(source: &str, text: &str, base: &Path, load_maps: bool) -> Result<Sweep, Error> {
    let p = Parser {
        source,
        text,
        load_maps,
    };
    let root = DeTable::parse(text).map_err(|e| {
        p.error(
            e.span().map(|s| s.start),
            format!("{}; fix the TOML syntax", e.message().trim_end()),
        )
    })?;
    let config_keys = config_keys();

    let mut name = None;
    let mut seed = None;
    let mut defaults: Vec<Axis> = Vec::new();
    let mut default_record = None;
    let mut default_snapshot = Snapshot::default();
    let mut blocks = Vec::new();
    for (key, value) in by_position(root.get_ref()) {
        let at = Some(key.span().start);
        match key.get_ref().as_ref() {
            "name" => match value.get_ref() {
                DeValue::String(s) if is_valid_name(s) => name = Some(s.to_string()),
                DeValue::String(s) => {
                    return Err(p.error(at, format!(
                        "sweep name `{s}` cannot be a directory name; use letters, digits, `_`, `.` and `-` only, at most {MAX_NAME_LEN} of them"
                    )))
                }
                _ => return Err(p.error(at, "`name` must be a string, e.g. `name = \"paper\"`")),
            },
            "seed" => {
                let parsed = match value.get_ref() {
                    DeValue::Integer(i) => u64::from_str_radix(i.as_str(), i.radix()).ok(),
                    _ => None,
                };
                seed = Some(parsed.ok_or_else(|| {
                    p.error(at, "`seed` must be an integer from 0 to 2^64 − 1, e.g. `seed = 1`")
                })?);
            }
            "defaults" => match value.get_ref() {
                DeValue::Table(table) => {
                    let block = p.axes(table, "[defaults]", &config_keys)?;
                    defaults = block.axes;
                    default_record = block.record_episodes;
                    default_snapshot = block.snapshot;
                }
                _ => return Err(p.error(at, "`defaults` must be a table: write `[defaults]` on its own line, then its keys")),
            },
            "experiment" => match value.get_ref() {
                DeValue::Array(array) => blocks.extend(array.iter()),
                _ => return Err(p.error(at, "`experiment` must be a list of tables: start each one with `[[experiment]]` (two brackets)")),
            },
            other => {
                let hint = if [RECORD_EPISODES, SNAPSHOT_EPISODES, SNAPSHOT_SESSIONS].contains(&other) {
                    format!("`{other}` is an experiment's key: put it under `[defaults]` or in an `[[experiment]]`")
                } else if config_keys.iter().any(|k| k == other) {
                    format!("`{other}` is a configuration key: put it under `[defaults]` or in an `[[experiment]]`")
                } else {
                    "a sweep file has `name`, `seed`, `[defaults]` and `[[experiment]]` blocks".to_string()
                };
                return Err(p.error(at, format!("unknown key `{other}`; {hint}")));
            }
        }
    }
    let name = name.ok_or_else(|| {
        p.error(None, "the sweep has no `name`; add e.g. `name = \"paper\"` at the top (it names the results directory)")
    })?;
    let seed = seed.ok_or_else(|| {
        p.error(
            None,
            "the sweep has no `seed`; add e.g. `seed = 1` at the top (every session's random stream derives from it)",
        )
    })?;
    if blocks.is_empty() {
        return Err(p.error(
            None,
            "the sweep has no experiments; add an `[[experiment]]` block with a `name`",
        ));
    }

    // First every experiment's axes, so that the grid's size is known, and refused when too
    // large, before a single point is made.
    let mut parsed = Vec::new();
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut total: u64 = 0;
    for block in blocks {
        let start = block.span().start;
        let DeValue::Table(table) = block.get_ref() else {
            return Err(p.error(
                Some(start),
                "an experiment must be a table: start it with `[[experiment]]`",
            ));
        };
        let Block {
            name: exp_name,
            axes: own,
            record_episodes,
            snapshot,
        } = p.axes(table, "an [[experiment]]", &config_keys)?;
        let record_episodes = record_episodes.or(default_record).unwrap_or(false);
        let snapshot = Snapshot {
            episodes: snapshot
                .episodes
                .or_else(|| default_snapshot.episodes.clone()),
            sessions: snapshot.sessions.or(default_snapshot.sessions),
        };
        if let (None, Some((_, at))) = (&snapshot.episodes, snapshot.sessions) {
            return Err(p.error(
                Some(at),
                format!("`{SNAPSHOT_SESSIONS}` says how many sessions to snapshot, but no `{SNAPSHOT_EPISODES}` says at which episodes; add e.g. `{SNAPSHOT_EPISODES} = [1, 10, 100]`, or remove it"),
            ));
        }
        let Some((exp_name, name_at)) = exp_name else {
            return Err(p.error(
                Some(start),
                "this experiment has no `name`; add e.g. `name = \"full-ideal\"` (it names its directory)",
            ));
        };
        if let Some(&first) = seen.get(&exp_name) {
            return Err(p.error(
                Some(name_at),
                format!(
                    "experiment name `{exp_name}` is already used on line {}; give each experiment its own name",
                    p.line(first)
                ),
            ));
        }
        seen.insert(exp_name.clone(), name_at);
        let keys: HashSet<&str> = own.iter().map(|a| a.parameter.name).collect();
        let size = defaults
            .iter()
            .filter(|a| !keys.contains(a.parameter.name))
            .chain(own.iter())
            .try_fold(1u64, |n, a| n.checked_mul(a.values.len() as u64));
        total = size.and_then(|n| total.checked_add(n)).unwrap_or(u64::MAX);
        parsed.push((exp_name, name_at, own, record_episodes, snapshot));
    }
    if total > MAX_POINTS {
        let count = if total == u64::MAX {
            "more than 2^64".to_string()
        } else {
            total.to_string()
        };
        return Err(p.error(
            None,
            format!("the sweep expands to {count} configurations, more than the {MAX_POINTS} a sweep may have; split it into several sweeps, or list fewer values"),
        ));
    }
    let mut experiments = Vec::new();
    let mut points = Vec::with_capacity(total as usize);
    let mut domains = DomainCheck::default();
    for (exp_name, name_at, own, record_episodes, snapshot) in &parsed {
        let keys: HashSet<&str> = own.iter().map(|a| a.parameter.name).collect();
        let axes: Vec<&Axis> = defaults
            .iter()
            .filter(|a| !keys.contains(a.parameter.name))
            .chain(own.iter())
            .collect();
        let ctx = ExperimentContext {
            name: exp_name,
            at: *name_at,
            base,
            seed,
            record_episodes: *record_episodes,
            snapshot,
        };
        for choice in Odometer::new(axes.iter().map(|a| a.values.len()).collect()) {
            // MAX_POINTS is far below 2^32.
            let config_index = points.len() as u32;
            let point = p.point(&ctx, &axes, &choice, config_index, &mut domains)?;
            points.push(point);
        }
        experiments.push(exp_name.clone());
    }
    Ok(Sweep {
        name,
        seed,
        text: text.to_string(),
        source: source.to_string(),
        experiments,
        points,
    })
}

/// The keys a configuration accepts: the parameters' names, in table order, and [`TASK`].
fn config_keys() -> Vec<String> {
    let mut keys: Vec<String> = PARAMETERS.iter().map(|p| p.name.to_string()).collect();
    keys.push(TASK.to_string());
    keys
}

/// The key that sets `p` on `domain`: `task` for the task file, else the parameter's name.
fn key_of(p: &Parameter, domain: DomainKind) -> &'static str {
    if p.name == "map" && domain == DomainKind::Task {
        TASK
    } else {
        p.name
    }
}

/// A TOML value as parameter `p`'s [`Value`]: a float or an integer for a float, an integer in
/// range for a count, a string for a text. The error says what the key takes.
fn value_of(p: &Parameter, value: &DeValue) -> Result<Value, String> {
    let read = match (p.kind, value) {
        (ValueKind::Float, DeValue::Float(f)) => f.as_str().parse().ok().map(Value::Float),
        // An integer is a float too: `instruction-rate = [1, 0.5]`.
        (ValueKind::Float, DeValue::Integer(i)) => i64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(|i| Value::Float(i as f64)),
        (ValueKind::Int, DeValue::Integer(i)) => u32::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(Value::Int),
        (ValueKind::Seed, DeValue::Integer(i)) => u64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(Value::Seed),
        (ValueKind::Text, DeValue::String(s)) => Some(Value::Text(s.to_string())),
        _ => None,
    };
    read.ok_or_else(|| {
        let example = p
            .default_value()
            .map(|v| match v {
                Value::Text(text) => format!("`{} = \"{text}\"`", p.name),
                number => format!("`{} = {number}`", p.name),
            })
            .map_or_else(String::new, |e| format!(", e.g. {e}"));
        let kind = match p.kind {
            ValueKind::Text => "a string".to_string(),
            _ => p.takes(),
        };
        format!("`{}` takes {kind}{example}", p.name)
    })
}

/// A table's entries in the order they are written (the table itself is sorted by key).
fn by_position<'a, 'i>(
    table: &'a DeTable<'i>,
) -> Vec<(&'a Spanned<Cow<'i, str>>, &'a Spanned<DeValue<'i>>)> {
    let mut entries: Vec<_> = table.iter().collect();
    entries.sort_by_key(|(k, _)| k.span().start);
    entries
}

/// One key of an experiment: its parameter and its values (one, or a list's elements), each
/// with its place.
struct Axis<'i> {
    parameter: &'static Parameter,
    /// The key as written: the parameter's name, or [`TASK`] for `map`.
    key: &'static str,
    values: Vec<Spanned<DeValue<'i>>>,
    list: bool,
}

struct ExperimentContext<'a> {
    name: &'a str,
    at: usize,
    base: &'a Path,
    seed: u64,
    record_episodes: bool,
    snapshot: &'a Snapshot,
}

/// A block's [`SNAPSHOT_EPISODES`] and [`SNAPSHOT_SESSIONS`], each with the place of its
/// key, when given.
#[derive(Clone, Debug, Default)]
struct Snapshot {
    episodes: Option<(Vec<u32>, usize)>,
    sessions: Option<(u32, usize)>,
}

/// An experiment's or the defaults' keys: the experiment's `name` with its place, the
/// configuration keys as axes, and [`RECORD_EPISODES`] when given.
struct Block<'i> {
    name: Option<(String, usize)>,
    axes: Vec<Axis<'i>>,
    record_episodes: Option<bool>,
    snapshot: Snapshot,
}

/// Domains already built, by (domain, map), so a map or task file is read and checked once.
#[derive(Default)]
struct DomainCheck(HashMap<DomainKey, Domain>);

struct Parser<'a> {
    source: &'a str,
    text: &'a str,
    load_maps: bool,
}

impl Parser<'_> {
    fn line(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        self.text.as_bytes()[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }

    fn error(&self, offset: Option<usize>, message: impl Into<String>) -> Error {
        Error::Sweep {
            file: self.source.to_string(),
            line: offset.map(|o| self.line(o)),
            message: message.into(),
        }
    }

    /// A block's keys.
    fn axes<'i>(
        &self,
        table: &DeTable<'i>,
        what: &str,
        config_keys: &[String],
    ) -> Result<Block<'i>, Error> {
        let mut name = None;
        let mut record_episodes = None;
        let mut snapshot = Snapshot::default();
        let mut axes = Vec::new();
        for (key, value) in by_position(table) {
            let at = Some(key.span().start);
            let k = key.get_ref().as_ref();
            if k == "name" && what != "[defaults]" {
                match value.get_ref() {
                    DeValue::String(s) if is_valid_name(s) => {
                        name = Some((s.to_string(), key.span().start));
                    }
                    _ => {
                        return Err(self.error(
                            at,
                            format!("an experiment's `name` must be a string of at most {MAX_NAME_LEN} letters, digits, `_`, `.` and `-` (it names a directory)"),
                        ))
                    }
                }
                continue;
            }
            if k == RECORD_EPISODES {
                let DeValue::Boolean(on) = value.get_ref() else {
                    return Err(self.error(
                        at,
                        format!("`{RECORD_EPISODES}` in {what} takes `true` or `false`, one value (it says what to write, so it is not swept), e.g. `{RECORD_EPISODES} = true`"),
                    ));
                };
                record_episodes = Some(*on);
                continue;
            }
            if k == SNAPSHOT_EPISODES {
                let numbers = match value.get_ref() {
                    DeValue::Array(array) => array
                        .iter()
                        .map(|v| match v.get_ref() {
                            DeValue::Integer(i) => u32::from_str_radix(i.as_str(), i.radix()).ok(),
                            _ => None,
                        })
                        .collect::<Option<Vec<u32>>>(),
                    _ => None,
                };
                let Some(numbers) = numbers else {
                    return Err(self.error(
                        at,
                        format!("`{SNAPSHOT_EPISODES}` in {what} takes a list of episode numbers counted from 1, one list (it says what to write, so it is not swept), e.g. `{SNAPSHOT_EPISODES} = [1, 10, 100]`"),
                    ));
                };
                snapshot.episodes = Some((numbers, key.span().start));
                continue;
            }
            if k == SNAPSHOT_SESSIONS {
                let count = match value.get_ref() {
                    DeValue::Integer(i) => u32::from_str_radix(i.as_str(), i.radix()).ok(),
                    _ => None,
                };
                let Some(count) = count else {
                    return Err(self.error(
                        at,
                        format!("`{SNAPSHOT_SESSIONS}` in {what} takes one whole number, the sessions to snapshot, e.g. `{SNAPSHOT_SESSIONS} = {DEFAULT_SNAPSHOT_SESSIONS}`"),
                    ));
                };
                snapshot.sessions = Some((count, key.span().start));
                continue;
            }
            if k == "seed" {
                return Err(self.error(
                    at,
                    format!("`seed` cannot be set in {what}: the seed is the sweep's, set once at the top of the file (write another sweep file for another seed)"),
                ));
            }
            let (found, key) = if k == TASK {
                (parameter("map"), TASK)
            } else {
                (parameter(k), parameter(k).map_or("", |p| p.name))
            };
            let Some(parameter) = found else {
                let dashed = k.replace('_', "-");
                let hint = if config_keys.contains(&dashed)
                    || [RECORD_EPISODES, SNAPSHOT_EPISODES, SNAPSHOT_SESSIONS]
                        .contains(&dashed.as_str())
                {
                    format!("did you mean `{dashed}`? keys are written with `-` as in `tics run`")
                } else if k == "name" {
                    "`[defaults]` cannot set an experiment's name".to_string()
                } else {
                    format!(
                        "the keys are `name`, `{RECORD_EPISODES}`, `{SNAPSHOT_EPISODES}`, `{SNAPSHOT_SESSIONS}`, {}",
                        quoted(config_keys)
                    )
                };
                return Err(self.error(at, format!("unknown key `{k}` in {what}; {hint}")));
            };
            let (values, list) = match value.get_ref() {
                DeValue::Array(array) => {
                    if array.is_empty() {
                        return Err(self.error(
                            at,
                            format!("`{k}` is an empty list, so {what} expands to no configuration; give at least one value"),
                        ));
                    }
                    (array.iter().cloned().collect(), true)
                }
                _ => (vec![value.clone()], false),
            };
            axes.push(Axis {
                parameter,
                key,
                values,
                list,
            });
        }
        Ok(Block {
            name,
            axes,
            record_episodes,
            snapshot,
        })
    }

    /// Builds and checks the configuration at `choice` (one value index per axis).
    fn point(
        &self,
        ctx: &ExperimentContext,
        axes: &[&Axis],
        choice: &[usize],
        config_index: u32,
        domains: &mut DomainCheck,
    ) -> Result<Point, Error> {
        let experiment = ctx.name;
        let mut config = Config::default();
        for (axis, &i) in axes.iter().zip(choice) {
            let value = &axis.values[i];
            // An error points at the offending value.
            let bad = |message: String| {
                self.error(
                    Some(value.span().start),
                    format!("experiment `{experiment}`: {message}"),
                )
            };
            let p = axis.parameter;
            let read = value_of(p, value.get_ref()).map_err(bad)?;
            p.set(&mut config, read).map_err(|e| bad(e.to_string()))?;
        }
        config.seed = ctx.seed;
        // The domain's file is `map` with a maze and `task` with a task file: the other key
        // would read the file as what it is not.
        for (axis, &i) in axes.iter().zip(choice) {
            if axis.parameter.name == "map" && axis.key != key_of(axis.parameter, config.domain) {
                let message = if axis.key == TASK {
                    format!(
                        "`task` names a task file, which goes with `domain = \"task\"`, not `{}`; a maze's map is `map`",
                        config.domain
                    )
                } else {
                    "domain `task` takes its file as `task = \"FILE\"`, not `map`".to_string()
                };
                return Err(self.error(
                    Some(axis.values[i].span().start),
                    format!("experiment `{experiment}`: {message}"),
                ));
            }
        }
        let mut recorded_map = config
            .map
            .as_ref()
            .map(|typed| recorded_map(ctx.base, typed));
        if let Some(map) = &config.map {
            if map.is_relative() {
                config.map = Some(ctx.base.join(map));
            }
        }
        // A point's value error points at the value it names, else at the experiment.
        let value_at = |key: &str| {
            axes.iter()
                .zip(choice)
                .find(|(a, _)| a.parameter.name == key)
                .map_or(ctx.at, |(a, &i)| a.values[i].span().start)
        };
        config.validate().map_err(|e| {
            let at = match &e {
                Error::Param { name, .. } => value_at(name),
                _ => ctx.at,
            };
            self.error(Some(at), format!("experiment `{experiment}`: {e}"))
        })?;
        if self.load_maps {
            let at_file = |e: Error| {
                let key = match &e {
                    Error::Param { name, .. } => name.as_str(),
                    _ if config.map.is_some() => "map",
                    _ => "domain",
                };
                self.error(
                    Some(value_at(key)),
                    format!("experiment `{experiment}`: {e}"),
                )
            };
            let key = config.domain_key();
            if !domains.0.contains_key(&key) {
                let domain = super::maps::load_domain(&config).map_err(at_file)?;
                domains.0.insert(key.clone(), domain);
            }
            let domain = &domains.0[&key];
            config.check_task(domain).map_err(|e| {
                let at = match &e {
                    Error::Param { name, .. } => value_at(name),
                    _ => ctx.at,
                };
                self.error(Some(at), format!("experiment `{experiment}`: {e}"))
            })?;
            if let Some(identity) = &domain.identity {
                recorded_map = Some(identity.clone());
            }
        }
        let snapshot = match &ctx.snapshot.episodes {
            None => None,
            Some((episodes, at)) => {
                let spec = SnapshotSpec {
                    episodes: episodes.clone(),
                    sessions: ctx
                        .snapshot
                        .sessions
                        .map_or(DEFAULT_SNAPSHOT_SESSIONS.min(config.sessions), |(n, _)| n),
                };
                spec.check(&config).map_err(|e| {
                    let at = match (&e, ctx.snapshot.sessions) {
                        (Error::Param { name, .. }, Some((_, at))) if name == SNAPSHOT_SESSIONS => {
                            at
                        }
                        _ => *at,
                    };
                    self.error(Some(at), format!("experiment `{experiment}`: {e}"))
                })?;
                Some(spec)
            }
        };
        let swept = axes
            .iter()
            .filter(|a| a.list)
            .map(|a| {
                let value = a
                    .parameter
                    .get(&config)
                    .map_or_else(String::new, |v| v.to_string());
                (a.parameter.name.to_string(), value)
            })
            .collect();
        Ok(Point {
            config_index,
            experiment: experiment.to_string(),
            config,
            swept,
            map: recorded_map,
            record_episodes: ctx.record_episodes,
            snapshot,
        })
    }
}

/// The path of map `typed` relative to the sweep file's directory `base`: both are made
/// absolute and symlink-free first, so `./maps/../maps/a.map`, `maps/a.map` and an absolute
/// path to it all give `maps/a.map`. When either cannot be resolved (the map is missing,
/// which validation reports), the typed path is only tidied lexically.
fn recorded_map(base: &Path, typed: &Path) -> String {
    let dir = if base.as_os_str().is_empty() {
        Path::new(".")
    } else {
        base
    };
    let resolved = match (
        std::fs::canonicalize(dir),
        std::fs::canonicalize(dir.join(typed)),
    ) {
        (Ok(dir), Ok(map)) => relative(&map, &dir),
        _ => lexical(typed),
    };
    // `/` on every system, so the recorded text does not depend on where a shard ran.
    resolved
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
        .replace("//", "/")
}

/// `path` relative to `base`, both absolute: up to their common ancestor, then down.
fn relative(path: &Path, base: &Path) -> PathBuf {
    let path: Vec<_> = path.components().collect();
    let base: Vec<_> = base.components().collect();
    let common = path.iter().zip(&base).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..base.len() {
        out.push("..");
    }
    for c in &path[common..] {
        out.push(c);
    }
    out
}

/// `path` without `.` components and with `dir/..` pairs folded.
fn lexical(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out: Vec<Component> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.last(), Some(Component::Normal(_))) => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out.iter().collect()
}

fn quoted(keys: &[String]) -> String {
    keys.iter()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// All index tuples below `sizes`, the last index fastest.
struct Odometer {
    sizes: Vec<usize>,
    next: Option<Vec<usize>>,
}

impl Odometer {
    fn new(sizes: Vec<usize>) -> Self {
        let next = (!sizes.contains(&0)).then(|| vec![0; sizes.len()]);
        Odometer { sizes, next }
    }
}

impl Iterator for Odometer {
    type Item = Vec<usize>;

    fn next(&mut self) -> Option<Vec<usize>> {
        let current = self.next.take()?;
        let mut following = current.clone();
        for i in (0..following.len()).rev() {
            following[i] += 1;
            if following[i] < self.sizes[i] {
                self.next = Some(following);
                break;
            }
            following[i] = 0;
        }
        Some(current)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometer_runs_the_last_index_fastest() {
        let all: Vec<_> = Odometer::new(vec![2, 3]).collect();
        assert_eq!(all.len(), 6);
        assert_eq!(all[0], vec![0, 0]);
        assert_eq!(all[1], vec![0, 1]);
        assert_eq!(all[3], vec![1, 0]);
        assert_eq!(Odometer::new(vec![]).count(), 1);
    }

    #[test]
    fn shards_parse() {
        assert_eq!(
            "2/4".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 4 }
        );
        for bad in ["0/4", "5/4", "1", "a/b", "1/0", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn config_lists_take_indices_and_inclusive_ranges() {
        let list: ConfigList = "3,7-9, 12".parse().unwrap();
        let listed: Vec<u32> = (0..20).filter(|&i| list.contains(i)).collect();
        assert_eq!(listed, vec![3, 7, 8, 9, 12]);
        assert_eq!(list.largest(), Some(12));
        assert_eq!(
            "0-4294967295".parse::<ConfigList>().unwrap().largest(),
            Some(u32::MAX)
        );
        for bad in ["", "a", "3,", "9-7", "-2", "1-", "1..3", "4294967296"] {
            assert!(bad.parse::<ConfigList>().is_err(), "{bad}");
        }
    }

    #[test]
    fn session_ranges_are_half_open_and_not_empty() {
        assert_eq!(
            parse_session_range("250..500").unwrap(),
            SessionRange {
                start: 250,
                end: 500
            }
        );
        for bad in ["3..3", "5..2", "0-10", "..10", "a..b", "1..2..3"] {
            assert!(parse_session_range(bad).is_err(), "{bad}");
        }
    }
}
