//! The report as one long CSV table ([`super::Format::Csv`]), a row per configuration ×
//! criterion (SPEC §5's figures): the layout that the Python analysis reproduces exactly, so
//! do not change it lightly. With a confidence each row gains the columns of
//! [`CSV_INTERVAL_COLUMNS`]; without one the output is what it was, byte for byte.

use std::fmt::Write as _;

use super::{by_experiment, swept_name, varying, ConfigRecord};
use crate::measure::{CriterionIntervals, CriterionSample, Interval};

/// The header of [`Format::Csv`].
///
/// [`Format::Csv`]: super::Format::Csv
pub const CSV_HEADER: &str = "experiment,domain,criterion,decision,model,parameter,value,sessions,not_converged,percentile,steps,max_feedback,max_instructions,max_signals";

/// The columns [`Format::Csv`] appends to [`CSV_HEADER`] with a confidence: the confidence in
/// percent, the interval of `steps`, the IQM of steps to convergence and its interval, and
/// Wilson's interval of the share of sessions not converged. Empty where there is no figure;
/// `inf` for an upper end that is open.
///
/// [`Format::Csv`]: super::Format::Csv
pub const CSV_INTERVAL_COLUMNS: &str =
    "ci,lo,hi,iqm,iqm_lo,iqm_hi,not_converged_lo,not_converged_hi";

fn count(value: Option<u64>) -> String {
    value.map_or_else(String::new, |v| v.to_string())
}

/// The long table of [`Format::Csv`]; `records` are sorted by experiment, config_index. With
/// confidence `ci` (percent), each row gains [`CSV_INTERVAL_COLUMNS`].
///
/// [`Format::Csv`]: super::Format::Csv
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
