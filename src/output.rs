//! The sweep dataset: one results directory per sweep, Parquet files per configuration
//! (SPEC §5 measures; the columns are documented in `analysis/README.md`, "The dataset").
//!
//! ```text
//! DIR/sweep.toml                                        the sweep's text: who owns DIR
//! DIR/sessions/experiment=NAME/config-0007.parquet      a row per (session, criterion)
//! DIR/curves/experiment=NAME/config-0007.parquet        a row per episode
//! ```
//!
//! The layout is Hive-partitioned: the `experiment` column comes from the path and is not
//! stored in the files, so polars, pyarrow and DuckDB read `DIR/sessions` as one table.
//!
//! Every file's data depend only on the sweep's text and the configuration (SPEC §6): a run
//! that was killed and resumed, or split into shards, writes the same data pages as an
//! uninterrupted run. What does vary, the wall time, is kept in the key-value metadata with
//! the rest of the provenance (`tics.version`, `tics.commit`, `tics.sweep`, `tics.config`…).
//!
//! Files appear atomically: each is written to a hidden `.NAME.tmp` next to it, synced, then
//! renamed, so a file that exists is complete. A configuration is done when both its files
//! exist ([`ResultsDir::is_done`]).

use std::collections::HashMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

use arrow::array::{
    ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array,
};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use crate::domain::Domain;
use crate::engine::Experiment;
use crate::sweep::{Point, Sweep};
use crate::Error;

/// Rows per Parquet row group. A paper configuration has at most 2000 session rows and 1000
/// curve rows, so a file is one row group; the limit only bounds the writer's memory for
/// bigger sweeps while keeping groups large enough for fast scans.
pub const ROW_GROUP_ROWS: usize = 64 * 1024;

/// zstd's level: 3 is zstd's own default, a good ratio at a speed far above the simulator's
/// output rate.
pub const ZSTD_LEVEL: i32 = 3;

/// The manifest that marks a results directory as a sweep's.
pub const MANIFEST: &str = "sweep.toml";

/// The crate's version, as written to `tics.version`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git commit the binary was built from, when `build.rs` could find one.
pub const COMMIT: Option<&str> = option_env!("TICS_COMMIT");

/// The configuration columns both datasets start with, `config_index` … `seed`.
fn config_fields() -> Vec<Field> {
    let mut fields = vec![
        Field::new("config_index", DataType::UInt32, false),
        Field::new("domain", DataType::Utf8, false),
        Field::new("map", DataType::Utf8, true),
        Field::new("model", DataType::Utf8, false),
        Field::new("decision", DataType::Utf8, false),
    ];
    for name in FLOAT_PARAMETERS {
        fields.push(Field::new(name, DataType::Float64, false));
    }
    fields.extend([
        Field::new("sessions", DataType::UInt32, false),
        Field::new("episodes", DataType::UInt32, false),
        Field::new("max_steps", DataType::UInt32, false),
        Field::new("seed", DataType::UInt64, false),
    ]);
    fields
}

/// The floating-point parameters, in column order.
pub const FLOAT_PARAMETERS: [&str; 9] = [
    "instruction_rate",
    "instruction_error",
    "feedback_rate",
    "feedback_error",
    "gamma",
    "alpha",
    "beta",
    "epsilon",
    "epsilon_decay",
];

/// The schema of `DIR/sessions`: one row per (session, criterion).
pub fn sessions_schema() -> SchemaRef {
    let mut fields = config_fields();
    fields.extend([
        Field::new("session", DataType::UInt32, false),
        Field::new("criterion", DataType::Utf8, false),
        Field::new("converged", DataType::Boolean, false),
        Field::new("stable_episodes", DataType::UInt32, false),
        Field::new("convergence_episode", DataType::UInt32, true),
        Field::new("steps_to_convergence", DataType::UInt64, true),
        Field::new("feedback_to_convergence", DataType::UInt64, true),
        Field::new("instructions_total", DataType::UInt64, false),
        Field::new("feedback_total", DataType::UInt64, false),
        Field::new("steps_total", DataType::UInt64, false),
        Field::new("episodes_cut", DataType::UInt32, false),
        Field::new("diverged", DataType::Boolean, false),
    ]);
    Arc::new(Schema::new(fields))
}

/// The schema of `DIR/curves`: one row per episode.
///
/// The configuration's `sessions` column is also the number of sessions behind each
/// episode's statistics (every session runs every episode), so it is not repeated.
pub fn curves_schema() -> SchemaRef {
    let mut fields = config_fields();
    fields.push(Field::new("stable_episodes", DataType::UInt32, false));
    fields.push(Field::new("episode", DataType::UInt32, false));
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
        fields.push(Field::new(name, DataType::Float64, false));
    }
    Arc::new(Schema::new(fields))
}

/// The configuration columns for `rows` rows.
fn config_columns(point: &Point, rows: usize) -> Vec<ArrayRef> {
    let c = &point.config;
    let map = c.map.as_ref().map(|m| m.display().to_string());
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt32Array::from(vec![point.config_index; rows])),
        Arc::new(StringArray::from(vec![c.domain.name(); rows])),
        Arc::new(StringArray::from(vec![map.as_deref(); rows])),
        Arc::new(StringArray::from(vec![c.model.to_string(); rows])),
        Arc::new(StringArray::from(vec![c.decision.name(); rows])),
    ];
    for value in [
        c.instruction_rate,
        c.instruction_error,
        c.feedback_rate,
        c.feedback_error,
        c.gamma,
        c.alpha,
        c.beta,
        c.epsilon,
        c.epsilon_decay,
    ] {
        columns.push(Arc::new(Float64Array::from(vec![value; rows])));
    }
    columns.extend([
        Arc::new(UInt32Array::from(vec![c.sessions; rows])) as ArrayRef,
        Arc::new(UInt32Array::from(vec![c.episodes; rows])),
        Arc::new(UInt32Array::from(vec![c.max_steps; rows])),
        Arc::new(UInt64Array::from(vec![c.seed; rows])),
    ]);
    columns
}

fn arrow_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::dataset(path, format!("cannot build the Parquet data: {e}"))
}

/// The sessions table of one configuration: sessions in order, criteria in the domain's
/// order within each session.
pub fn sessions_batch(
    point: &Point,
    domain: &Domain,
    experiment: &Experiment,
) -> Result<RecordBatch, Error> {
    let criteria = &domain.criteria;
    let rows = experiment.sessions.len() * criteria.len();
    let mut columns = config_columns(point, rows);
    let each = |f: &dyn Fn(&crate::metrics::SessionResult, usize) -> Option<u64>| {
        experiment
            .sessions
            .iter()
            .flat_map(|s| (0..criteria.len()).map(move |c| (s, c)))
            .map(|(s, c)| f(s, c))
            .collect::<Vec<_>>()
    };
    let u32s = |v: Vec<Option<u64>>| -> ArrayRef {
        Arc::new(
            v.into_iter()
                .map(|x| x.map(|x| x as u32))
                .collect::<UInt32Array>(),
        )
    };
    let u64s = |v: Vec<Option<u64>>| -> ArrayRef { Arc::new(UInt64Array::from(v)) };
    let stable = u64::from(point.config.stable_episodes);
    columns.push(u32s(each(&|s, _| Some(u64::from(s.session)))));
    columns.push(Arc::new(StringArray::from_iter_values(
        experiment
            .sessions
            .iter()
            .flat_map(|_| criteria.iter().map(|c| c.name.as_str())),
    )));
    columns.push(Arc::new(BooleanArray::from(
        each(&|s, c| Some(u64::from(s.convergence[c].is_some())))
            .into_iter()
            .map(|x| x == Some(1))
            .collect::<Vec<bool>>(),
    )));
    columns.push(u32s(each(&|_, _| Some(stable))));
    columns.push(u32s(each(&|s, c| {
        s.convergence[c].map(|k| u64::from(k.episode))
    })));
    columns.push(u64s(each(&|s, c| s.convergence[c].map(|k| k.steps))));
    columns.push(u64s(each(&|s, c| s.convergence[c].map(|k| k.feedback))));
    columns.push(u64s(each(&|s, _| Some(s.instructions_total))));
    columns.push(u64s(each(&|s, _| Some(s.feedback_total))));
    columns.push(u64s(each(&|s, _| Some(s.steps_total))));
    columns.push(u32s(each(&|s, _| Some(u64::from(s.episodes_cut)))));
    columns.push(Arc::new(BooleanArray::from_iter(
        experiment
            .sessions
            .iter()
            .flat_map(|s| criteria.iter().map(|_| Some(s.diverged))),
    )));
    RecordBatch::try_new(sessions_schema(), columns).map_err(|e| arrow_error(Path::new(""), e))
}

/// The learning curves of one configuration, one row per episode.
pub fn curves_batch(point: &Point, experiment: &Experiment) -> Result<RecordBatch, Error> {
    let curves = experiment.curves.curves();
    let rows = curves.len();
    let mut columns = config_columns(point, rows);
    columns.push(Arc::new(UInt32Array::from(vec![
        point
            .config
            .stable_episodes;
        rows
    ])));
    columns.push(Arc::new(UInt32Array::from_iter_values(
        curves.iter().map(|c| c.episode),
    )));
    let stats: [fn(&crate::metrics::CurvePoint) -> f64; 8] = [
        |c| c.median,
        |c| c.min,
        |c| c.max,
        |c| c.p10,
        |c| c.p90,
        |c| c.mean,
        |c| c.mean_feedback,
        |c| c.mean_instructions,
    ];
    for stat in stats {
        columns.push(Arc::new(Float64Array::from_iter_values(
            curves.iter().map(stat),
        )));
    }
    RecordBatch::try_new(curves_schema(), columns).map_err(|e| arrow_error(Path::new(""), e))
}

/// The key-value metadata of a configuration's files.
pub fn provenance(sweep: &Sweep, point: &Point, wall_seconds: f64) -> Vec<KeyValue> {
    let mut kv = vec![KeyValue::new("tics.version".into(), VERSION.to_string())];
    if let Some(commit) = COMMIT {
        kv.push(KeyValue::new("tics.commit".into(), commit.to_string()));
    }
    kv.extend([
        KeyValue::new("tics.sweep".into(), sweep.text.clone()),
        KeyValue::new("tics.sweep_name".into(), sweep.name.clone()),
        KeyValue::new("tics.seed".into(), sweep.seed.to_string()),
        KeyValue::new(
            "tics.config".into(),
            serde_json::to_string(&point.config).unwrap_or_default(),
        ),
        KeyValue::new("tics.wall_seconds".into(), format!("{wall_seconds:.3}")),
    ]);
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

/// The hidden temporary file `path` is written to before it is renamed into place.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.tmp"))
}

/// Writes `batch` to `path` so that `path` either does not exist or is complete: a
/// temporary file in the same directory, fsync, rename, fsync of the directory.
pub fn write_parquet(
    path: &Path,
    batch: &RecordBatch,
    metadata: Vec<KeyValue>,
) -> Result<(), Error> {
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let tmp = temporary_path(path);
    let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    // The provenance goes in the footer's key-value metadata (DuckDB's
    // `parquet_kv_metadata`, pyarrow's `ParquetFile(..).metadata.metadata`) and on the
    // embedded Arrow schema (`pyarrow.parquet.read_schema(..).metadata`, arrow-rs).
    let provenance: HashMap<String, String> = metadata
        .iter()
        .filter_map(|kv| kv.value.clone().map(|v| (kv.key.clone(), v)))
        .collect();
    let props = writer_properties(path, metadata)?;
    let schema = Arc::new(batch.schema().as_ref().clone().with_metadata(provenance));
    let batch = batch
        .clone()
        .with_schema(schema.clone())
        .map_err(|e| arrow_error(&tmp, e))?;
    let mut writer =
        ArrowWriter::try_new(file, schema, Some(props)).map_err(|e| arrow_error(&tmp, e))?;
    writer.write(&batch).map_err(|e| arrow_error(&tmp, e))?;
    let file = writer.into_inner().map_err(|e| arrow_error(&tmp, e))?;
    file.sync_all().map_err(|e| Error::io(&tmp, e))?;
    drop(file);
    fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
    sync_dir(dir)
}

/// Makes a rename in `dir` durable (a no-op where directories cannot be opened).
fn sync_dir(dir: &Path) -> Result<(), Error> {
    match File::open(dir) {
        Ok(d) => d.sync_all().or(Ok(())),
        Err(_) => Ok(()),
    }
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
    /// The sweep's own directory: finished configurations are kept.
    Resume,
    /// `--force`: the previous contents were moved to `moved_to`, nothing was deleted.
    MovedAside { moved_to: PathBuf },
}

impl ResultsDir {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        ResultsDir { root: root.into() }
    }

    pub fn sessions_path(&self, point: &Point) -> PathBuf {
        self.root
            .join("sessions")
            .join(format!("experiment={}", point.experiment))
            .join(format!("{}.parquet", point.id()))
    }

    pub fn curves_path(&self, point: &Point) -> PathBuf {
        self.root
            .join("curves")
            .join(format!("experiment={}", point.experiment))
            .join(format!("{}.parquet", point.id()))
    }

    /// Whether the point's files are both in place (each is complete by construction).
    pub fn is_done(&self, point: &Point) -> bool {
        self.sessions_path(point).is_file() && self.curves_path(point).is_file()
    }

    /// Makes the directory the sweep's, refusing one that holds anything else.
    ///
    /// Nothing a user computed is ever deleted: a directory owned by another sweep (other
    /// text, hence other name or seed), or one with files but no manifest, is refused; with
    /// `force` it is renamed to `DIR.old-<UTC time>` and a fresh one is started.
    pub fn claim(&self, sweep: &Sweep, force: bool) -> Result<Claim, Error> {
        let manifest = self.root.join(MANIFEST);
        let owner = match fs::read_to_string(&manifest) {
            Ok(text) => Some(text),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(Error::io(&manifest, e)),
        };
        let empty = match fs::read_dir(&self.root) {
            Ok(mut entries) => entries.next().is_none(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => true,
            Err(e) => return Err(Error::io(&self.root, e)),
        };
        if owner.as_deref() == Some(sweep.text.as_str()) {
            return Ok(Claim::Resume);
        }
        let mut claim = Claim::Fresh;
        if !empty {
            if !force {
                let why = match &owner {
                    Some(text) => {
                        let other = crate::sweep::parse("the manifest", text, Path::new(""))
                            .map(|s| format!("sweep `{}` (seed {})", s.name, s.seed))
                            .unwrap_or_else(|_| "another sweep".to_string());
                        format!(
                            "holds the results of {other}, not of sweep `{}` (seed {}) as written in {}",
                            sweep.name, sweep.seed, sweep.source
                        )
                    }
                    None => format!("is not empty and has no {MANIFEST}, so it is not a sweep's results directory"),
                };
                return Err(Error::dataset(
                    &self.root,
                    format!("{why}; choose another directory with --out, or pass --force to move the old contents aside (nothing is deleted)"),
                ));
            }
            let moved_to = self.aside_path();
            fs::rename(&self.root, &moved_to).map_err(|e| Error::io(&moved_to, e))?;
            claim = Claim::MovedAside { moved_to };
        }
        fs::create_dir_all(&self.root).map_err(|e| Error::io(&self.root, e))?;
        // Shards started at once may race here; the pid keeps their temporary files apart,
        // and both write the same text.
        let tmp = self
            .root
            .join(format!(".{MANIFEST}.{}.tmp", std::process::id()));
        fs::write(&tmp, &sweep.text).map_err(|e| Error::io(&tmp, e))?;
        fs::rename(&tmp, &manifest).map_err(|e| Error::io(&manifest, e))?;
        sync_dir(&self.root)?;
        Ok(claim)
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
