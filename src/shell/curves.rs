//! A results directory's learning curves (SPEC §5), one set per configuration, as
//! `tics report DIR --curves FILE` writes them: a configuration's whole curves file as it is,
//! and a configuration split into parts (`--session-range`) as its parts' histograms merged,
//! so that its curves are those of all its sessions, bit for bit as one run would have
//! written them — never the parts' rows side by side, which would draw one configuration as
//! several. The files are judged by the [`Store`] as the report judges them.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use parquet::file::metadata::KeyValue;

use crate::engine::SessionRange;
use crate::measure::CurveAccumulator;
use crate::shell::dataset::{
    curve_statistics, curves_schema, Kind, CURVE_HISTOGRAM, CURVE_STATISTICS,
};
use crate::shell::store::{self, tiles, Entry, Store};
use crate::shell::table::{Column, DataType, Field, Reader, Schema, SchemaRef, Table};
use crate::Error;

/// The schema of the merged curves: the curves dataset's columns after `experiment`, which
/// the dataset keeps in its partitions' names.
pub fn schema() -> SchemaRef {
    let mut fields = vec![Field::new("experiment", DataType::Utf8, false)];
    fields.extend(curves_schema().fields().iter().cloned());
    Arc::new(Schema::new(fields))
}

/// `batch` (of [`curves_schema`]) with its experiment's column in front.
fn with_experiment(batch: Table, experiment: &str) -> Result<Table, Error> {
    let mut columns = vec![Column::from_values(std::iter::repeat_n(
        experiment,
        batch.num_rows(),
    ))];
    columns.extend(batch.into_columns());
    Table::new(schema(), columns)
        .map_err(|e| Error::dataset(experiment, format!("cannot merge curves: {e}")))
}

/// Every configuration's curves in `dir` ([`schema`]), one batch each, sorted by experiment
/// and `config_index`; the
/// warnings name configurations whose parts do not cover their sessions yet (left out).
pub fn merged(dir: &Path) -> Result<(Vec<Table>, Vec<String>), Error> {
    let store = Store::open(dir)?;
    let grid = store.manifest_sweep();
    let mut configs: BTreeMap<(String, u32), Vec<&Entry>> = BTreeMap::new();
    for entry in store.entries().iter().filter(|e| e.kind == Kind::Curves) {
        store.check_published(entry, grid.as_ref()).map_err(|why| {
            Error::dataset(
                &entry.path,
                format!("{why}; rerun `tics sweep` on the directory to redo it"),
            )
        })?;
        let index = entry.name.map_or(0, |n| n.config_index);
        configs
            .entry((entry.place.clone(), index))
            .or_default()
            .push(entry);
    }
    let mut batches = Vec::new();
    let mut warnings = Vec::new();
    for ((experiment, index), entries) in configs {
        if let Some(whole) = entries
            .iter()
            .find(|e| e.name.is_some_and(|n| n.part.is_none()))
        {
            batches.push(with_experiment(read(&whole.path)?, &experiment)?);
            continue;
        }
        let ranges: Vec<SessionRange> = entries
            .iter()
            .filter_map(|e| e.name.and_then(|n| n.part))
            .collect();
        let sessions = entries[0]
            .info
            .as_ref()
            .ok()
            .and_then(|info| {
                serde_json::from_str::<serde_json::Value>(info.get("tics.config")).ok()
            })
            .and_then(|config| config.get("sessions")?.as_u64())
            .unwrap_or(0);
        if !tiles(&ranges, u32::try_from(sessions).unwrap_or(0)) {
            warnings.push(format!(
                "{experiment}/config-{index:04}: its parts cover {} of its {sessions} sessions; its curves are left out until the missing sessions are run",
                ranges.iter().map(|r| r.len() as u64).sum::<u64>()
            ));
            continue;
        }
        batches.push(with_experiment(merge_parts(&entries)?, &experiment)?);
    }
    Ok((batches, warnings))
}

/// The rows of a curves file, of [`curves_schema`].
fn read(path: &Path) -> Result<Table, Error> {
    let bad = |e: &dyn std::fmt::Display| Error::dataset(path, format!("cannot read: {e}"));
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let rows = Reader::open(file)
        .and_then(|r| r.read_all())
        .map_err(|e| bad(&e))?;
    Table::new(curves_schema(), rows.into_columns()).map_err(|e| bad(&e))
}

/// One configuration's curves from its parts: the first part's rows (the configuration
/// columns and episodes, the same in every part) with the statistics of the merged
/// histograms.
fn merge_parts(parts: &[&Entry]) -> Result<Table, Error> {
    let mut merged: Option<CurveAccumulator> = None;
    for part in parts {
        let path = &part.path;
        let info = part
            .info
            .as_ref()
            .map_err(|why| Error::dataset(path, why.clone()))?;
        let histogram = CurveAccumulator::decode(info.get(CURVE_HISTOGRAM)).ok_or_else(|| {
            Error::dataset(
                path,
                format!("has no readable `{CURVE_HISTOGRAM}` footer key, so its curves cannot be merged; rerun its part with `tics sweep --session-range`"),
            )
        })?;
        match &mut merged {
            Some(m) if m.same_shape(&histogram) => m.merge(&histogram),
            Some(_) => {
                return Err(Error::dataset(
                    path,
                    "holds curves of other episodes or max-steps than the other parts of its configuration",
                ))
            }
            None => merged = Some(histogram),
        }
    }
    let first = &parts[0].path;
    let merged = merged.ok_or_else(|| Error::dataset(first, "has no parts to merge"))?;
    let rows = read(first)?;
    let curves = merged.curves();
    if curves.len() != rows.num_rows() {
        return Err(Error::dataset(
            first,
            format!(
                "has {} rows where its histogram has {} episodes",
                rows.num_rows(),
                curves.len()
            ),
        ));
    }
    let mut columns = rows.into_columns();
    columns.truncate(columns.len() - CURVE_STATISTICS);
    columns.extend(curve_statistics(&curves));
    Table::new(curves_schema(), columns)
        .map_err(|e| Error::dataset(first, format!("cannot merge: {e}")))
}

/// Writes `batches` to the output file `path` ([`store::write_parquet_output`]), with the
/// version of `tics` that merged them.
pub fn write(path: &Path, batches: &[Table]) -> Result<(), Error> {
    let batch = Table::concat(schema(), batches)
        .map_err(|e| Error::dataset(path, format!("cannot write: {e}")))?;
    let metadata = vec![
        KeyValue::new("tics.version".into(), store::VERSION.to_string()),
        KeyValue::new(
            "tics.results_version".into(),
            store::RESULTS_VERSION.to_string(),
        ),
    ];
    store::write_parquet_output(path, batch, metadata, "--curves")
}
