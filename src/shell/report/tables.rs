//! The report as plain-text or Markdown tables (SPEC §5, §7), one per experiment: rows
//! domain × criterion × (decision, when it varies) × model in sweep order, a column per value
//! of the swept parameter, cells in the paper's style ([`crate::measure::paper_cell`]); with
//! a confidence, the intervals and the IQM and not-converged tables; without a swept
//! parameter, the interaction load. [`grid`] aligns a table for the other reports too.

use std::collections::HashMap;
use std::fmt::Write as _;

use super::{also_varying, by_experiment, swept_name, varying, ConfigRecord, Format};
use crate::config::Value;
use crate::measure::{paper_cell, CriterionIntervals, CriterionSample, Interval};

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
pub(super) fn tables(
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
        let extra_label = |c: &ConfigRecord| also_varying(c, &extra);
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
        if behaviour || crate::shell::behaviour::has_undesired(&configs) {
            out.push_str(&crate::shell::behaviour::table(
                experiment, &configs, format, q,
            ));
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
