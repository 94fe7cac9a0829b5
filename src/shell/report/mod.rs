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
//!
//! The module's parts: this file holds what a report is made of (its [`Format`] and
//! [`Options`], an experiment's swept parameter) and [`render`]s it; `read` reads a results
//! directory into [`ConfigRecord`]s (which files count, a configuration's parts merged), and
//! `record` one sessions file into its record; `tables` prints the text and Markdown tables,
//! `csv` the long CSV.

use std::path::Path;

use crate::config::{Parameter, ValueKind, PARAMETERS};
use crate::Error;

mod csv;
mod read;
mod record;
mod tables;

pub use self::csv::{csv, CSV_HEADER, CSV_INTERVAL_COLUMNS};
pub use self::read::read_sessions;
pub use self::record::ConfigRecord;
pub(crate) use self::tables::grid;
use self::tables::tables;
pub use self::tables::{interval_cell, interval_text};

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

/// The label of the parameters `extra` (candidate indices, [`swept_name`]) that vary beside
/// the swept one: `name=value` each, `-` where the model ignores it, space-separated.
pub(crate) fn also_varying(c: &ConfigRecord, extra: &[usize]) -> String {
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
