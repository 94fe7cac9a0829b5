//! How a file enters a results directory: atomically. Each file is written to a hidden
//! temporary file of its writer's own next to it (`.NAME.<pid>-<n>.tmp`), synced, then
//! renamed, so a file that exists is complete and concurrent writers never share a temporary
//! file. Files the user names for output (`--plan-out`) follow the same rule, and are refused
//! when the path holds anything but a regular file.

use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{SystemTime, UNIX_EPOCH};

use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use crate::shell::dataset::table_error;
use crate::shell::table::{Reader, SchemaRef, Table, Writer};
use crate::Error;

/// Rows per Parquet row group. A paper configuration has at most 2000 session rows and 1000
/// curve rows, so such a file is one row group; the limit bounds the writer's memory for
/// bigger sweeps and for the episodes files (10^6 rows at the paper's scale, written in
/// batches of this many rows) while keeping groups large enough for fast scans.
pub const ROW_GROUP_ROWS: usize = 64 * 1024;

/// zstd's level: 3 is zstd's own default, a good ratio at a speed far above the simulator's
/// output rate.
pub const ZSTD_LEVEL: i32 = 3;

/// How every file is written: zstd, dictionaries (strings and the constant configuration
/// columns shrink to almost nothing), [`ROW_GROUP_ROWS`], and the provenance as the
/// footer's key-value metadata (DuckDB's `parquet_kv_metadata`, pyarrow's
/// `ParquetFile(..).metadata.metadata` and `read_schema(..).metadata`).
pub fn writer_properties(path: &Path, metadata: Vec<KeyValue>) -> Result<WriterProperties, Error> {
    let level = ZstdLevel::try_new(ZSTD_LEVEL).map_err(|e| table_error(path, e))?;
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
pub(super) fn temporary_owner(name: &str) -> Option<u32> {
    let stem = name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (_, tail) = stem.rsplit_once('.')?;
    let (pid, n) = tail.split_once('-')?;
    n.parse::<u64>().ok()?;
    pid.parse().ok()
}

/// Whether process `pid` still runs. Without `/proc` nothing can be told, and a
/// temporary file is kept rather than pulled from under a live writer.
pub(super) fn process_alive(pid: u32) -> bool {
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
pub(super) struct Temporary(pub(super) PathBuf);

impl Temporary {
    pub(super) fn new(path: PathBuf) -> Temporary {
        IN_PROGRESS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(path.clone());
        Temporary(path)
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        // Once published, the file lives on under its published name; a rename left nothing.
        let _ = fs::remove_file(&self.0);
        IN_PROGRESS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|p| p != &self.0);
    }
}

/// Publishes `batches` (tables of one schema) as the results file `path`, so that `path`
/// either does not exist or is complete: a temporary file of its own in the same directory,
/// fsync, then linked into place ([`place_new`]: never over a published file), fsync of the
/// directory.
pub fn write_parquet(path: &Path, batches: &[Table], metadata: Vec<KeyValue>) -> Result<(), Error> {
    let Some(first) = batches.first() else {
        return Err(table_error(path, "no data to write"));
    };
    write_batches(
        path,
        first.schema().clone(),
        batches.iter().map(Ok),
        metadata,
        Placement::New,
    )
}

/// [`write_parquet`] for tables of `schema` made one at a time, so that a large file is
/// written without holding all of its rows at once. A table that fails leaves no file.
pub fn write_parquet_batches(
    path: &Path,
    schema: SchemaRef,
    batches: impl IntoIterator<Item = Result<Table, Error>>,
    metadata: Vec<KeyValue>,
) -> Result<(), Error> {
    write_batches(path, schema, batches, metadata, Placement::New)
}

/// Writes `batch` to the output file `path` the user named (`--curves FILE`): like a results
/// file, but replacing a regular file there, and refusing a path that is anything else
/// ([`check_output_path`]).
pub fn write_parquet_output(
    path: &Path,
    batch: Table,
    metadata: Vec<KeyValue>,
    flag: &str,
) -> Result<(), Error> {
    check_output_path(path, flag)?;
    write_batches(
        path,
        batch.schema().clone(),
        [Ok(batch)],
        metadata,
        Placement::Replace,
    )
}

/// How a written file takes its place.
enum Placement {
    /// A results file: never over another ([`place_new`]).
    New,
    /// A user's output file: over a regular file of the same name.
    Replace,
}

fn write_batches<T: std::borrow::Borrow<Table>>(
    path: &Path,
    schema: SchemaRef,
    batches: impl IntoIterator<Item = Result<T, Error>>,
    metadata: Vec<KeyValue>,
    placement: Placement,
) -> Result<(), Error> {
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let tmp = Temporary::new(temporary_path(path));
    // Errors name the file being published, which is what the user knows.
    let file = File::create(&tmp.0).map_err(|e| Error::io(path, e))?;
    let props = writer_properties(path, metadata)?;
    let mut writer = Writer::new(file, schema, props).map_err(|e| write_error(path, e))?;
    for batch in batches {
        writer
            .write(batch?.borrow())
            .map_err(|e| write_error(path, e))?;
    }
    let file = writer.close().map_err(|e| write_error(path, e))?;
    file.sync_all().map_err(|e| Error::io(path, e))?;
    drop(file);
    match placement {
        Placement::New => place_new(&tmp.0, path)?,
        Placement::Replace => fs::rename(&tmp.0, path).map_err(|e| Error::io(path, e))?,
    }
    sync_dir(dir)
}

/// Publishes the complete temporary file `tmp` as `path`, never over a file already there:
/// a hard link, which fails when `path` exists, where a rename would replace it. The store
/// moves every file it means to redo aside before it computes, so a file found there now
/// is one a process of the same sweep version published meanwhile — the same unit, the
/// same data — and it is kept as it is (the temporary file goes when `tmp` is dropped).
fn place_new(tmp: &Path, path: &Path) -> Result<(), Error> {
    match fs::hard_link(tmp, path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(()),
        Err(e) => Err(Error::io(path, e)),
    }
}

/// A failed write: the parquet writer wraps the I/O error, which is what it is.
fn write_error(path: &Path, e: parquet::errors::ParquetError) -> Error {
    match e {
        parquet::errors::ParquetError::External(inner) => {
            match inner.downcast::<std::io::Error>() {
                Ok(io) => Error::io(path, *io),
                Err(other) => table_error(path, other),
            }
        }
        // The tables did not fit the schema: a bug, not the disk.
        parquet::errors::ParquetError::General(message) => table_error(path, message),
        other => Error::io(path, std::io::Error::other(other.to_string())),
    }
}

/// Makes a rename in `dir` durable (a no-op where directories cannot be opened).
pub(super) fn sync_dir(dir: &Path) -> Result<(), Error> {
    match File::open(dir) {
        Ok(d) => d.sync_all().or(Ok(())),
        Err(_) => Ok(()),
    }
}

/// Reads every row of `path`, so that a file with a sound footer but damaged pages is found.
pub(super) fn read_all(path: &Path) -> Result<(), String> {
    let file = File::open(path).map_err(|e| format!("cannot be opened: {e}"))?;
    let reader = Reader::open(file).map_err(|e| format!("cannot be read: {e}"))?;
    for group in 0..reader.num_row_groups() {
        reader
            .read_row_group(group)
            .map_err(|e| format!("has rows that cannot be read: {e}"))?;
    }
    Ok(())
}

/// Copies `from` to `to` so that `to` either does not exist or is complete (as
/// [`write_parquet_batches`] publishes).
pub(super) fn copy_file(from: &Path, to: &Path) -> Result<(), Error> {
    let dir = to.parent().unwrap_or_else(|| Path::new("."));
    fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let tmp = Temporary::new(temporary_path(to));
    fs::copy(from, &tmp.0).map_err(|e| Error::io(to, e))?;
    File::open(&tmp.0)
        .and_then(|f| f.sync_all())
        .map_err(|e| Error::io(to, e))?;
    place_new(&tmp.0, to)?;
    sync_dir(dir)
}

/// Refuses an output path (`flag` names it in the message) that holds anything but a
/// regular file: a directory, a FIFO, a device or a symbolic link, whose target would be
/// written instead of the link. An absent path is fine. Checked before any work starts.
pub fn check_output_path(path: &Path, flag: &str) -> Result<(), Error> {
    let what = match fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::read(path, e)),
        Ok(meta) if meta.file_type().is_file() => return Ok(()),
        Ok(meta) if meta.file_type().is_symlink() => "a symbolic link",
        Ok(meta) if meta.is_dir() => "a directory",
        Ok(_) => "a device, FIFO or socket",
    };
    Err(Error::param(
        flag,
        format!(
            "{} is {what}, not a regular file; give {flag} the path of a new file (or of a file to replace)",
            path.display()
        ),
    ))
}

/// Writes `bytes` to the output file `path` as a results file is published: a temporary file
/// beside it, fsync, rename. Refuses a path that is not absent or a regular file
/// ([`check_output_path`]), so that nothing but the file it names is ever replaced.
pub fn write_output(path: &Path, bytes: &[u8], flag: &str) -> Result<(), Error> {
    check_output_path(path, flag)?;
    let dir = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    let tmp = Temporary::new(temporary_path(path));
    fs::write(&tmp.0, bytes)
        .and_then(|()| File::open(&tmp.0)?.sync_all())
        .map_err(|e| Error::io(path, e))?;
    fs::rename(&tmp.0, path).map_err(|e| Error::io(path, e))?;
    sync_dir(dir)
}

/// The name of a `DIR/superseded/<stamp>` directory for files moved aside now.
pub fn superseded_stamp() -> String {
    format!("{}-{}", utc_stamp(SystemTime::now()), std::process::id())
}

/// `YYYYMMDDTHHMMSSZ` for `time`, without a date library.
pub(super) fn utc_stamp(time: SystemTime) -> String {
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
