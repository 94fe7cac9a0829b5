//! The results directory as a store that never loses or mixes up results: files appear
//! atomically, concurrent writers never share one, and a file is trusted only after its
//! footer, rows and provenance have been checked.
//!
//! Every file's data depend only on the sweep's text and the configuration (SPEC §6): a run
//! that was killed and resumed, or split into shards, writes the same data pages as an
//! uninterrupted run. What does vary, the wall time, is kept in the key-value metadata with
//! the rest of the provenance (`tics.version`, `tics.commit`, `tics.sweep`, `tics.config`…).
//!
//! Files appear atomically: each is written to a hidden temporary file of its writer's own
//! next to it (`.NAME.<pid>-<n>.tmp`), synced, then renamed, so a file that exists is complete
//! and concurrent writers never share a temporary file. A file is trusted only after
//! [`inspect`] and [`judge`] have read its footer, counted its rows and compared its provenance
//! ([`Identity`]: normalised configuration, stream key, [`RESULTS_VERSION`]) with what it
//! should hold; the rules of resuming, reusing and moving files aside are in
//! `sweeps/README.md`.

use std::collections::HashMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use arrow::array::{RecordBatch, UInt32Array};
use arrow::datatypes::SchemaRef;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use super::dataset::{arrow_error, Kind};
use crate::domain::Domain;
use crate::engine::SessionRange;
use crate::shell::sweep::{Point, Sweep};
use crate::Error;

/// Rows per Parquet row group. A paper configuration has at most 2000 session rows and 1000
/// curve rows, so such a file is one row group; the limit bounds the writer's memory for
/// bigger sweeps and for the episodes files (10^6 rows at the paper's scale, written in
/// batches of this many rows) while keeping groups large enough for fast scans.
pub const ROW_GROUP_ROWS: usize = 64 * 1024;

/// zstd's level: 3 is zstd's own default, a good ratio at a speed far above the simulator's
/// output rate.
pub const ZSTD_LEVEL: i32 = 3;

/// The manifest that marks a results directory as a sweep's.
pub const MANIFEST: &str = "sweep.toml";

/// The crate's version, as written to `tics.version`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The version of the results: bumped whenever the same configuration and seed give other
/// numbers (an engine or measure change) or the files change meaning, independently of the
/// crate's version. Every file records it (`tics.results_version`); a resumed sweep redoes a
/// file of another version, and `tics report` refuses to merge files of several versions.
///
/// Version 2: parameters a model ignores are normalised away (SPEC §6), which changed the
/// sessions of such configurations, and are written as null.
/// Version 3: the measures' columns gain `horizon` and `convergence` (SPEC §5's alternative
/// readings), so a file of version 2 lacks columns its configuration now has.
/// Version 4: the configuration columns gain the teacher and learner variants of SPEC §9
/// (`protocol`, `ask-below`, `signals-per-action`, `signal-choice`, `teacher-policy`); at
/// their defaults every session is as in version 3.
///
/// Version 5: the sessions files gain the columns of what a session did
/// (`negative_feedback_total`, `states_visited`, `undesired_states_visited`, `undesired_steps`,
/// `values_learned`), and the configuration columns the robot experiment's and the last
/// variants' parameters; at their defaults every session is as in version 4.
pub const RESULTS_VERSION: u32 = 5;

/// The git commit the binary was built from, when `build.rs` could find one.
pub const COMMIT: Option<&str> = option_env!("TICS_COMMIT");

/// What a configuration's files must say about themselves to count as its results: the
/// recorded configuration, the stream key, the results version and the row counts. Files
/// are matched by this, never by their name or the sweep file's text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Identity {
    pub sweep_name: String,
    /// [`Point::recorded_config`] as JSON, as `tics.config` holds it.
    pub config: String,
    /// [`crate::config::Config::stream_key`], as `tics.stream_key` holds it (16 hex digits).
    pub stream_key: String,
    /// The domain's criteria, in order, as `tics.criteria` holds them (`sort4,sort5`).
    pub criteria: String,
    /// sessions × criteria.
    pub sessions_rows: u64,
    /// One per episode.
    pub curves_rows: u64,
    /// sessions × episodes.
    pub episodes_rows: u64,
    /// The sessions a part holds, as `tics.sessions_range` records them; `None` for a whole
    /// configuration's files, which record no range.
    pub part: Option<SessionRange>,
}

impl Identity {
    pub fn of(sweep: &Sweep, point: &Point, domain: &Domain) -> Identity {
        let config = point.recorded_config();
        Identity {
            sweep_name: sweep.name.clone(),
            config: serde_json::to_string(&config).unwrap_or_default(),
            stream_key: format!("{:016x}", point.config.stream_key(domain)),
            criteria: domain
                .criteria
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(","),
            sessions_rows: u64::from(config.sessions) * domain.criteria.len() as u64,
            curves_rows: u64::from(config.episodes),
            episodes_rows: u64::from(config.sessions) * u64::from(config.episodes),
            part: None,
        }
    }

    /// The identity of the files that hold `part` of this configuration's sessions (`None`:
    /// all of them, this identity): a part's rows are its range's.
    pub fn part(&self, part: Option<SessionRange>) -> Identity {
        let Some(range) = part else {
            return self.clone();
        };
        let criteria = self.criteria.split(',').count() as u64;
        Identity {
            sessions_rows: u64::from(range.len()) * criteria,
            episodes_rows: u64::from(range.len()) * self.curves_rows,
            part: Some(range),
            ..self.clone()
        }
    }

    pub fn rows(&self, kind: Kind) -> u64 {
        match kind {
            Kind::Sessions => self.sessions_rows,
            Kind::Curves => self.curves_rows,
            Kind::Episodes => self.episodes_rows,
        }
    }

    /// Files with equal keys hold equal results but for `config_index`, wherever they lie.
    pub fn key(&self) -> String {
        format!("{RESULTS_VERSION}\n{}\n{}", self.config, self.stream_key)
    }
}

/// The footer key that records the sessions a part holds, `A..B`; whole files have none.
pub const SESSIONS_RANGE: &str = "tics.sessions_range";

/// The key-value metadata of a configuration's files (of its part, when `identity` is a
/// part's).
pub fn provenance(
    sweep: &Sweep,
    point: &Point,
    identity: &Identity,
    domain: &Domain,
    wall_seconds: f64,
) -> Vec<KeyValue> {
    let mut kv = vec![
        KeyValue::new("tics.version".into(), VERSION.to_string()),
        KeyValue::new("tics.results_version".into(), RESULTS_VERSION.to_string()),
    ];
    if let Some(commit) = COMMIT {
        kv.push(KeyValue::new("tics.commit".into(), commit.to_string()));
    }
    kv.extend([
        KeyValue::new("tics.sweep".into(), sweep.text.clone()),
        KeyValue::new("tics.sweep_name".into(), sweep.name.clone()),
        KeyValue::new("tics.seed".into(), sweep.seed.to_string()),
        KeyValue::new("tics.experiment".into(), point.experiment.clone()),
        KeyValue::new("tics.config_index".into(), point.config_index.to_string()),
        KeyValue::new("tics.config".into(), identity.config.clone()),
        KeyValue::new(
            "tics.inert".into(),
            point.config.inert_parameters().join(","),
        ),
        KeyValue::new("tics.stream_key".into(), identity.stream_key.clone()),
        KeyValue::new("tics.criteria".into(), identity.criteria.clone()),
        KeyValue::new("tics.domain".into(), domain.fingerprint().to_string()),
        KeyValue::new("tics.wall_seconds".into(), format!("{wall_seconds:.3}")),
    ]);
    if let Some(range) = identity.part {
        kv.push(KeyValue::new(SESSIONS_RANGE.into(), range.to_string()));
    }
    kv
}

/// How every file is written: zstd, dictionaries (strings and the constant configuration
/// columns shrink to almost nothing), [`ROW_GROUP_ROWS`], and the provenance as the
/// footer's key-value metadata.
fn writer_properties(path: &Path, metadata: Vec<KeyValue>) -> Result<WriterProperties, Error> {
    let level = ZstdLevel::try_new(ZSTD_LEVEL).map_err(|e| arrow_error(path, e))?;
    Ok(WriterProperties::builder()
        .set_compression(Compression::ZSTD(level))
        .set_dictionary_enabled(true)
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .set_key_value_metadata(Some(metadata))
        .build())
}

/// Numbers this process's temporary files, so that no two writers — threads here, or other
/// processes, whose pid differs — ever share one.
static TEMPORARIES: AtomicU64 = AtomicU64::new(0);

/// The temporary files this process is writing now, removed by
/// [`remove_temporaries_in_progress`] when the process is stopped.
static IN_PROGRESS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// A fresh hidden temporary file beside `path`: `.NAME.<pid>-<n>.tmp`.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let n = TEMPORARIES.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()))
}

/// The process that writes temporary file `name`, if `name` is one of [`temporary_path`]'s.
fn temporary_owner(name: &str) -> Option<u32> {
    let stem = name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (_, tail) = stem.rsplit_once('.')?;
    let (pid, n) = tail.split_once('-')?;
    n.parse::<u64>().ok()?;
    pid.parse().ok()
}

/// Whether process `pid` still runs. Without `/proc` nothing can be told, and a
/// temporary file is kept rather than pulled from under a live writer.
fn process_alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.is_dir() || proc.join(pid.to_string()).exists()
}

/// Removes the temporary files this process is writing (on Ctrl-C, before it exits).
pub fn remove_temporaries_in_progress() {
    let list = IN_PROGRESS.lock().unwrap_or_else(|e| e.into_inner());
    for path in list.iter() {
        let _ = fs::remove_file(path);
    }
}

/// A temporary file listed in [`IN_PROGRESS`] while it lives, and removed if the write fails.
struct Temporary(PathBuf);

impl Temporary {
    fn new(path: PathBuf) -> Temporary {
        IN_PROGRESS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(path.clone());
        Temporary(path)
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        // After a successful rename there is nothing left to remove.
        let _ = fs::remove_file(&self.0);
        IN_PROGRESS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|p| p != &self.0);
    }
}

/// Writes `batches` to `path` so that `path` either does not exist or is complete: a
/// temporary file of its own in the same directory, fsync, rename, fsync of the directory.
/// Two writers of the same path both publish complete files, the last one staying.
pub fn write_parquet(
    path: &Path,
    batches: &[RecordBatch],
    metadata: Vec<KeyValue>,
) -> Result<(), Error> {
    let Some(first) = batches.first() else {
        return Err(arrow_error(path, "no data to write"));
    };
    write_parquet_batches(
        path,
        first.schema(),
        batches.iter().cloned().map(Ok),
        metadata,
    )
}

/// [`write_parquet`] for batches of `schema` made one at a time, so that a large file is
/// written without holding all of its rows as Arrow arrays at once. A batch that fails
/// leaves no file.
pub fn write_parquet_batches(
    path: &Path,
    schema: SchemaRef,
    batches: impl IntoIterator<Item = Result<RecordBatch, Error>>,
    metadata: Vec<KeyValue>,
) -> Result<(), Error> {
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let tmp = Temporary::new(temporary_path(path));
    // Errors name the file being published, which is what the user knows.
    let file = File::create(&tmp.0).map_err(|e| Error::io(path, e))?;
    // The provenance goes in the footer's key-value metadata (DuckDB's
    // `parquet_kv_metadata`, pyarrow's `ParquetFile(..).metadata.metadata`) and on the
    // embedded Arrow schema (`pyarrow.parquet.read_schema(..).metadata`, arrow-rs).
    let provenance: HashMap<String, String> = metadata
        .iter()
        .filter_map(|kv| kv.value.clone().map(|v| (kv.key.clone(), v)))
        .collect();
    let props = writer_properties(path, metadata)?;
    let schema = Arc::new(schema.as_ref().clone().with_metadata(provenance));
    let mut writer = ArrowWriter::try_new(file, schema.clone(), Some(props))
        .map_err(|e| write_error(path, e))?;
    for batch in batches {
        let batch = batch?
            .with_schema(schema.clone())
            .map_err(|e| arrow_error(&tmp.0, e))?;
        writer.write(&batch).map_err(|e| write_error(path, e))?;
    }
    let file = writer.into_inner().map_err(|e| write_error(path, e))?;
    file.sync_all().map_err(|e| Error::io(path, e))?;
    drop(file);
    fs::rename(&tmp.0, path).map_err(|e| Error::io(path, e))?;
    sync_dir(dir)
}

/// A failed write: the parquet writer wraps the I/O error, which is what it is.
fn write_error(path: &Path, e: parquet::errors::ParquetError) -> Error {
    match e {
        parquet::errors::ParquetError::External(inner) => {
            match inner.downcast::<std::io::Error>() {
                Ok(io) => Error::io(path, *io),
                Err(other) => arrow_error(path, other),
            }
        }
        other => Error::io(path, std::io::Error::other(other.to_string())),
    }
}

/// Makes a rename in `dir` durable (a no-op where directories cannot be opened).
fn sync_dir(dir: &Path) -> Result<(), Error> {
    match File::open(dir) {
        Ok(d) => d.sync_all().or(Ok(())),
        Err(_) => Ok(()),
    }
}

/// What a Parquet file's footer says about it.
#[derive(Clone, Debug)]
pub struct FileInfo {
    pub rows: u64,
    /// The footer's key-value metadata.
    pub metadata: HashMap<String, String>,
}

impl FileInfo {
    /// The results version the file was written with: `None` for a file that `tics` did not
    /// write, 1 for a `tics` file from before versions were recorded.
    pub fn results_version(&self) -> Option<u32> {
        match self.metadata.get("tics.results_version") {
            Some(v) => v.parse().ok(),
            None => self.metadata.contains_key("tics.version").then_some(1),
        }
    }

    pub fn get(&self, key: &str) -> &str {
        self.metadata.get(key).map_or("", String::as_str)
    }
}

/// Reads the footer of `path`. A zero-byte, truncated or non-Parquet file gives the reason.
pub fn inspect(path: &Path) -> Result<FileInfo, String> {
    let file = File::open(path).map_err(|e| format!("cannot be opened: {e}"))?;
    let size = file.metadata().map_or(0, |m| m.len());
    if size == 0 {
        return Err("is empty (zero bytes)".to_string());
    }
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| {
        format!("is not a complete Parquet file ({size} bytes; truncated or foreign): {e}")
    })?;
    let meta = builder.metadata().file_metadata();
    let metadata = meta
        .key_value_metadata()
        .map(|kv| {
            kv.iter()
                .filter_map(|kv| kv.value.clone().map(|v| (kv.key.clone(), v)))
                .collect()
        })
        .unwrap_or_default();
    Ok(FileInfo {
        rows: u64::try_from(meta.num_rows()).unwrap_or(0),
        metadata,
    })
}

/// Whether a file holds the results it should.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The results of the expected configuration, complete.
    Valid,
    /// Unreadable, truncated, foreign or with the wrong number of rows.
    Bad(String),
    /// Complete results of another configuration, or of another results version.
    Superseded(String),
}

/// Judges `info` (or the reason it could not be read) as the `kind` file of `identity`.
pub fn judge(info: &Result<FileInfo, String>, identity: &Identity, kind: Kind) -> Verdict {
    let info = match info {
        Ok(info) => info,
        Err(why) => return Verdict::Bad(why.clone()),
    };
    let Some(version) = info.results_version() else {
        return Verdict::Bad("was not written by `tics sweep` (no tics.* provenance)".to_string());
    };
    if version != RESULTS_VERSION {
        return Verdict::Superseded(format!(
            "was written with results version {version}; this tics writes version {RESULTS_VERSION}"
        ));
    }
    if info.get("tics.sweep_name") != identity.sweep_name {
        return Verdict::Superseded(format!(
            "belongs to sweep `{}`",
            info.get("tics.sweep_name")
        ));
    }
    if info.get("tics.config") != identity.config {
        return Verdict::Superseded(format!(
            "holds another configuration: {}",
            info.get("tics.config")
        ));
    }
    if info.get("tics.stream_key") != identity.stream_key {
        return Verdict::Superseded(format!(
            "was simulated on other tables (stream key {}, now {}): the map changed",
            info.get("tics.stream_key"),
            identity.stream_key
        ));
    }
    let range = identity.part.map_or_else(String::new, |r| r.to_string());
    if info.get(SESSIONS_RANGE) != range {
        let held = match info.get(SESSIONS_RANGE) {
            "" => "all sessions".to_string(),
            other => format!("sessions {other}"),
        };
        return Verdict::Bad(format!(
            "holds {held} where its name says {}",
            identity
                .part
                .map_or_else(|| "all sessions".to_string(), |r| format!("sessions {r}"))
        ));
    }
    let expected = identity.rows(kind);
    if info.rows != expected {
        return Verdict::Bad(format!(
            "has {} rows where the configuration gives {expected}",
            info.rows
        ));
    }
    Verdict::Valid
}

/// What a dataset file's name says: the configuration, and the part of its sessions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FileName {
    pub config_index: u32,
    /// `None`: the whole configuration.
    pub part: Option<SessionRange>,
}

impl FileName {
    /// Reads `config-0007.parquet` or `config-0007.part-000-250.parquet`; `None` for a name
    /// of another form (or a part whose range is empty).
    pub fn of(path: &Path) -> Option<FileName> {
        let name = path.file_name()?.to_str()?.strip_suffix(".parquet")?;
        let rest = name.strip_prefix("config-")?;
        let (index, part) = match rest.split_once(".part-") {
            None => (rest, None),
            Some((index, range)) => {
                let (a, b) = range.split_once('-')?;
                let range = SessionRange {
                    start: a.parse().ok()?,
                    end: b.parse().ok()?,
                };
                if range.is_empty() {
                    return None;
                }
                (index, Some(range))
            }
        };
        if index.is_empty() || !index.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        Some(FileName {
            config_index: index.parse().ok()?,
            part,
        })
    }
}

/// Whether `ranges` cover `0..sessions` exactly: every session once, no gap, no overlap.
pub fn tiles(ranges: &[SessionRange], sessions: u32) -> bool {
    let mut sorted = ranges.to_vec();
    sorted.sort_unstable();
    let mut next = 0;
    for r in sorted {
        if r.start != next {
            return false;
        }
        next = r.end;
    }
    next == sessions && sessions > 0
}

/// Whether `dir` holds valid files of `part` of `point` (a part is also done when the whole
/// configuration's files are valid; a whole configuration when valid parts tile it).
pub fn unit_done(
    dir: &ResultsDir,
    sweep: &Sweep,
    point: &Point,
    part: Option<SessionRange>,
    domain: &Domain,
) -> bool {
    let identity = Identity::of(sweep, point, domain);
    let valid = |part: Option<SessionRange>| {
        Kind::of(point).iter().all(|&kind| {
            let path = dir.part_path(kind, point, part);
            path.is_file() && judge(&inspect(&path), &identity.part(part), kind) == Verdict::Valid
        })
    };
    if valid(None) {
        return true;
    }
    match part {
        Some(range) => valid(Some(range)),
        None => {
            let ranges: Vec<SessionRange> = dir
                .parts_of(Kind::Sessions, point)
                .unwrap_or_default()
                .into_iter()
                .map(|(r, _)| r)
                .collect();
            tiles(&ranges, point.config.sessions) && ranges.iter().all(|&r| valid(Some(r)))
        }
    }
}

/// What [`adopt`] did.
#[derive(Clone, Debug, Default)]
pub struct Adopted {
    /// Files written into the directory.
    pub written: usize,
    /// Files already there, valid, and kept.
    pub kept: usize,
    /// One line per file, and per invalid file moved aside.
    pub notes: Vec<String>,
}

/// Publishes into `dir` the files of `src`, a results directory that `tics sweep` of the
/// same sweep text wrote (`src`'s manifest must be `sweep`'s very text). Every file of `src`
/// is verified first — its name names a configuration of the sweep in its experiment's
/// partition, its footer's identity is that configuration's (or that part's), its rows are
/// there and readable — and one that is not refuses the whole adoption before `dir` is
/// touched. Then `dir` is claimed as `tics sweep` claims it, and each file is copied by the
/// same atomic rule (temporary file, fsync, rename): a valid file already there is kept, an
/// invalid one moved aside to `DIR/superseded/<time>/`.
pub fn adopt<'d>(
    dir: &ResultsDir,
    src: &Path,
    sweep: &Sweep,
    domain_of: &dyn Fn(&Point) -> &'d Domain,
) -> Result<Adopted, Error> {
    let source = ResultsDir::new(src);
    match source.owner()? {
        Some(text) if text == sweep.text => {}
        Some(_) => {
            return Err(Error::dataset(
                src,
                format!("its {MANIFEST} is not the text of {} (another or an edited sweep); adopt only what `tics sweep` of this very file wrote", sweep.source),
            ))
        }
        None => {
            return Err(Error::dataset(
                src,
                format!("has no {MANIFEST}, so it is not a results directory of `tics sweep`; give the directory a worker's `tics sweep FILE --out SRC` wrote"),
            ))
        }
    }
    let mut verified: Vec<(PathBuf, PathBuf, Kind, Identity)> = Vec::new();
    for kind in Kind::ALL {
        for path in source.files(kind)? {
            let refuse = |why: String| {
                Error::dataset(&path, format!("{why}; nothing was adopted: rerun the unit into a fresh directory and adopt that"))
            };
            let name = FileName::of(&path)
                .ok_or_else(|| refuse("is not named as a configuration's file".to_string()))?;
            let experiment = path
                .parent()
                .and_then(|p| p.file_name())
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_prefix("experiment="))
                .unwrap_or_default();
            let point = sweep
                .points
                .get(name.config_index as usize)
                .filter(|p| p.experiment == experiment)
                .ok_or_else(|| {
                    refuse(format!(
                        "names configuration {} of experiment `{experiment}`, which the sweep does not have",
                        name.config_index
                    ))
                })?;
            if let Some(range) = name.part {
                if range.end > point.config.sessions {
                    return Err(refuse(format!(
                        "names sessions {range}, beyond the configuration's {}",
                        point.config.sessions
                    )));
                }
            }
            let identity = Identity::of(sweep, point, domain_of(point)).part(name.part);
            let info = inspect(&path);
            if let Verdict::Bad(why) | Verdict::Superseded(why) = judge(&info, &identity, kind) {
                return Err(refuse(why));
            }
            let info = info.map_err(&refuse)?;
            if info.get("tics.config_index") != point.config_index.to_string() {
                return Err(refuse(format!(
                    "holds config_index {} but is named {}",
                    info.get("tics.config_index"),
                    point.config_index
                )));
            }
            read_all(&path).map_err(refuse)?;
            let target = dir.part_path(kind, point, name.part);
            verified.push((path.clone(), target, kind, identity));
        }
    }
    dir.claim(sweep, false)?;
    let stamp = superseded_stamp();
    let mut adopted = Adopted::default();
    for (from, target, kind, identity) in verified {
        if target.is_file() {
            match judge(&inspect(&target), &identity, kind) {
                Verdict::Valid => {
                    adopted.kept += 1;
                    continue;
                }
                Verdict::Bad(why) | Verdict::Superseded(why) => {
                    if let Some(to) = dir.move_aside(&target, &stamp)? {
                        adopted.notes.push(format!(
                            "{} {why}; moved to {}",
                            target.display(),
                            to.display()
                        ));
                    }
                }
            }
        }
        copy_file(&from, &target)?;
        adopted.notes.push(format!("adopted {}", target.display()));
        adopted.written += 1;
    }
    Ok(adopted)
}

/// Reads every row of `path`, so that a file with a sound footer but damaged pages is found.
fn read_all(path: &Path) -> Result<(), String> {
    let file = File::open(path).map_err(|e| format!("cannot be opened: {e}"))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| format!("cannot be read: {e}"))?;
    for batch in reader {
        batch.map_err(|e| format!("has rows that cannot be read: {e}"))?;
    }
    Ok(())
}

/// Copies `from` to `to` so that `to` either does not exist or is complete (as
/// [`write_parquet_batches`] publishes).
fn copy_file(from: &Path, to: &Path) -> Result<(), Error> {
    let dir = to.parent().unwrap_or_else(|| Path::new("."));
    fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let tmp = Temporary::new(temporary_path(to));
    fs::copy(from, &tmp.0).map_err(|e| Error::io(to, e))?;
    File::open(&tmp.0)
        .and_then(|f| f.sync_all())
        .map_err(|e| Error::io(to, e))?;
    fs::rename(&tmp.0, to).map_err(|e| Error::io(to, e))?;
    sync_dir(dir)
}

/// A sweep's results directory.
#[derive(Clone, Debug)]
pub struct ResultsDir {
    pub root: PathBuf,
}

/// What [`ResultsDir::claim`] found and did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Claim {
    /// A new (or empty) directory, now marked as the sweep's.
    Fresh,
    /// The sweep's own directory (same name and seed): finished configurations are kept.
    /// `edited` when the sweep's text differs from the one recorded, which is replaced.
    Resume { edited: bool },
    /// `--force`: the previous contents were moved to `moved_to`, nothing was deleted.
    MovedAside { moved_to: PathBuf },
}

/// The name and seed a sweep text gives itself, read without checking the rest.
fn identity_of(text: &str) -> Option<(String, u64)> {
    let table: toml::Table = text.parse().ok()?;
    let name = table.get("name")?.as_str()?.to_string();
    let seed = u64::try_from(table.get("seed")?.as_integer()?).ok()?;
    Some((name, seed))
}

impl ResultsDir {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        ResultsDir { root: root.into() }
    }

    pub fn path(&self, kind: Kind, point: &Point) -> PathBuf {
        self.part_path(kind, point, None)
    }

    /// The `kind` file of `part` of `point`'s sessions: `config-0003.parquet` for the whole
    /// configuration, `config-0003.part-000000-250000.parquet` for sessions `0..250000`,
    /// the numbers zero-padded to the width of the configuration's session count, so that
    /// the parts of a configuration list in session order. Parts lie in the same Hive
    /// partition as whole files, so every reader takes them as rows of one dataset.
    pub fn part_path(&self, kind: Kind, point: &Point, part: Option<SessionRange>) -> PathBuf {
        let name = match part {
            None => format!("{}.parquet", point.id()),
            Some(r) => {
                let w = point.config.sessions.to_string().len();
                format!("{}.part-{:0w$}-{:0w$}.parquet", point.id(), r.start, r.end)
            }
        };
        self.root
            .join(kind.dir())
            .join(format!("experiment={}", point.experiment))
            .join(name)
    }

    pub fn sessions_path(&self, point: &Point) -> PathBuf {
        self.path(Kind::Sessions, point)
    }

    pub fn curves_path(&self, point: &Point) -> PathBuf {
        self.path(Kind::Curves, point)
    }

    pub fn episodes_path(&self, point: &Point) -> PathBuf {
        self.path(Kind::Episodes, point)
    }

    /// The part files of `kind` of `point` in its partition, with their ranges, in session
    /// order.
    pub fn parts_of(
        &self,
        kind: Kind,
        point: &Point,
    ) -> Result<Vec<(SessionRange, PathBuf)>, Error> {
        let partition = self
            .root
            .join(kind.dir())
            .join(format!("experiment={}", point.experiment));
        let entries = match fs::read_dir(&partition) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(Error::io(&partition, e)),
        };
        let mut parts = Vec::new();
        for entry in entries {
            let path = entry.map_err(|e| Error::io(&partition, e))?.path();
            if let Some(FileName {
                config_index,
                part: Some(range),
            }) = FileName::of(&path)
            {
                if config_index == point.config_index {
                    parts.push((range, path));
                }
            }
        }
        parts.sort();
        Ok(parts)
    }

    /// Every published file of `kind`: `DIR/KIND/experiment=*/*.parquet`, sorted.
    pub fn files(&self, kind: Kind) -> Result<Vec<PathBuf>, Error> {
        let root = self.root.join(kind.dir());
        let mut files = Vec::new();
        let parts = match fs::read_dir(&root) {
            Ok(parts) => parts,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(files),
            Err(e) => return Err(Error::io(&root, e)),
        };
        for part in parts {
            let part = part.map_err(|e| Error::io(&root, e))?.path();
            let is_partition = part
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("experiment="));
            if !is_partition || !part.is_dir() {
                continue;
            }
            for file in fs::read_dir(&part).map_err(|e| Error::io(&part, e))? {
                let file = file.map_err(|e| Error::io(&part, e))?.path();
                let name = file
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                // Hidden names are the writers' temporary files.
                if !name.starts_with('.') && name.ends_with(".parquet") {
                    files.push(file);
                }
            }
        }
        files.sort();
        Ok(files)
    }

    /// Removes the temporary files left by writers that no longer run (a killed sweep),
    /// leaving those of live processes alone; returns what it removed.
    pub fn remove_stale_temporaries(&self) -> Vec<PathBuf> {
        let mut dirs = vec![self.root.clone()];
        for kind in Kind::ALL {
            if let Ok(parts) = fs::read_dir(self.root.join(kind.dir())) {
                dirs.extend(parts.filter_map(|p| p.ok().map(|p| p.path())));
            }
        }
        let mut removed = Vec::new();
        for dir in dirs {
            let Ok(entries) = fs::read_dir(&dir) else {
                continue;
            };
            for entry in entries.filter_map(Result::ok) {
                let name = entry.file_name().to_string_lossy().into_owned();
                let stale = match temporary_owner(&name) {
                    Some(pid) => !process_alive(pid),
                    // A temporary name of an older tics, which had no pid in it.
                    None => name.starts_with('.') && name.ends_with(".parquet.tmp"),
                };
                if stale && fs::remove_file(entry.path()).is_ok() {
                    removed.push(entry.path());
                }
            }
        }
        removed
    }

    /// Moves `path` (a file under the directory) to `DIR/superseded/<stamp>/`, at the same
    /// relative place, never over another file; `None` when it was gone already (another
    /// process moved it).
    pub fn move_aside(&self, path: &Path, stamp: &str) -> Result<Option<PathBuf>, Error> {
        let relative = path.strip_prefix(&self.root).unwrap_or(path);
        let base = self.root.join("superseded").join(stamp).join(relative);
        let dir = base.parent().unwrap_or(&self.root);
        fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let mut target = base.clone();
        for n in 1.. {
            match fs::hard_link(path, &target) {
                Ok(()) => break,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    target = base.with_extension(format!("{n}.parquet"));
                }
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
                Err(e) => return Err(Error::io(path, e)),
            }
        }
        match fs::remove_file(path) {
            Ok(()) => {}
            // Another process moved the same file at the same moment: one copy is kept.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(Error::io(path, e)),
        }
        sync_dir(dir)?;
        Ok(Some(target))
    }

    /// Writes the results in `from` as the `kind` file of `point`: the same rows with
    /// `point`'s `config_index`, and the provenance of `sweep` and `point`. Used when a
    /// configuration moved in the grid, or appears twice in it.
    pub fn copy_as(
        &self,
        from: &Path,
        kind: Kind,
        sweep: &Sweep,
        point: &Point,
    ) -> Result<(), Error> {
        let bad = |e: &dyn std::fmt::Display| Error::dataset(from, format!("cannot read: {e}"));
        let file = File::open(from).map_err(|e| Error::io(from, e))?;
        let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| bad(&e))?;
        let mut metadata: Vec<KeyValue> = builder
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .cloned()
            .unwrap_or_default();
        for kv in &mut metadata {
            let value = match kv.key.as_str() {
                "tics.sweep" => sweep.text.clone(),
                "tics.experiment" => point.experiment.clone(),
                "tics.config_index" => point.config_index.to_string(),
                _ => continue,
            };
            kv.value = Some(value);
        }
        // Batch by batch: an episodes file may hold 10^6 rows.
        let batches = builder.build().map_err(|e| bad(&e))?.map(|batch| {
            let batch = batch.map_err(|e| bad(&e))?;
            let mut columns = batch.columns().to_vec();
            columns[0] = Arc::new(UInt32Array::from(vec![
                point.config_index;
                batch.num_rows()
            ]));
            RecordBatch::try_new(kind.schema(), columns).map_err(|e| bad(&e))
        });
        write_parquet_batches(&self.path(kind, point), kind.schema(), batches, metadata)
    }

    /// Makes the directory the sweep's, refusing one that holds anything else.
    ///
    /// A directory belongs to a sweep by name and seed, not by text: an edited sweep file
    /// resumes (its text replaces the recorded one) and each configuration is then judged
    /// by its own files. Nothing a user computed is ever deleted: a directory owned by
    /// another sweep, or one with files but no manifest, is refused; with `force` it is
    /// renamed to `DIR.old-<UTC time>` and a fresh one is started.
    ///
    /// Processes started at once may all claim a new directory: the manifest is linked into
    /// place from a temporary file of each one's own, which fails for all but the first,
    /// and the others then check that the winner's manifest names their sweep.
    pub fn claim(&self, sweep: &Sweep, force: bool) -> Result<Claim, Error> {
        let manifest = self.root.join(MANIFEST);
        if self.root.exists() && !self.root.is_dir() {
            return Err(Error::dataset(
                &self.root,
                "is a file, not a directory; give --out a directory (new or this sweep's)",
            ));
        }
        // The listing comes before the manifest is read: a process that claims the
        // directory in between places its manifest before any other file, so files seen
        // without a manifest read afterwards are not a sweep's.
        let empty = self.is_empty()?;
        let mut claim = Claim::Fresh;
        match self.owner()? {
            Some(text) => match identity_of(&text) {
                Some((name, seed)) if name == sweep.name && seed == sweep.seed => {
                    let edited = text != sweep.text;
                    if edited {
                        self.write_manifest(&sweep.text, &manifest, true)?;
                    }
                    return Ok(Claim::Resume { edited });
                }
                other => {
                    let other = other.map_or_else(
                        || "another sweep".to_string(),
                        |(n, s)| format!("sweep `{n}` (seed {s})"),
                    );
                    let why = format!(
                        "holds the results of {other}, not of sweep `{}` (seed {}) as written in {}",
                        sweep.name, sweep.seed, sweep.source
                    );
                    claim = self.refuse_or_move(why, force)?;
                }
            },
            None if !empty => {
                claim = self.refuse_or_move(
                    format!("is not empty and has no {MANIFEST}, so it is not a sweep's results directory"),
                    force,
                )?;
            }
            None => {}
        }
        fs::create_dir_all(&self.root).map_err(|e| Error::io(&self.root, e))?;
        if self.write_manifest(&sweep.text, &manifest, false)? {
            return Ok(claim);
        }
        // Another process claimed the directory first: it must be for this sweep.
        match self.owner()?.as_deref().and_then(identity_of) {
            Some((name, seed)) if name == sweep.name && seed == sweep.seed => {
                Ok(Claim::Resume { edited: false })
            }
            _ => Err(Error::dataset(
                &self.root,
                format!(
                    "was claimed at the same moment by another sweep than `{}` (seed {}); give each sweep its own --out",
                    sweep.name, sweep.seed
                ),
            )),
        }
    }

    /// Makes the directory `sweep`'s for a writer that owns it alone (`tics run
    /// --episodes-out`): a new or empty directory, or one whose manifest is `sweep`'s very
    /// text, whose files are then written again with the same data. Anything else — another
    /// run's or sweep's results, or files without a manifest — is refused, since nothing a
    /// user computed is ever overwritten.
    pub fn claim_exact(&self, sweep: &Sweep) -> Result<(), Error> {
        let manifest = self.root.join(MANIFEST);
        let refuse = |why: &str| {
            Err(Error::dataset(
                &self.root,
                format!("{why}; give a new or empty directory"),
            ))
        };
        if self.root.exists() && !self.root.is_dir() {
            return refuse("is a file, not a directory");
        }
        // Listed before the manifest is read, as in `claim`.
        let empty = self.is_empty()?;
        match self.owner()? {
            Some(text) if text == sweep.text => return Ok(()),
            Some(_) => {
                return refuse(&format!(
                    "holds the results of another run or sweep (its {MANIFEST} describes another configuration)"
                ))
            }
            None if !empty => {
                return refuse(&format!(
                    "is not empty and has no {MANIFEST}, so it is not a results directory"
                ))
            }
            None => {}
        }
        fs::create_dir_all(&self.root).map_err(|e| Error::io(&self.root, e))?;
        if self.write_manifest(&sweep.text, &manifest, false)?
            || self.owner()?.is_some_and(|text| text == sweep.text)
        {
            return Ok(());
        }
        refuse("was claimed at the same moment by another run or sweep")
    }

    /// The manifest's text, if there is one.
    fn owner(&self) -> Result<Option<String>, Error> {
        let manifest = self.root.join(MANIFEST);
        match fs::read_to_string(&manifest) {
            Ok(text) => Ok(Some(text)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(Error::io(&manifest, e)),
        }
    }

    /// Whether the directory holds nothing but temporary files (it may not exist).
    fn is_empty(&self) -> Result<bool, Error> {
        match fs::read_dir(&self.root) {
            Ok(entries) => Ok(entries.filter_map(Result::ok).all(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.starts_with('.') && name.ends_with(".tmp")
            })),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(true),
            Err(e) => Err(Error::io(&self.root, e)),
        }
    }

    fn refuse_or_move(&self, why: String, force: bool) -> Result<Claim, Error> {
        if !force {
            return Err(Error::dataset(
                &self.root,
                format!("{why}; choose another directory with --out, or pass --force to move the old contents aside (nothing is deleted)"),
            ));
        }
        let moved_to = self.aside_path();
        fs::rename(&self.root, &moved_to).map_err(|e| Error::io(&moved_to, e))?;
        Ok(Claim::MovedAside { moved_to })
    }

    /// Writes the manifest through a temporary file of this process's own: replacing it
    /// (`replace`) by rename, or else linking it into place only if there is none yet.
    /// `false` when another process's manifest was there first.
    fn write_manifest(&self, text: &str, manifest: &Path, replace: bool) -> Result<bool, Error> {
        let tmp = Temporary::new(temporary_path(manifest));
        fs::write(&tmp.0, text).map_err(|e| Error::io(&tmp.0, e))?;
        File::open(&tmp.0)
            .and_then(|f| f.sync_all())
            .map_err(|e| Error::io(&tmp.0, e))?;
        let placed = if replace {
            fs::rename(&tmp.0, manifest).map_err(|e| Error::io(manifest, e))?;
            true
        } else {
            match fs::hard_link(&tmp.0, manifest) {
                Ok(()) => true,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => false,
                Err(e) => return Err(Error::io(manifest, e)),
            }
        };
        sync_dir(&self.root)?;
        Ok(placed)
    }

    /// A name for the old contents that does not exist yet: `DIR.old-20240131T120000Z`.
    fn aside_path(&self) -> PathBuf {
        let stamp = utc_stamp(SystemTime::now());
        let base = self.root.as_os_str().to_string_lossy().into_owned();
        let base = base.trim_end_matches('/');
        let mut candidate = PathBuf::from(format!("{base}.old-{stamp}"));
        let mut n = 1;
        while candidate.exists() {
            candidate = PathBuf::from(format!("{base}.old-{stamp}-{n}"));
            n += 1;
        }
        candidate
    }
}

/// The name of a `DIR/superseded/<stamp>` directory for files moved aside now.
pub fn superseded_stamp() -> String {
    format!("{}-{}", utc_stamp(SystemTime::now()), std::process::id())
}

/// `YYYYMMDDTHHMMSSZ` for `time`, without a date library.
fn utc_stamp(time: SystemTime) -> String {
    let secs = time.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rest) = (secs / 86_400, secs % 86_400);
    let (year, month, day) = civil_from_days(days as i64);
    format!(
        "{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z",
        rest / 3600,
        rest / 60 % 60,
        rest % 60
    )
}

/// The proleptic Gregorian date `days` after 1970-01-01 (the era-based conversion: 400-year
/// eras of 146 097 days, years starting in March so that leap days come last).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(19_753), (2024, 1, 31));
        assert_eq!(civil_from_days(19_782), (2024, 2, 29));
        let t = UNIX_EPOCH + std::time::Duration::from_secs(19_753 * 86_400 + 3_723);
        assert_eq!(utc_stamp(t), "20240131T010203Z");
    }
}
