//! Where each file of a results directory lies (SPEC §5's measures as a Hive-partitioned
//! dataset: `DIR/KIND/experiment=NAME/config-0007.parquet`, parts as
//! `config-0007.part-000-250.parquet`), and the few operations that move files within it:
//! listing, moving aside to `DIR/superseded/`, and copying a configuration's results under
//! another index.

use std::fs::{self, File};
use std::path::{Path, PathBuf};

use parquet::file::metadata::KeyValue;

use super::files::{process_alive, sync_dir, temporary_owner, write_parquet_batches};
use crate::engine::SessionRange;
use crate::shell::dataset::Kind;
use crate::shell::sweep::{Point, Sweep};
use crate::shell::table::{Column, Reader, Table};
use crate::Error;

/// A sweep's results directory.
#[derive(Clone, Debug)]
pub struct ResultsDir {
    pub root: PathBuf,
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
        let reader = Reader::open(file).map_err(|e| bad(&e))?;
        // An older tics (Arrow's writer) also kept the schema, with the provenance on it, as
        // `ARROW:schema`: left behind, it would carry the old provenance.
        let mut metadata: Vec<KeyValue> = reader
            .key_value_metadata()
            .iter()
            .filter(|kv| kv.key != "ARROW:schema")
            .cloned()
            .collect();
        for kv in &mut metadata {
            let value = match kv.key.as_str() {
                "tics.sweep" => sweep.text.clone(),
                "tics.experiment" => point.experiment.clone(),
                "tics.config_index" => point.config_index.to_string(),
                _ => continue,
            };
            kv.value = Some(value);
        }
        // Row group by row group: an episodes file may hold 10^6 rows.
        let batches = (0..reader.num_row_groups()).map(|group| {
            let batch = reader.read_row_group(group).map_err(|e| bad(&e))?;
            let rows = batch.num_rows();
            let mut columns = batch.into_columns();
            columns[0] = Column::from_values(std::iter::repeat_n(point.config_index, rows));
            Table::new(kind.schema(), columns).map_err(|e| bad(&e))
        });
        write_parquet_batches(&self.path(kind, point), kind.schema(), batches, metadata)
    }
}
