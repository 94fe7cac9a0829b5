//! The results store: one type, [`Store`], that owns what a results directory holds and
//! answers, for every command that reads or writes one (`tics sweep` and its `--plan` and
//! `--adopt`, `tics report`, `tics compare`, the Python module), what is complete, partial,
//! superseded, foreign or corrupt. The rules are in `sweeps/README.md` ("Results
//! directories"); this module is where they live in code, once.
//!
//! * [`identity`] — what a file is, from its own footer (sweep name and seed, experiment,
//!   configuration index, normalised configuration, stream key, results version, session
//!   range) and its rows; never from its path or name, which only have to agree with it.
//! * [`Store::open`] lists a directory and reads every footer once; [`Store::survey`] is the
//!   resume policy built on that inventory (what to compute, reuse, move aside), and
//!   [`Store::check_published`] the report's judgement of a file.
//! * [`files`] — how files appear: a temporary file of the writer's own, fsync, rename, so
//!   a file that exists is complete; output files the user names follow the same rule.
//! * [`layout`] — where each file lies, and moving files aside to `DIR/superseded/<time>/`
//!   (a unit's files always together, never deleted).
//! * [`claim`] — who may write: the manifest (`sweep.toml`) names the sweep, and a version
//!   lock keeps a process of another version of the sweep out while one writes.
//! * [`adopt`] — publishing files computed elsewhere (a cluster worker's), verified first.
//!
//! Every file's data depend only on the sweep's text and the configuration (SPEC §6): a run
//! that was killed and resumed, or split into shards, writes the same data pages as an
//! uninterrupted run. What does vary, the wall time, is kept in the key-value metadata with
//! the rest of the provenance.

pub mod adopt;
pub mod claim;
pub mod files;
pub mod identity;
pub mod layout;
pub mod publish;
mod survey;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

pub use adopt::{adopt, Adopted};
pub use claim::{Claim, Writer, MANIFEST};
pub use files::{
    check_output_path, remove_temporaries_in_progress, superseded_stamp, temporary_path,
    write_output, write_parquet, write_parquet_batches, write_parquet_output, ROW_GROUP_ROWS,
    ZSTD_LEVEL,
};
pub use identity::{
    inspect, judge, provenance, tiles, FileInfo, FileName, Identity, Verdict, COMMIT,
    RESULTS_VERSION, SESSIONS_RANGE, VERSION,
};
pub use layout::ResultsDir;
pub use survey::{Survey, Work};

use crate::domain::Domain;
use crate::engine::SessionRange;
use crate::shell::dataset::Kind;
use crate::shell::sweep::{Point, Sweep};
use crate::Error;

/// One published file of a results directory, as [`Store::open`] found it.
#[derive(Clone, Debug)]
pub struct Entry {
    pub path: PathBuf,
    pub kind: Kind,
    /// The partition it lies in: `NAME` of `experiment=NAME`.
    pub place: String,
    /// What its name says, when it is named as a configuration's file.
    pub name: Option<FileName>,
    /// Its footer, or why it could not be read.
    pub info: Result<FileInfo, String>,
}

impl Entry {
    /// Whether the file's place and name agree with what its footer says it holds: its
    /// experiment's partition, its configuration index, its session range. A file copied or
    /// renamed by hand does not, and is never taken for what its path says.
    pub fn misplaced(&self) -> Option<String> {
        let info = self.info.as_ref().ok()?;
        // A file without `tics` provenance is [`judge`]'s to name as foreign.
        info.results_version()?;
        let Some(name) = self.name else {
            return Some("is not named as a configuration's file (config-NNNN.parquet)".into());
        };
        let experiment = info.get("tics.experiment");
        if experiment != self.place {
            return Some(format!(
                "lies in experiment={} but holds experiment `{experiment}`'s results (copied or moved by hand?)",
                self.place
            ));
        }
        let index = info.get("tics.config_index");
        if index != name.config_index.to_string() {
            return Some(format!(
                "is named for config_index {} but holds config_index {index}",
                name.config_index
            ));
        }
        identity::range_mismatch(info, name.part)
    }
}

/// A results directory, opened: every file listed and its footer read, once.
#[derive(Debug)]
pub struct Store {
    pub dir: ResultsDir,
    entries: Vec<Entry>,
    by_path: HashMap<PathBuf, usize>,
    /// The part files by (kind, partition, index in the name).
    parts: HashMap<(Kind, String, u32), Vec<usize>>,
}

impl Store {
    /// Lists `root` (which may not exist: an empty store) and reads every file's footer.
    pub fn open(root: impl Into<PathBuf>) -> Result<Store, Error> {
        let dir = ResultsDir::new(root);
        let mut entries = Vec::new();
        for kind in Kind::ALL {
            for path in dir.files(kind)? {
                let place = path
                    .parent()
                    .and_then(|p| p.file_name())
                    .and_then(|n| n.to_str())
                    .and_then(|n| n.strip_prefix("experiment="))
                    .unwrap_or_default()
                    .to_string();
                entries.push(Entry {
                    name: FileName::of(&path),
                    info: inspect(&path),
                    path,
                    kind,
                    place,
                });
            }
        }
        let mut by_path = HashMap::with_capacity(entries.len());
        let mut parts: HashMap<(Kind, String, u32), Vec<usize>> = HashMap::new();
        for (i, entry) in entries.iter().enumerate() {
            by_path.insert(entry.path.clone(), i);
            if let Some(FileName {
                config_index,
                part: Some(_),
            }) = entry.name
            {
                parts
                    .entry((entry.kind, entry.place.clone(), config_index))
                    .or_default()
                    .push(i);
            }
        }
        Ok(Store {
            dir,
            entries,
            by_path,
            parts,
        })
    }

    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    pub fn entry(&self, path: &Path) -> Option<&Entry> {
        self.by_path.get(path).map(|&i| &self.entries[i])
    }

    /// The verdict on the file at `path` as the `kind` file of `identity`; `None` when
    /// there is no file there. A file whose place or name disagrees with its footer is bad,
    /// whatever it holds.
    pub fn verdict(&self, path: &Path, identity: &Identity, kind: Kind) -> Option<Verdict> {
        self.entry(path).map(|e| match e.misplaced() {
            Some(why) => Verdict::Bad(why),
            None => judge(&e.info, identity, kind),
        })
    }

    /// The part files of `kind` named for `point`, with their ranges, in session order.
    pub fn parts_of(&self, kind: Kind, point: &Point) -> Vec<(SessionRange, &Path)> {
        let key = (kind, point.experiment.clone(), point.config_index);
        let mut parts: Vec<(SessionRange, &Path)> = self
            .parts
            .get(&key)
            .into_iter()
            .flatten()
            .filter_map(|&i| {
                let e = &self.entries[i];
                Some((e.name?.part?, e.path.as_path()))
            })
            .collect();
        parts.sort();
        parts
    }

    /// Whether the store holds valid files of `part` of `point` (a part is also done when
    /// the whole configuration's files are valid; a whole configuration when valid parts
    /// tile it).
    pub fn unit_done(
        &self,
        sweep: &Sweep,
        point: &Point,
        part: Option<SessionRange>,
        domain: &Domain,
    ) -> bool {
        let identity = Identity::of(sweep, point, domain);
        let valid = |part: Option<SessionRange>| {
            Kind::of(point).iter().all(|&kind| {
                let path = self.dir.part_path(kind, point, part);
                self.verdict(&path, &identity.part(part), kind) == Some(Verdict::Valid)
            })
        };
        if valid(None) {
            return true;
        }
        match part {
            Some(range) => valid(Some(range)),
            None => {
                let ranges: Vec<SessionRange> = self
                    .parts_of(Kind::Sessions, point)
                    .into_iter()
                    .map(|(r, _)| r)
                    .collect();
                tiles(&ranges, point.config.sessions) && ranges.iter().all(|&r| valid(Some(r)))
            }
        }
    }

    /// Whether every file of `point` is published, whole or as parts that cover its
    /// sessions, by name (what they hold is [`Store::survey`]'s to judge).
    pub fn published(&self, point: &Point) -> bool {
        Kind::of(point).iter().all(|&kind| {
            self.entry(&self.dir.path(kind, point)).is_some() || {
                let ranges: Vec<SessionRange> = self
                    .parts_of(kind, point)
                    .into_iter()
                    .map(|(r, _)| r)
                    .collect();
                tiles(&ranges, point.config.sessions)
            }
        })
    }

    /// The sweep that owns the directory, from its manifest, parsed without its maps; `None`
    /// without a manifest (a directory of copied files).
    pub fn manifest_sweep(&self) -> Option<Sweep> {
        let text = std::fs::read_to_string(self.dir.root.join(MANIFEST)).ok()?;
        Sweep::grid(MANIFEST, &text).ok()
    }

    /// Judges a published file for a reader (`tics report`, `tics compare`, the Python
    /// module) by its footer: a `tics` file, where its place and name say, and — when the
    /// directory has its manifest, `grid` — of the manifest's sweep (name and seed) and of
    /// the configuration the sweep now has at that index. Gives its results version, or why
    /// it cannot be counted (rerunning `tics sweep` moves such files aside).
    pub fn check_published(&self, entry: &Entry, grid: Option<&Sweep>) -> Result<u32, String> {
        let info = entry.info.as_ref().map_err(Clone::clone)?;
        let version = info
            .results_version()
            .ok_or("was not written by `tics sweep` (no tics.* provenance)")?;
        if let Some(why) = entry.misplaced() {
            return Err(why);
        }
        let Some(sweep) = grid else {
            return Ok(version);
        };
        let (name, seed) = (info.get("tics.sweep_name"), info.get("tics.seed"));
        if name != sweep.name || seed != sweep.seed.to_string() {
            return Err(format!(
                "belongs to sweep `{name}` (seed {seed}), not to this directory's `{}` (seed {})",
                sweep.name, sweep.seed
            ));
        }
        let point = entry
            .name
            .and_then(|n| sweep.points.get(n.config_index as usize))
            .filter(|p| p.experiment == entry.place);
        let Some(point) = point else {
            return Err(format!(
                "names a configuration that {MANIFEST} does not have in experiment `{}`",
                entry.place
            ));
        };
        // Files of another results version are the caller's to refuse or merge.
        if version == RESULTS_VERSION && !same_config(info.get("tics.config"), point) {
            return Err(format!(
                "holds another configuration than the sweep's {} of experiment `{}` (the sweep was edited since; `tics sweep` recomputes it)",
                point.id(),
                point.experiment
            ));
        }
        Ok(version)
    }
}

/// Whether a footer's `tics.config` is `point`'s recorded configuration. The map is left out:
/// the manifest is parsed without its maps, so a path typed absolute may read otherwise
/// here; a changed map is the stream key's to catch, which `tics sweep` checks.
fn same_config(recorded: &str, point: &Point) -> bool {
    let without_map = |mut value: serde_json::Value| {
        if let Some(map) = value.as_object_mut() {
            map.remove("map");
        }
        value
    };
    let Ok(recorded) = serde_json::from_str::<serde_json::Value>(recorded) else {
        return false;
    };
    let Ok(expected) = serde_json::to_value(point.recorded_config()) else {
        return false;
    };
    without_map(recorded) == without_map(expected)
}
