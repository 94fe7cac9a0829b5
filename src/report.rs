//! The paper's tables from a results directory (SPEC §5, §7; `tics report`).
//!
//! The report reads only the Parquet files of `DIR/sessions` (see [`crate::output`]), so it
//! works on a directory copied from elsewhere, on a partial sweep and on merged shards. For
//! each configuration and criterion it computes what [`crate::metrics::summarize`] computes
//! from a run (SPEC §5): sessions not converged, a percentile of `steps_to_convergence` over
//! converged sessions (numpy's linear interpolation, [`crate::metrics::percentile`]) and the
//! interaction load.
//!
//! Each experiment becomes one table: rows domain × criterion × (decision, when it varies) ×
//! model, in the order the sweep lists them, and one column per value of the experiment's
//! swept parameter — the first candidate of [`swept_name`] that takes more than one value. Further varying
//! parameters join the row label. Cells are [`crate::metrics::paper_cell`]s. An experiment
//! without a swept parameter also gets an interaction-load table.
//!
//! [`Format::Csv`] is one long table instead, a row per configuration × criterion, in a
//! layout that the Python analysis reproduces exactly: do not change it lightly.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::fs::{self, File};
use std::path::{Path, PathBuf};

use arrow::array::{Array, BooleanArray, Float64Array, StringArray, UInt32Array, UInt64Array};
use arrow::record_batch::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::metrics::{paper_cell, percentile};
use crate::output::FLOAT_PARAMETERS;
use crate::Error;

/// The integer parameters that may be an experiment's swept one, after the
/// [`FLOAT_PARAMETERS`] in order of precedence.
const INTEGER_SWEPT: [&str; 3] = ["episodes", "max_steps", "stable_episodes"];

/// How many parameters may be an experiment's swept one.
pub const SWEPT_COUNT: usize = FLOAT_PARAMETERS.len() + INTEGER_SWEPT.len();

/// The dataset column name of candidate `i` for the swept parameter: the
/// [`FLOAT_PARAMETERS`] first, then `episodes`, `max_steps`, `stable_episodes`.
pub fn swept_name(i: usize) -> &'static str {
    FLOAT_PARAMETERS
        .get(i)
        .copied()
        .unwrap_or_else(|| INTEGER_SWEPT[i - FLOAT_PARAMETERS.len()])
}

/// The header of [`Format::Csv`].
pub const CSV_HEADER: &str = "experiment,domain,criterion,decision,model,parameter,value,sessions,not_converged,percentile,steps,max_feedback,max_instructions,max_signals";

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

/// One criterion's figures over a configuration's sessions.
#[derive(Clone, Debug, PartialEq)]
pub struct CriterionStats {
    pub criterion: String,
    pub sessions: u32,
    pub not_converged: u32,
    /// `steps_to_convergence` of the converged sessions, sorted.
    pub steps: Vec<u64>,
    pub max_feedback: Option<u64>,
    pub max_instructions: Option<u64>,
    pub max_signals: Option<u64>,
}

/// A parameter's value, printed as Rust's `{}` prints it (`1`, `0.3`).
#[derive(Clone, Copy, Debug)]
pub enum Value {
    Float(f64),
    Int(u32),
}

impl PartialEq for Value {
    fn eq(&self, other: &Value) -> bool {
        match (self, other) {
            (Value::Float(a), Value::Float(b)) => a.to_bits() == b.to_bits(),
            (Value::Int(a), Value::Int(b)) => a == b,
            _ => false,
        }
    }
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Float(v) => write!(f, "{v}"),
            Value::Int(v) => write!(f, "{v}"),
        }
    }
}

/// One configuration as read back from its sessions file.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigRecord {
    /// From the Hive path, `experiment=NAME`.
    pub experiment: String,
    pub config_index: u32,
    pub domain: String,
    pub map: Option<String>,
    pub model: String,
    pub decision: String,
    /// [`FLOAT_PARAMETERS`], in order.
    pub floats: [f64; FLOAT_PARAMETERS.len()],
    pub sessions: u32,
    pub episodes: u32,
    pub max_steps: u32,
    pub stable_episodes: u32,
    /// In the domain's criterion order.
    pub criteria: Vec<CriterionStats>,
}

impl ConfigRecord {
    /// The value of candidate `i` ([`swept_name`]).
    pub fn parameter(&self, i: usize) -> Value {
        match i {
            i if i < FLOAT_PARAMETERS.len() => Value::Float(self.floats[i]),
            i if i == FLOAT_PARAMETERS.len() => Value::Int(self.episodes),
            i if i == FLOAT_PARAMETERS.len() + 1 => Value::Int(self.max_steps),
            _ => Value::Int(self.stable_episodes),
        }
    }

    fn domain_label(&self) -> String {
        self.map.clone().unwrap_or_else(|| self.domain.clone())
    }
}

/// Reads every configuration under `dir/sessions`, sorted by experiment name, then
/// `config_index`.
pub fn read_sessions(dir: &Path) -> Result<Vec<ConfigRecord>, Error> {
    let root = dir.join("sessions");
    let mut records = Vec::new();
    let parts = match fs::read_dir(&root) {
        Ok(parts) => parts,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(Error::dataset(
                dir,
                "has no `sessions` dataset; run `tics sweep` into it first",
            ))
        }
        Err(e) => return Err(Error::io(&root, e)),
    };
    for part in parts {
        let part = part.map_err(|e| Error::io(&root, e))?.path();
        let name = part
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Some(experiment) = name.strip_prefix("experiment=") else {
            continue;
        };
        let mut files: Vec<PathBuf> = fs::read_dir(&part)
            .map_err(|e| Error::io(&part, e))?
            .filter_map(|f| f.ok().map(|f| f.path()))
            .filter(|p| {
                let n = p.file_name().map(|n| n.to_string_lossy().into_owned());
                // Hidden names are the writer's temporary files.
                n.is_some_and(|n| !n.starts_with('.') && n.ends_with(".parquet"))
            })
            .collect();
        files.sort();
        for file in files {
            records.push(read_file(experiment, &file)?);
        }
    }
    if records.is_empty() {
        return Err(Error::dataset(
            dir,
            "holds no finished configuration yet; run `tics sweep` into it first",
        ));
    }
    records.sort_by(|a, b| {
        (a.experiment.as_str(), a.config_index).cmp(&(b.experiment.as_str(), b.config_index))
    });
    Ok(records)
}

fn column<'a, T: 'static>(batch: &'a RecordBatch, name: &str, path: &Path) -> Result<&'a T, Error> {
    batch
        .column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| {
            Error::dataset(
                path,
                format!("column `{name}` is missing or of the wrong type; was this file written by `tics sweep`?"),
            )
        })
}

fn optional(array: &UInt64Array, i: usize) -> Option<u64> {
    array.is_valid(i).then(|| array.value(i))
}

/// Reads one sessions file into its configuration's figures.
fn read_file(experiment: &str, path: &Path) -> Result<ConfigRecord, Error> {
    let bad = |e: &dyn std::fmt::Display| Error::dataset(path, format!("cannot read: {e}"));
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| bad(&e))?
        .build()
        .map_err(|e| bad(&e))?;
    let mut record: Option<ConfigRecord> = None;
    for batch in reader {
        let batch = batch.map_err(|e| bad(&e))?;
        if batch.num_rows() == 0 {
            continue;
        }
        let criterion = column::<StringArray>(&batch, "criterion", path)?;
        let converged = column::<BooleanArray>(&batch, "converged", path)?;
        let steps = column::<UInt64Array>(&batch, "steps_to_convergence", path)?;
        let feedback = column::<UInt64Array>(&batch, "feedback_to_convergence", path)?;
        let instructions = column::<UInt64Array>(&batch, "instructions_total", path)?;
        let record = match &mut record {
            Some(r) => r,
            None => {
                let u32_at = |name| column::<UInt32Array>(&batch, name, path).map(|c| c.value(0));
                let text = |name| column::<StringArray>(&batch, name, path);
                let map = text("map")?;
                let mut floats = [0.0; 9];
                for (f, name) in floats.iter_mut().zip(FLOAT_PARAMETERS) {
                    *f = column::<Float64Array>(&batch, name, path)?.value(0);
                }
                record.insert(ConfigRecord {
                    experiment: experiment.to_string(),
                    config_index: u32_at("config_index")?,
                    domain: text("domain")?.value(0).to_string(),
                    map: map.is_valid(0).then(|| map.value(0).to_string()),
                    model: text("model")?.value(0).to_string(),
                    decision: text("decision")?.value(0).to_string(),
                    floats,
                    sessions: u32_at("sessions")?,
                    episodes: u32_at("episodes")?,
                    max_steps: u32_at("max_steps")?,
                    stable_episodes: u32_at("stable_episodes")?,
                    criteria: Vec::new(),
                })
            }
        };
        for i in 0..batch.num_rows() {
            let name = criterion.value(i);
            let c = match record.criteria.iter().position(|c| c.criterion == name) {
                Some(c) => c,
                None => {
                    record.criteria.push(CriterionStats {
                        criterion: name.to_string(),
                        sessions: 0,
                        not_converged: 0,
                        steps: Vec::new(),
                        max_feedback: None,
                        max_instructions: None,
                        max_signals: None,
                    });
                    record.criteria.len() - 1
                }
            };
            let stats = &mut record.criteria[c];
            stats.sessions += 1;
            match (converged.value(i), optional(steps, i), optional(feedback, i)) {
                (true, Some(s), Some(f)) => {
                    let n = instructions.value(i);
                    stats.steps.push(s);
                    stats.max_feedback = stats.max_feedback.max(Some(f));
                    stats.max_instructions = stats.max_instructions.max(Some(n));
                    stats.max_signals = stats.max_signals.max(Some(f + n));
                }
                (false, None, None) => stats.not_converged += 1,
                _ => {
                    return Err(Error::dataset(
                        path,
                        format!("row {i}: `converged` disagrees with `steps_to_convergence`/`feedback_to_convergence` being null"),
                    ))
                }
            }
        }
    }
    let mut record = record.ok_or_else(|| Error::dataset(path, "has no rows"))?;
    for c in &mut record.criteria {
        c.steps.sort_unstable();
    }
    Ok(record)
}

/// The candidate index ([`swept_name`]) of the experiment's swept parameter, and every parameter that
/// varies in it.
fn varying(configs: &[&ConfigRecord]) -> Vec<usize> {
    (0..SWEPT_COUNT)
        .filter(|&i| {
            configs
                .iter()
                .any(|c| c.parameter(i) != configs[0].parameter(i))
        })
        .collect()
}

/// The report of the results in `dir`, `q` being the percentile (the paper's is 99).
pub fn render(dir: &Path, format: Format, q: f64) -> Result<String, Error> {
    let records = read_sessions(dir)?;
    Ok(match format {
        Format::Csv => csv(&records, q),
        Format::Table | Format::Markdown => tables(&records, format, q),
    })
}

/// Groups records by experiment, keeping `records`' order.
fn by_experiment(records: &[ConfigRecord]) -> Vec<(&str, Vec<&ConfigRecord>)> {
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

/// The long table of [`Format::Csv`]; `records` are sorted by experiment, config_index.
pub fn csv(records: &[ConfigRecord], q: f64) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for (experiment, configs) in by_experiment(records) {
        let swept = varying(&configs).first().copied();
        for c in &configs {
            let (parameter, value) = swept.map_or((String::new(), String::new()), |i| {
                (swept_name(i).to_string(), c.parameter(i).to_string())
            });
            for s in &c.criteria {
                let steps = percentile(&s.steps, q).map_or_else(String::new, |v| format!("{v:.2}"));
                let _ = writeln!(
                    out,
                    "{experiment},{},{},{},{},{parameter},{value},{},{},{q},{steps},{},{},{}",
                    c.domain,
                    s.criterion,
                    c.decision,
                    c.model,
                    s.sessions,
                    s.not_converged,
                    count(s.max_feedback),
                    count(s.max_instructions),
                    count(s.max_signals),
                );
            }
        }
    }
    out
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
fn tables(records: &[ConfigRecord], format: Format, q: f64) -> String {
    let mut groups = by_experiment(records);
    groups.sort_by_key(|(_, configs)| configs.first().map_or(0, |c| c.config_index));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "p{q} of steps to convergence over converged sessions; (n): sessions that did not converge; NA: none converged"
    );
    for (experiment, configs) in groups {
        let vary = varying(&configs);
        let swept = vary.first().copied();
        let extra: Vec<usize> = vary.iter().skip(1).copied().collect();
        let several_decisions = configs.iter().any(|c| c.decision != configs[0].decision);
        let extra_label = |c: &ConfigRecord| {
            extra
                .iter()
                .map(|&i| format!("{}={}", swept_name(i), c.parameter(i)))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let domain_rank = ranks(&configs, ConfigRecord::domain_label);
        let decision_rank = ranks(&configs, |c| c.decision.clone());
        let model_rank = ranks(&configs, |c| c.model.clone());
        let extra_rank = ranks(&configs, extra_label);
        let mut columns: Vec<Value> = Vec::new();
        if let Some(i) = swept {
            for c in &configs {
                if !columns.contains(&c.parameter(i)) {
                    columns.push(c.parameter(i));
                }
            }
        }
        // Row key → (sort key, label cells, a cell per column).
        type Row = (
            (usize, usize, usize, usize, usize),
            Vec<String>,
            Vec<String>,
        );
        let mut rows: Vec<Row> = Vec::new();
        let mut load: Vec<Row> = Vec::new();
        for c in &configs {
            let column = swept.map_or(0, |i| {
                columns
                    .iter()
                    .position(|v| *v == c.parameter(i))
                    .unwrap_or(0)
            });
            for (k, s) in c.criteria.iter().enumerate() {
                let mut label = vec![c.domain_label(), s.criterion.clone()];
                if several_decisions {
                    label.push(c.decision.clone());
                }
                label.push(c.model.clone());
                if !extra.is_empty() {
                    label.push(extra_label(c));
                }
                let key = (
                    domain_rank[&c.domain_label()],
                    k,
                    decision_rank[&c.decision],
                    model_rank[&c.model],
                    extra_rank[&extra_label(c)],
                );
                let cell = paper_cell(percentile(&s.steps, q), s.not_converged);
                match rows.iter_mut().find(|(k2, _, _)| *k2 == key) {
                    Some((_, _, cells)) => cells[column] = cell,
                    None => {
                        let mut cells = vec![String::new(); columns.len().max(1)];
                        cells[column] = cell;
                        rows.push((key, label.clone(), cells));
                    }
                }
                if swept.is_none() {
                    load.push((
                        key,
                        label,
                        vec![
                            s.sessions.to_string(),
                            s.not_converged.to_string(),
                            or_na(s.max_feedback),
                            or_na(s.max_instructions),
                            or_na(s.max_signals),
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
        let body: Vec<Vec<String>> = rows
            .into_iter()
            .map(|(_, mut label, cells)| {
                label.extend(cells);
                label
            })
            .collect();
        out.push_str(&grid(&main_header, &body, labels, format));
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
                .map(|(_, mut label, cells)| {
                    label.extend(cells);
                    label
                })
                .collect();
            out.push_str(&grid(&header, &body, labels, format));
        }
    }
    out
}

fn or_na(value: Option<u64>) -> String {
    value.map_or_else(|| "NA".to_string(), |v| v.to_string())
}

/// A table: the first `labels` columns left-aligned, the figures right-aligned.
fn grid(header: &[String], rows: &[Vec<String>], labels: usize, format: Format) -> String {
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
