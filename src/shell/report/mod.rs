//! The paper's tables from a results directory (SPEC §5, §7; `tics report`).
//!
//! The report reads only the Parquet files of `DIR/sessions` (see [`crate::shell::dataset`]), so it
//! works on a directory copied from elsewhere, on a partial sweep and on merged shards. For
//! each configuration and criterion it feeds the rows to a [`crate::measure::CriterionSample`],
//! the type that computes `tics run`'s figures too (SPEC §5): sessions not converged, a
//! percentile of `steps_to_convergence` over converged sessions (numpy's linear
//! interpolation) and the interaction load.
//!
//! Each experiment becomes one table: rows domain × criterion × (decision, when it varies) ×
//! model, in the order the sweep lists them, and one column per value of the experiment's
//! swept parameter — the first candidate of [`swept_name`] that takes more than one value. Further varying
//! parameters join the row label. Cells are [`crate::measure::paper_cell`]s. An experiment
//! without a swept parameter also gets an interaction-load table.
//!
//! [`Format::Csv`] is one long table instead, a row per configuration × criterion, in a
//! layout that the Python analysis reproduces exactly: do not change it lightly.
//!
//! With a confidence ([`Options::ci`], `--ci`), each percentile cell gains its bootstrap
//! interval (`503 [481, 530]`, `inf` for an interval open above; see
//! [`crate::measure::interval`]), each experiment gains a table of the interquartile mean of
//! steps to convergence and one of the share of sessions not converged, each with its
//! interval, and the CSV gains the columns of [`CSV_INTERVAL_COLUMNS`]. Without it the output
//! is what it was, byte for byte.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::fs::File;
use std::path::{Path, PathBuf};

use crate::config::{Parameter, Relevance, Value, ValueKind, PARAMETERS};
use crate::engine::SessionRange;
use crate::measure::{
    paper_cell, BehaviourSample, Converged, CriterionIntervals, CriterionSample, Interval,
    SampleBuilder, MEASURES,
};
use crate::shell::dataset::Kind;
use crate::shell::store::{tiles, Entry, FileName, Store, MANIFEST, RESULTS_VERSION};
use crate::shell::table::{Column, Reader, Strings, Table};
use crate::Error;

/// The parameters that may be an experiment's swept one, in order of precedence: the table's
/// `swept` parameters, the floats before the counts, each in table order (the order
/// `analysis/tables.py` tries them in too).
fn swept_parameters() -> Vec<&'static Parameter> {
    let mut swept: Vec<&Parameter> = PARAMETERS.iter().filter(|p| p.swept).collect();
    swept.sort_by_key(|p| (p.kind == ValueKind::Text, p.kind));
    swept
}

/// The dataset column name of candidate `i` for the swept parameter ([`swept_parameters`]).
pub fn swept_name(i: usize) -> &'static str {
    swept_parameters().get(i).map_or("", |p| p.field)
}

/// The header of [`Format::Csv`].
pub const CSV_HEADER: &str = "experiment,domain,criterion,decision,model,parameter,value,sessions,not_converged,percentile,steps,max_feedback,max_instructions,max_signals";

/// The columns [`Format::Csv`] appends to [`CSV_HEADER`] with a confidence: the confidence in
/// percent, the interval of `steps`, the IQM of steps to convergence and its interval, and
/// Wilson's interval of the share of sessions not converged. Empty where there is no figure;
/// `inf` for an upper end that is open.
pub const CSV_INTERVAL_COLUMNS: &str =
    "ci,lo,hi,iqm,iqm_lo,iqm_hi,not_converged_lo,not_converged_hi";

/// How the report is printed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Aligned plain-text tables.
    Table,
    /// Markdown tables.
    Markdown,
    /// One long CSV table, a row per configuration × criterion.
    Csv,
}

/// One configuration as read back from its sessions file.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigRecord {
    /// From the Hive path, `experiment=NAME`.
    pub experiment: String,
    pub config_index: u32,
    /// Every parameter's recorded value, one per entry of [`PARAMETERS`]; `None` where the
    /// column is null: a parameter the model ignores, or no map.
    pub parameters: Vec<Option<Value>>,
    /// In the domain's criterion order.
    pub criteria: Vec<CriterionSample>,
    /// The sessions' [`MEASURES`], from the rows of the first criterion (a file of results
    /// version 4 or earlier has none).
    pub behaviour: BehaviourSample,
}

impl ConfigRecord {
    /// The recorded value of the parameter named `name` (its `tics run` name).
    pub fn value(&self, name: &str) -> Option<&Value> {
        let i = PARAMETERS.iter().position(|p| p.name == name)?;
        self.parameters.get(i)?.as_ref()
    }

    fn text(&self, name: &str) -> Option<&str> {
        match self.value(name) {
            Some(Value::Text(text)) => Some(text),
            _ => None,
        }
    }

    /// A count that [`read_file`] found present.
    fn count(&self, name: &str) -> u32 {
        match self.value(name) {
            Some(&Value::Int(n)) => n,
            _ => 0,
        }
    }

    pub fn domain(&self) -> &str {
        self.text("domain").unwrap_or_default()
    }

    pub fn model(&self) -> &str {
        self.text("model").unwrap_or_default()
    }

    /// `None` for a model without interpretation, which ignores it.
    pub fn decision(&self) -> Option<&str> {
        self.text("decision")
    }

    pub fn sessions(&self) -> u32 {
        self.count("sessions")
    }

    pub fn episodes(&self) -> u32 {
        self.count("episodes")
    }

    /// The value of candidate `i` ([`swept_name`]), `None` when the model ignores it.
    pub fn parameter(&self, i: usize) -> Option<Value> {
        let p = swept_parameters().get(i).copied()?;
        self.value(p.name).cloned()
    }

    fn decision_label(&self) -> String {
        self.decision().unwrap_or("-").to_string()
    }

    pub(crate) fn domain_label(&self) -> String {
        self.text("map").unwrap_or(self.domain()).to_string()
    }
}

/// How `tics report` treats files it cannot trust.
#[derive(Clone, Copy, Debug, Default)]
pub struct Options {
    /// Skip bad files (unreadable, truncated, foreign, wrong rows) with a warning instead of
    /// refusing the report.
    pub skip_bad: bool,
    /// Merge files written with different results versions.
    pub allow_mixed: bool,
    /// The confidence of the intervals, in percent (in (0, 100)); `None`: no intervals.
    pub ci: Option<f64>,
    /// Add each experiment's behaviour table ([`super::behaviour`]); with [`Format::Csv`],
    /// print its long CSV instead of the convergence one. An experiment on a domain with
    /// undesired states (the robot's) gets the table without it.
    pub behaviour: bool,
}

/// A report and what the reader should know about the files behind it.
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    pub text: String,
    /// Skipped files, mixed versions, configurations missing from the directory.
    pub warnings: Vec<String>,
}

/// The sessions files under `dir`, each checked ([`crate::shell::store::inspect`], its rows,
/// its provenance against the directory's sweep), with the curves files' footers and row
/// counts; sorted by experiment name, then `config_index`. Bad files are refused, naming
/// them, unless `options.skip_bad`; files of several results versions are refused unless
/// `options.allow_mixed`. The warnings say what was skipped and which configurations of the
/// sweep are missing.
pub fn read_sessions(
    dir: &Path,
    options: Options,
) -> Result<(Vec<ConfigRecord>, Vec<String>), Error> {
    if !dir.join("sessions").is_dir() {
        return Err(Error::dataset(
            dir,
            "has no `sessions` dataset; run `tics sweep` into it first",
        ));
    }
    let store = Store::open(dir)?;
    // The directory's sweep, when it has its manifest: each file must be of it, and it
    // says what is missing. Without one, the files must at least be of one sweep.
    let grid = store.manifest_sweep();
    if grid.is_none() {
        refuse_several_sweeps(&store, dir)?;
    }
    let mut bad: Vec<(PathBuf, String)> = Vec::new();
    let mut versions: Vec<(u32, PathBuf)> = Vec::new();
    let mut pieces = Vec::new();
    for entry in store.entries().iter().filter(|e| e.kind == Kind::Sessions) {
        let checked = store
            .check_published(entry, grid.as_ref())
            .and_then(|version| Ok((read_checked(entry)?, version)));
        match checked {
            Ok((record, version)) => {
                versions.push((version, entry.path.clone()));
                pieces.push((entry.path.clone(), record));
            }
            Err(why) => bad.push((entry.path.clone(), why)),
        }
    }
    let (mut records, incomplete) = merge_parts(pieces)?;
    let episodes: HashMap<(String, u32), u32> = records
        .iter()
        .map(|r| ((r.experiment.clone(), r.config_index), r.episodes()))
        .collect();
    for entry in store.entries().iter().filter(|e| e.kind == Kind::Curves) {
        let key = (
            entry.place.clone(),
            entry.name.map_or(u32::MAX, |n| n.config_index),
        );
        let verdict = match store.check_published(entry, grid.as_ref()) {
            Err(why) => Some(why),
            Ok(v) => match (&entry.info, episodes.get(&key)) {
                (Ok(info), Some(&n)) if info.rows != u64::from(n) => Some(format!(
                    "has {} rows where the configuration has {n} episodes",
                    info.rows
                )),
                _ => {
                    versions.push((v, entry.path.clone()));
                    None
                }
            },
        };
        if let Some(why) = verdict {
            bad.push((entry.path.clone(), why));
        }
    }
    let mut warnings = incomplete;
    if !bad.is_empty() {
        let list = bad
            .iter()
            .map(|(p, why)| format!("{} {why}", p.display()))
            .collect::<Vec<_>>();
        if !options.skip_bad {
            return Err(Error::dataset(
                dir,
                format!(
                    "{} bad files: {}; rerun `tics sweep` on the directory to redo them, or pass --skip-bad to report without them",
                    bad.len(),
                    list.join("; ")
                ),
            ));
        }
        let skipped: Vec<&PathBuf> = bad.iter().map(|(p, _)| p).collect();
        records.retain(|r| {
            !skipped.iter().any(|p| {
                experiment_of(p) == r.experiment
                    && index_of(p) == Some(r.config_index)
                    && p.starts_with(dir.join("sessions"))
            })
        });
        warnings.extend(
            list.into_iter()
                .map(|l| format!("skipped (--skip-bad): {l}")),
        );
    }
    let mut distinct: Vec<u32> = versions.iter().map(|(v, _)| *v).collect();
    distinct.sort_unstable();
    distinct.dedup();
    if distinct.len() > 1 {
        let by_version = distinct
            .iter()
            .map(|v| {
                let files: Vec<String> = versions
                    .iter()
                    .filter(|(w, _)| w == v)
                    .map(|(_, p)| p.display().to_string())
                    .collect();
                format!("version {v}: {}", files.join(", "))
            })
            .collect::<Vec<_>>()
            .join("; ");
        if !options.allow_mixed {
            return Err(Error::dataset(
                dir,
                format!(
                    "holds files of several results versions, whose numbers are not comparable ({by_version}); rerun `tics sweep` on it to bring every file to version {RESULTS_VERSION}, or pass --allow-mixed to merge them anyway"
                ),
            ));
        }
        warnings.push(format!(
            "--allow-mixed: merging results versions ({by_version})"
        ));
    }
    if records.is_empty() {
        let skipped = if bad.is_empty() {
            String::new()
        } else {
            let list: Vec<String> = bad
                .iter()
                .map(|(p, why)| format!("{} {why}", p.display()))
                .collect();
            format!(" (--skip-bad skipped every file: {})", list.join("; "))
        };
        return Err(Error::dataset(
            dir,
            format!("holds no finished configuration yet{skipped}; run `tics sweep` into it to compute them"),
        ));
    }
    if let Some(sweep) = &grid {
        let missing: Vec<String> = sweep
            .points
            .iter()
            .filter(|p| {
                !records
                    .iter()
                    .any(|r| r.experiment == p.experiment && r.config_index == p.config_index)
            })
            .map(|p| format!("{}/{}", p.experiment, p.id()))
            .collect();
        if !missing.is_empty() {
            const SHOWN: usize = 20;
            let more = missing.len().saturating_sub(SHOWN);
            let tail = if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            };
            warnings.push(format!(
                "partial results: {} of the sweep's {} configurations are not in {} (not run yet, another shard's, or skipped): {}{tail}",
                missing.len(),
                sweep.points.len(),
                dir.display(),
                missing[..missing.len().min(SHOWN)].join(", ")
            ));
        }
    }
    records.sort_by(|a, b| {
        (a.experiment.as_str(), a.config_index).cmp(&(b.experiment.as_str(), b.config_index))
    });
    Ok((records, warnings))
}

/// The experiment of a file, from its Hive directory `experiment=NAME`.
fn experiment_of(path: &Path) -> String {
    path.parent()
        .and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .and_then(|n| n.strip_prefix("experiment=").map(str::to_string))
        .unwrap_or_default()
}

/// The `config_index` in a file's name `config-0007.parquet` (or a part's).
fn index_of(path: &Path) -> Option<u32> {
    FileName::of(path).map(|n| n.config_index)
}

/// One record per configuration from the sessions files read (`path`, record): a whole
/// file's record as it is, a configuration's parts merged in session order when they cover
/// its sessions exactly — every session's facts, so each figure is the one over all of
/// them, as if one run had written them. Parts that leave a gap are left out with a warning
/// (the configuration then counts as missing); files that hold a session twice — two
/// overlapping parts, or a part beside the whole file — are an error naming them.
fn merge_parts(
    pieces: Vec<(PathBuf, ConfigRecord)>,
) -> Result<(Vec<ConfigRecord>, Vec<String>), Error> {
    // By (experiment, config_index): each file's sessions, path and record.
    type Files = Vec<(SessionRange, PathBuf, ConfigRecord)>;
    let mut groups: Vec<((String, u32), Files)> = Vec::new();
    for (path, record) in pieces {
        let range = FileName::of(&path)
            .and_then(|n| n.part)
            .unwrap_or_else(|| SessionRange::all(record.sessions()));
        let key = (record.experiment.clone(), record.config_index);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, list)) => list.push((range, path, record)),
            None => groups.push((key, vec![(range, path, record)])),
        }
    }
    let mut records = Vec::new();
    let mut warnings = Vec::new();
    let mut overlaps = Vec::new();
    for ((experiment, index), mut list) in groups {
        list.sort_by_key(|(range, _, _)| *range);
        for pair in list.windows(2) {
            if pair[1].0.start < pair[0].0.end {
                overlaps.push(format!(
                    "{} and {}",
                    pair[0].1.display(),
                    pair[1].1.display()
                ));
            }
        }
        let sessions = list[0].2.sessions();
        let ranges: Vec<SessionRange> = list.iter().map(|(r, _, _)| *r).collect();
        if !tiles(&ranges, sessions) {
            let held: Vec<String> = ranges.iter().map(ToString::to_string).collect();
            warnings.push(format!(
                "incomplete: {experiment}/config-{index:04} has parts for sessions {} of its {sessions}; it is left out until the missing sessions are run",
                held.join(", ")
            ));
            continue;
        }
        let mut pieces = list.into_iter().map(|(_, _, record)| record);
        let mut merged = pieces.next().expect("a group has a file");
        let rest: Vec<ConfigRecord> = pieces.collect();
        if !rest.is_empty() {
            merged.criteria = merged
                .criteria
                .iter()
                .enumerate()
                .map(|(c, first)| {
                    let mut builder = SampleBuilder::new(first.criterion());
                    for sample in
                        std::iter::once(first).chain(rest.iter().filter_map(|r| r.criteria.get(c)))
                    {
                        for i in 0..sample.sessions() as usize {
                            let (reached, instructions) = sample.session(i);
                            builder.push(reached, instructions);
                        }
                    }
                    builder.finish()
                })
                .collect();
            for record in &rest {
                merged.behaviour.extend(&record.behaviour);
            }
            merged.behaviour = std::mem::take(&mut merged.behaviour).finish();
        }
        records.push(merged);
    }
    if !overlaps.is_empty() {
        return Err(Error::dataset(
            overlaps[0].split(" and ").next().unwrap_or_default(),
            format!(
                "files hold the same sessions twice, so they cannot be merged: {}; move aside the ones that should not count (or rerun `tics sweep` without --session-range, which replaces the parts by the whole)",
                overlaps.join("; ")
            ),
        ));
    }
    Ok((records, warnings))
}

/// Reads a sessions file the store has judged ([`Store::check_published`]) and checks its
/// rows: every criterion has a row per session it holds.
fn read_checked(entry: &Entry) -> Result<ConfigRecord, String> {
    let path = &entry.path;
    let record = read_file(&entry.place, path).map_err(|e| match e {
        Error::Dataset { message, .. } => message,
        other => other.to_string(),
    })?;
    let part = entry.name.and_then(|n| n.part);
    if part.is_some_and(|r| r.end > record.sessions()) {
        return Err(format!(
            "is named for sessions {}, beyond the configuration's {}",
            part.map_or_else(String::new, |r| r.to_string()),
            record.sessions()
        ));
    }
    let expected = part.map_or(record.sessions(), SessionRange::len);
    if let Some(c) = record.criteria.iter().find(|c| c.sessions() != expected) {
        return Err(format!(
            "has {} rows for criterion {} where it should hold {expected} sessions",
            c.sessions(),
            c.criterion(),
        ));
    }
    Ok(record)
}

/// Without a manifest nothing says whose files these are: they are read only when they are
/// all of one sweep (name and seed), never merged across sweeps.
fn refuse_several_sweeps(store: &Store, dir: &Path) -> Result<(), Error> {
    let mut sweeps: Vec<(String, Vec<&Path>)> = Vec::new();
    for entry in store.entries() {
        let Ok(info) = &entry.info else { continue };
        if info.results_version().is_none() {
            continue;
        }
        let key = format!(
            "`{}` (seed {})",
            info.get("tics.sweep_name"),
            info.get("tics.seed")
        );
        match sweeps.iter_mut().find(|(k, _)| *k == key) {
            Some((_, paths)) => paths.push(&entry.path),
            None => sweeps.push((key, vec![&entry.path])),
        }
    }
    if sweeps.len() < 2 {
        return Ok(());
    }
    let list: Vec<String> = sweeps
        .iter()
        .map(|(k, paths)| {
            format!(
                "sweep {k}: {} files, e.g. {}",
                paths.len(),
                paths[0].display()
            )
        })
        .collect();
    Err(Error::dataset(
        dir,
        format!(
            "has no {MANIFEST} and holds the files of {} sweeps ({}), which must not be merged; give each sweep its own directory, or put back the {MANIFEST} of the one it belongs to",
            sweeps.len(),
            list.join("; ")
        ),
    ))
}

/// Column `name` of `batch`, of the type `view` takes (`Column::u64s`, …): the column and
/// its values.
fn column<'a, T: ?Sized>(
    batch: &'a Table,
    name: &str,
    path: &Path,
    view: impl Fn(&'a Column) -> Option<&'a T>,
) -> Result<(&'a Column, &'a T), Error> {
    batch
        .column_by_name(name)
        .and_then(|c| Some((c, view(c)?)))
        .ok_or_else(|| {
            Error::dataset(
                path,
                format!("column `{name}` is missing or of the wrong type; was this file written by `tics sweep`?"),
            )
        })
}

fn optional((column, values): (&Column, &[u64]), i: usize) -> Option<u64> {
    column.is_valid(i).then(|| values[i])
}

/// Parameter `p`'s value in the first row of `batch`, from its column; `None` where the column
/// is null, which only a parameter that may be unset or ignored can be.
fn first_value(batch: &Table, p: &Parameter, path: &Path) -> Result<Option<Value>, Error> {
    fn cell<'a, A: ?Sized + 'a, T>(
        batch: &'a Table,
        p: &Parameter,
        path: &Path,
        view: impl Fn(&'a Column) -> Option<&'a A>,
        value: impl Fn(&A) -> T,
    ) -> Result<Option<T>, Error> {
        let (column, values) = column(batch, p.field, path, view)?;
        Ok(column.is_valid(0).then(|| value(values)))
    }
    let value = match p.kind {
        ValueKind::Text => cell(batch, p, path, Column::strs, |a: &Strings| {
            Value::Text(a.value(0).to_string())
        })?,
        ValueKind::Float => cell(batch, p, path, Column::f64s, |a| Value::Float(a[0]))?,
        ValueKind::Int => cell(batch, p, path, Column::u32s, |a| Value::Int(a[0]))?,
        ValueKind::Seed => cell(batch, p, path, Column::u64s, |a| Value::Seed(a[0]))?,
    };
    if value.is_none() && !p.optional && p.relevance == Relevance::Always {
        return Err(Error::dataset(
            path,
            format!(
                "column `{}` is null, but every configuration has a value; was this file written by `tics sweep`?",
                p.field
            ),
        ));
    }
    Ok(value)
}

/// Reads one sessions file into its configuration's figures.
fn read_file(experiment: &str, path: &Path) -> Result<ConfigRecord, Error> {
    let bad = |e: &dyn std::fmt::Display| Error::dataset(path, format!("cannot read: {e}"));
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let reader = Reader::open(file).map_err(|e| bad(&e))?;
    let mut record: Option<ConfigRecord> = None;
    // In the domain's criterion order, as the rows first name them.
    let mut samples: Vec<SampleBuilder> = Vec::new();
    for group in 0..reader.num_row_groups() {
        let batch = reader.read_row_group(group).map_err(|e| bad(&e))?;
        if batch.num_rows() == 0 {
            continue;
        }
        let (_, criterion) = column(&batch, "criterion", path, Column::strs)?;
        let (_, converged) = column(&batch, "converged", path, Column::bools)?;
        let steps = column(&batch, "steps_to_convergence", path, Column::u64s)?;
        let feedback = column(&batch, "feedback_to_convergence", path, Column::u64s)?;
        let (_, instructions) = column(&batch, "instructions_total", path, Column::u64s)?;
        if record.is_none() {
            let parameters = PARAMETERS
                .iter()
                .map(|p| first_value(&batch, p, path))
                .collect::<Result<_, _>>()?;
            record = Some(ConfigRecord {
                experiment: experiment.to_string(),
                config_index: column(&batch, "config_index", path, Column::u32s)?.1[0],
                parameters,
                criteria: Vec::new(),
                behaviour: BehaviourSample::default(),
            });
        }
        let behaviour = behaviour_columns(&batch, path)?;
        for i in 0..batch.num_rows() {
            let name = criterion.value(i);
            let c = match samples.iter().position(|c| c.criterion() == name) {
                Some(c) => c,
                None => {
                    samples.push(SampleBuilder::new(name));
                    samples.len() - 1
                }
            };
            let reached = match (converged[i], optional(steps, i), optional(feedback, i)) {
                (true, Some(steps), Some(feedback)) => Some(Converged { steps, feedback }),
                (false, None, None) => None,
                _ => {
                    return Err(Error::dataset(
                        path,
                        format!("row {i}: `converged` disagrees with `steps_to_convergence`/`feedback_to_convergence` being null"),
                    ))
                }
            };
            samples[c].push(reached, instructions[i]);
            if c == 0 {
                if let (Some(columns), Some(record)) = (&behaviour, record.as_mut()) {
                    record
                        .behaviour
                        .push(std::array::from_fn(|m| columns[m](i)));
                }
            }
        }
    }
    let mut record = record.ok_or_else(|| Error::dataset(path, "has no rows"))?;
    record.criteria = samples.into_iter().map(SampleBuilder::finish).collect();
    record.behaviour = std::mem::take(&mut record.behaviour).finish();
    Ok(record)
}

/// A row's value of each of [`MEASURES`].
type MeasureColumn<'a> = Box<dyn Fn(usize) -> Option<u64> + 'a>;

/// Readers of the [`MEASURES`] columns of `batch`, or `None` for a file written before they
/// existed (results version 4 or earlier, merged only with `--allow-mixed`).
fn behaviour_columns<'a>(
    batch: &'a Table,
    path: &Path,
) -> Result<Option<[MeasureColumn<'a>; MEASURES.len()]>, Error> {
    if batch.column_by_name("values_learned").is_none() {
        return Ok(None);
    }
    let mut columns = Vec::with_capacity(MEASURES.len());
    for m in MEASURES {
        let array = batch
            .column_by_name(m.column)
            .ok_or_else(|| Error::dataset(path, format!("has no `{}` column", m.column)))?;
        let read: MeasureColumn<'a> = if let Some(a) = array.u64s() {
            Box::new(move |i| array.is_valid(i).then(|| a[i]))
        } else if let Some(a) = array.u32s() {
            Box::new(move |i| array.is_valid(i).then(|| u64::from(a[i])))
        } else {
            return Err(Error::dataset(
                path,
                format!(
                    "column `{}` is {}, not an unsigned integer",
                    m.column,
                    array.data_type()
                ),
            ));
        };
        columns.push(read);
    }
    Ok(columns.try_into().ok())
}

/// The candidate index ([`swept_name`]) of the experiment's swept parameter, and every parameter that
/// varies in it.
///
/// A parameter varies when it takes two values; a model that ignores it (null) takes
/// none, so the FB baseline beside FB+PU does not make `decision` or the instruction rates
/// vary.
pub(crate) fn varying(configs: &[&ConfigRecord]) -> Vec<usize> {
    (0..swept_parameters().len())
        .filter(|&i| {
            let mut values = configs.iter().filter_map(|c| c.parameter(i));
            values
                .next()
                .is_some_and(|first| values.any(|v| v != first))
        })
        .collect()
}

/// The report of the results in `dir`, `q` being the percentile (the paper's is 99).
pub fn render(dir: &Path, format: Format, q: f64, options: Options) -> Result<Rendered, Error> {
    let (records, warnings) = read_sessions(dir, options)?;
    let text = match format {
        Format::Csv if options.behaviour => super::behaviour::csv(&records, q),
        Format::Csv => csv(&records, q, options.ci),
        Format::Table | Format::Markdown => {
            tables(&records, format, q, options.ci, options.behaviour)
        }
    };
    Ok(Rendered { text, warnings })
}

/// Groups records by experiment, keeping `records`' order.
pub(crate) fn by_experiment(records: &[ConfigRecord]) -> Vec<(&str, Vec<&ConfigRecord>)> {
    let mut groups: Vec<(&str, Vec<&ConfigRecord>)> = Vec::new();
    for r in records {
        match groups.iter_mut().find(|(name, _)| *name == r.experiment) {
            Some((_, list)) => list.push(r),
            None => groups.push((&r.experiment, vec![r])),
        }
    }
    groups
}

fn count(value: Option<u64>) -> String {
    value.map_or_else(String::new, |v| v.to_string())
}

/// The long table of [`Format::Csv`]; `records` are sorted by experiment, config_index. With
/// confidence `ci` (percent), each row gains [`CSV_INTERVAL_COLUMNS`].
pub fn csv(records: &[ConfigRecord], q: f64, ci: Option<f64>) -> String {
    let mut out = String::from(CSV_HEADER);
    if ci.is_some() {
        out.push(',');
        out.push_str(CSV_INTERVAL_COLUMNS);
    }
    out.push('\n');
    for (experiment, configs) in by_experiment(records) {
        let swept = varying(&configs).first().copied();
        for c in &configs {
            let (parameter, value) = swept.map_or((String::new(), String::new()), |i| {
                let value = c.parameter(i).map_or_else(String::new, |v| v.to_string());
                (swept_name(i).to_string(), value)
            });
            for s in &c.criteria {
                let steps = s
                    .percentile(q)
                    .map_or_else(String::new, |v| format!("{v:.2}"));
                let _ = write!(
                    out,
                    "{experiment},{},{},{},{},{parameter},{value},{},{},{q},{steps},{},{},{}",
                    c.domain(),
                    s.criterion(),
                    c.decision().unwrap_or(""),
                    c.model(),
                    s.sessions(),
                    s.not_converged(),
                    count(s.max_feedback()),
                    count(s.max_instructions()),
                    count(s.max_signals()),
                );
                if let Some(ci) = ci {
                    let _ = write!(out, ",{ci},{}", csv_intervals(s, q, ci));
                }
                out.push('\n');
            }
        }
    }
    out
}

/// The cells of [`CSV_INTERVAL_COLUMNS`] after `ci`.
fn csv_intervals(s: &CriterionSample, q: f64, ci: f64) -> String {
    let intervals = CriterionIntervals::new(s, &[q], ci);
    let figure = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.2}"));
    let ends = |i: Interval| match (i.lo, i.hi) {
        (Some(lo), None) => format!("{lo:.2},inf"),
        (lo, hi) => format!("{},{}", figure(lo), figure(hi)),
    };
    let (share_lo, share_hi) = intervals
        .not_converged_share
        .map_or((String::new(), String::new()), |(lo, hi)| {
            (format!("{lo:.4}"), format!("{hi:.4}"))
        });
    format!(
        "{},{},{},{share_lo},{share_hi}",
        ends(intervals.percentile(q)),
        figure(intervals.iqm),
        ends(intervals.iqm_interval)
    )
}

/// An interval as the tables write it, in the paper's style of figures: `[481, 530]`,
/// `[481, inf]` when open above, empty when there is none.
pub fn interval_text(interval: Interval) -> String {
    let figure = |v: f64| paper_cell(Some(v), 0);
    match (interval.lo, interval.hi) {
        (Some(lo), Some(hi)) => format!("[{}, {}]", figure(lo), figure(hi)),
        (Some(lo), None) => format!("[{}, inf]", figure(lo)),
        _ => String::new(),
    }
}

/// A cell with its interval: `503 [481, 530]`, `430 [400, 470] (6)`, or `NA`.
pub fn interval_cell(value: Option<f64>, interval: Interval, not_converged: u32) -> String {
    let Some(value) = value else {
        return "NA".to_string();
    };
    let mut cell = paper_cell(Some(value), 0);
    let interval = interval_text(interval);
    if !interval.is_empty() {
        cell.push(' ');
        cell.push_str(&interval);
    }
    if not_converged > 0 {
        let _ = write!(cell, " ({not_converged})");
    }
    cell
}

/// The share of sessions not converged and its Wilson interval, in percent: `0.6 % [0.3, 1.3]`.
fn share_cell(s: &CriterionSample, intervals: &CriterionIntervals) -> String {
    match intervals.not_converged_share {
        None => "NA".to_string(),
        Some((lo, hi)) => format!(
            "{:.1} % [{:.1}, {:.1}]",
            100.0 * f64::from(s.not_converged()) / f64::from(s.sessions()),
            100.0 * lo,
            100.0 * hi
        ),
    }
}

/// First-appearance ranks of a label over configurations in sweep order.
fn ranks<'a>(
    configs: &[&'a ConfigRecord],
    label: impl Fn(&'a ConfigRecord) -> String,
) -> HashMap<String, usize> {
    let mut ranks = HashMap::new();
    for c in configs {
        let n = ranks.len();
        ranks.entry(label(c)).or_insert(n);
    }
    ranks
}

/// The per-experiment tables, experiments in sweep order.
fn tables(
    records: &[ConfigRecord],
    format: Format,
    q: f64,
    ci: Option<f64>,
    behaviour: bool,
) -> String {
    let mut groups = by_experiment(records);
    groups.sort_by_key(|(_, configs)| configs.first().map_or(0, |c| c.config_index));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "p{q} of steps to convergence over converged sessions; (n): sessions that did not converge; NA: none converged"
    );
    if let Some(ci) = ci {
        let _ = writeln!(
            out,
            "[lo, hi]: {ci} % percentile-bootstrap interval over sessions ({} resamples); inf: open above, as too many resamples have no converged session",
            crate::measure::RESAMPLES
        );
    }
    for (experiment, configs) in groups {
        let vary = varying(&configs);
        let swept = vary.first().copied();
        let extra: Vec<usize> = vary.iter().skip(1).copied().collect();
        let mut decisions: Vec<&str> = configs.iter().filter_map(|c| c.decision()).collect();
        decisions.sort_unstable();
        decisions.dedup();
        let several_decisions = decisions.len() > 1;
        let extra_label = |c: &ConfigRecord| {
            extra
                .iter()
                .map(|&i| {
                    let value = c
                        .parameter(i)
                        .map_or_else(|| "-".to_string(), |v| v.to_string());
                    format!("{}={value}", swept_name(i))
                })
                .collect::<Vec<_>>()
                .join(" ")
        };
        let domain_rank = ranks(&configs, ConfigRecord::domain_label);
        let decision_rank = ranks(&configs, ConfigRecord::decision_label);
        let model_rank = ranks(&configs, |c| c.model().to_string());
        let extra_rank = ranks(&configs, extra_label);
        let mut columns: Vec<Value> = Vec::new();
        if let Some(i) = swept {
            for c in &configs {
                if let Some(v) = c.parameter(i) {
                    if !columns.contains(&v) {
                        columns.push(v);
                    }
                }
            }
        }
        // Row key → (sort key, label cells, a cell per column; with `ci`, also per column
        // the IQM's cell and the not-converged share's).
        type Row = (
            (usize, usize, usize, usize, usize),
            Vec<String>,
            [Vec<String>; 3],
        );
        let mut rows: Vec<Row> = Vec::new();
        let mut load: Vec<Row> = Vec::new();
        for c in &configs {
            // A model that ignores the swept parameter has the same figure in every column.
            let cells_of: Vec<usize> = match swept.map(|i| c.parameter(i)) {
                Some(Some(v)) => vec![columns.iter().position(|w| *w == v).unwrap_or(0)],
                Some(None) => (0..columns.len()).collect(),
                None => vec![0],
            };
            for (k, s) in c.criteria.iter().enumerate() {
                let mut label = vec![c.domain_label(), s.criterion().to_string()];
                if several_decisions {
                    label.push(c.decision_label());
                }
                label.push(c.model().to_string());
                if !extra.is_empty() {
                    label.push(extra_label(c));
                }
                let key = (
                    domain_rank[&c.domain_label()],
                    k,
                    if several_decisions {
                        decision_rank[&c.decision_label()]
                    } else {
                        0
                    },
                    model_rank[c.model()],
                    extra_rank[&extra_label(c)],
                );
                let cells = match ci {
                    None => [
                        paper_cell(s.percentile(q), s.not_converged()),
                        String::new(),
                        String::new(),
                    ],
                    Some(ci) => {
                        let intervals = CriterionIntervals::new(s, &[q], ci);
                        [
                            interval_cell(
                                s.percentile(q),
                                intervals.percentile(q),
                                s.not_converged(),
                            ),
                            interval_cell(intervals.iqm, intervals.iqm_interval, 0),
                            share_cell(s, &intervals),
                        ]
                    }
                };
                let row = match rows.iter().position(|(k2, _, _)| *k2 == key) {
                    Some(row) => row,
                    None => {
                        let empty = vec![String::new(); columns.len().max(1)];
                        rows.push((key, label.clone(), [empty.clone(), empty.clone(), empty]));
                        rows.len() - 1
                    }
                };
                for &column in &cells_of {
                    for (table, cell) in rows[row].2.iter_mut().zip(&cells) {
                        table[column] = cell.clone();
                    }
                }
                if swept.is_none() {
                    load.push((
                        key,
                        label,
                        [
                            vec![
                                s.sessions().to_string(),
                                s.not_converged().to_string(),
                                or_na(s.max_feedback()),
                                or_na(s.max_instructions()),
                                or_na(s.max_signals()),
                            ],
                            Vec::new(),
                            Vec::new(),
                        ],
                    ));
                }
            }
        }
        rows.sort_by_key(|r| r.0);
        load.sort_by_key(|r| r.0);
        let mut header = vec!["domain".to_string(), "criterion".to_string()];
        if several_decisions {
            header.push("decision".to_string());
        }
        header.push("model".to_string());
        if !extra.is_empty() {
            header.push("also varying".to_string());
        }
        let labels = header.len();
        let mut main_header = header.clone();
        match swept {
            Some(i) => main_header.extend(columns.iter().map(|v| format!("{}={v}", swept_name(i)))),
            None => main_header.push(format!("p{q}")),
        }
        let title = match format {
            Format::Markdown => format!("\n## {experiment}\n"),
            _ => format!("\n{experiment}\n"),
        };
        out.push_str(&title);
        let body = |k: usize| -> Vec<Vec<String>> {
            rows.iter()
                .map(|(_, label, cells)| {
                    let mut line = label.clone();
                    line.extend(cells[k].iter().cloned());
                    line
                })
                .collect()
        };
        out.push_str(&grid(&main_header, &body(0), labels, format));
        if let Some(ci) = ci {
            for (k, what) in [
                (
                    1,
                    "interquartile mean of steps to convergence over converged sessions",
                ),
                (2, "sessions not converged (Wilson interval)"),
            ] {
                let _ = match format {
                    Format::Markdown => writeln!(out, "\n### {experiment}: {what}, {ci} %\n"),
                    _ => writeln!(out, "\n{experiment}: {what}, {ci} %"),
                };
                let mut header = main_header.clone();
                if swept.is_none() {
                    header[labels] = if k == 1 { "IQM" } else { "not converged" }.to_string();
                }
                out.push_str(&grid(&header, &body(k), labels, format));
            }
        }
        if swept.is_none() {
            let _ = match format {
                Format::Markdown => writeln!(
                    out,
                    "\n### {experiment}: interaction load (maxima over converged sessions)\n"
                ),
                _ => writeln!(
                    out,
                    "\n{experiment}: interaction load (maxima over converged sessions)"
                ),
            };
            let mut header = header.clone();
            header.extend(
                [
                    "sessions",
                    "not converged",
                    "max feedback",
                    "max instructions",
                    "max signals",
                ]
                .map(String::from),
            );
            let body: Vec<Vec<String>> = load
                .into_iter()
                .map(|(_, mut label, [cells, _, _])| {
                    label.extend(cells);
                    label
                })
                .collect();
            out.push_str(&grid(&header, &body, labels, format));
        }
        if behaviour || super::behaviour::has_undesired(&configs) {
            out.push_str(&super::behaviour::table(experiment, &configs, format, q));
        }
    }
    out
}

fn or_na(value: Option<u64>) -> String {
    value.map_or_else(|| "NA".to_string(), |v| v.to_string())
}

/// A table: the first `labels` columns left-aligned, the figures right-aligned.
pub(crate) fn grid(
    header: &[String],
    rows: &[Vec<String>],
    labels: usize,
    format: Format,
) -> String {
    let width = |i: usize| {
        rows.iter()
            .map(|r| r[i].chars().count())
            .chain([header[i].chars().count()])
            .max()
            .unwrap_or(0)
    };
    let widths: Vec<usize> = (0..header.len()).map(width).collect();
    let line = |cells: &[String]| {
        let padded: Vec<String> = cells
            .iter()
            .enumerate()
            .map(|(i, c)| {
                if i < labels {
                    format!("{c:<w$}", w = widths[i])
                } else {
                    format!("{c:>w$}", w = widths[i])
                }
            })
            .collect();
        match format {
            Format::Markdown => format!("| {} |\n", padded.join(" | ")),
            _ => format!("{}\n", padded.join("  ").trim_end()),
        }
    };
    let mut out = line(header);
    if format == Format::Markdown {
        let rule: Vec<String> = widths
            .iter()
            .enumerate()
            .map(|(i, &w)| {
                let dashes = "-".repeat(w.max(3));
                if i < labels {
                    dashes
                } else {
                    format!("{}:", &dashes[1..])
                }
            })
            .collect();
        out.push_str(&format!("| {} |\n", rule.join(" | ")));
    }
    for row in rows {
        out.push_str(&line(row));
    }
    out
}
