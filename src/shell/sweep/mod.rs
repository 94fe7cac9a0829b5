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
//!
//! The module's parts: this file holds what a sweep is ([`Sweep`], [`Point`], the keys that
//! are no parameters); `parse` reads a sweep file's text into its grid, and its child
//! `point` builds and checks each configuration of it; `selection` says which part of the
//! grid one process runs ([`Shard`], [`ConfigList`], [`Selection`], [`Unit`]).

use std::path::{Path, PathBuf};

use crate::config::{Config, DomainKind, Parameter, Value, ValueKind, PARAMETERS, TASK};
use crate::engine::snapshot::SnapshotSpec;
use crate::Error;

mod parse;
mod selection;

use self::parse::parse_with;
pub use self::parse::{is_valid_name, parse, MAX_NAME_LEN, MAX_POINTS};
pub use self::selection::{parse_session_range, ConfigList, Selection, Shard, Unit};

/// The study's full sweep (`sweeps/paper.toml`), built into the binary so that `tics` with
/// no arguments reproduces every simulated experiment.
pub const PAPER: &str = include_str!("../../../sweeps/paper.toml");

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
///
/// [`DEFAULT_SNAPSHOT_SESSIONS`]: crate::engine::snapshot::DEFAULT_SNAPSHOT_SESSIONS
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
    ///
    /// [`Domain::identity`]: crate::domain::Domain::identity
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

/// The key that sets `p` on `domain`: `task` for the task file, else the parameter's name.
fn key_of(p: &Parameter, domain: DomainKind) -> &'static str {
    if p.name == "map" && domain == DomainKind::Task {
        TASK
    } else {
        p.name
    }
}
