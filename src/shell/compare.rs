//! `tics compare A B`: two results directories, or two experiments, matched cell by cell.
//!
//! A *cell* is a configuration and a criterion. Cells of A and B match when their criterion
//! and every recorded parameter are equal, except the seed, the number of sessions and the
//! ones the user lets differ (`--ignore model`, to set a model variant against its
//! baseline); a parameter that one side's model ignores (null) matches any value. The
//! experiment's name counts too, unless a side names its experiment. Each matched cell gets
//! [`crate::measure::compare::compare`]'s figures; cells of either side without a match are
//! named in warnings, and a comparison in which nothing matches is refused.
//!
//! [`Format::Csv`] is one long table, a row per matched cell × statistic, with the columns
//! of [`CSV_HEADER`]; `analysis/plots.py` draws its forest plot from it.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use crate::config::{Parameter, Relevance, PARAMETERS};
use crate::measure::compare::{compare, Comparison, Figure};
use crate::measure::{Interval, RESAMPLES};
use crate::shell::report::{
    self, also_varying, by_experiment, grid, interval_cell, swept_name, varying, ConfigRecord,
    Format,
};
use crate::Error;

/// The header of [`Format::Csv`]. `experiment` is A's, `experiment_b` B's; `parameter` and
/// `value` are A's experiment's swept parameter, as in `tics report`'s CSV, and `other` the
/// further parameters that vary in it (`name=value`, space-separated). Empty where there is
/// no figure; `inf`/`-inf` for an open or infinite end.
pub const CSV_HEADER: &str = "experiment,experiment_b,domain,criterion,decision,model,parameter,value,other,statistic,ci,sessions_a,not_converged_a,a,a_lo,a_hi,sessions_b,not_converged_b,b,b_lo,b_hi,ratio,ratio_lo,ratio_hi,diff_lo,diff_hi,differs";

/// One side of the comparison: a results directory, and optionally one of its experiments.
#[derive(Clone, Debug)]
pub struct Side {
    pub dir: PathBuf,
    pub experiment: Option<String>,
}

/// What to compare, and how.
#[derive(Clone, Debug)]
pub struct Options {
    pub statistics: Vec<Figure>,
    /// In percent, in (0, 100).
    pub ci: f64,
    /// Parameters that may differ between matched cells, besides the seed and the sessions.
    /// By their `tics run` names ([`ignored_parameter`] checks them).
    pub ignore: Vec<&'static str>,
    /// How each directory is read, as `tics report` reads it.
    pub read: report::Options,
}

/// One matched cell and statistic.
#[derive(Clone, Debug)]
pub struct Row {
    pub experiment_a: String,
    pub experiment_b: String,
    /// The domain, and the map's name for a map file (the tables show it, as the report's do).
    pub domain: String,
    pub domain_label: String,
    pub criterion: String,
    /// `None` for a model without interpretation.
    pub decision: Option<String>,
    pub model: String,
    /// A's experiment's swept parameter and its value; empty when it has none.
    pub parameter: String,
    pub value: String,
    pub other: String,
    pub comparison: Comparison,
}

/// The comparison and what the reader should know: unmatched cells, skipped files.
#[derive(Clone, Debug)]
pub struct Compared {
    pub rows: Vec<Row>,
    pub warnings: Vec<String>,
}

/// The parameter names `--ignore` takes, for its error message.
fn ignorable() -> String {
    PARAMETERS
        .iter()
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The parameter `--ignore` names; an error naming the choices for another name.
pub fn ignored_parameter(name: &str) -> Result<&'static str, Error> {
    crate::config::parameter(name)
        .map(|p| p.name)
        .ok_or_else(|| {
            Error::param(
                "ignore",
                format!("`{name}` is not a parameter; give one of {}", ignorable()),
            )
        })
}

/// Reads both sides and matches their cells.
pub fn compare_dirs(a: &Side, b: &Side, options: &Options) -> Result<Compared, Error> {
    let same_dir = match (a.dir.canonicalize(), b.dir.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    if same_dir && a.experiment == b.experiment {
        return Err(Error::param(
            "experiment-b",
            "A and B are the same results; name two experiments of the directory with --experiment-a and --experiment-b, or give two directories",
        ));
    }
    let (records_a, mut warnings) = read_side(a, options.read)?;
    let (records_b, warnings_b) = read_side(b, options.read)?;
    warnings.extend(warnings_b);
    let by_name = a.experiment.is_none() && b.experiment.is_none();
    let key = |r: &ConfigRecord, criterion: &str| cell_key(r, criterion, by_name, &options.ignore);

    let mut index_b: HashMap<String, Vec<(&ConfigRecord, usize)>> = HashMap::new();
    for r in &records_b {
        for (k, c) in r.criteria.iter().enumerate() {
            index_b
                .entry(key(r, c.criterion()))
                .or_default()
                .push((r, k));
        }
    }
    let mut matched_b: Vec<(String, u32, usize)> = Vec::new();
    let mut unmatched_a: Vec<String> = Vec::new();
    let mut rows = Vec::new();
    let confidence = options.ci / 100.0;
    for (experiment, configs) in by_experiment(&records_a) {
        let vary = varying(&configs);
        let swept = vary.first().copied();
        for r in configs {
            for sample_a in &r.criteria {
                let candidates: Vec<(&ConfigRecord, usize)> = index_b
                    .get(&key(r, sample_a.criterion()))
                    .into_iter()
                    .flatten()
                    .filter(|(rb, _)| compatible(r, rb, &options.ignore))
                    .copied()
                    .collect();
                let Some(&(rb, kb)) = candidates.first() else {
                    unmatched_a.push(describe(r, sample_a.criterion()));
                    continue;
                };
                if candidates.len() > 1 {
                    warnings.push(format!(
                        "{} matches {} cells of B; it is compared with the first, {}",
                        describe(r, sample_a.criterion()),
                        candidates.len(),
                        describe(rb, sample_a.criterion())
                    ));
                }
                matched_b.push((rb.experiment.clone(), rb.config_index, kb));
                let (parameter, value) = swept.map_or((String::new(), String::new()), |i| {
                    let value = r
                        .parameter(i)
                        .map_or_else(|| "-".to_string(), |v| v.to_string());
                    (swept_name(i).to_string(), value)
                });
                let other = also_varying(r, vary.get(1..).unwrap_or_default());
                for comparison in
                    compare(sample_a, &rb.criteria[kb], &options.statistics, confidence)
                {
                    rows.push(Row {
                        experiment_a: experiment.to_string(),
                        experiment_b: rb.experiment.clone(),
                        domain: r.domain().to_string(),
                        domain_label: r.domain_label(),
                        criterion: sample_a.criterion().to_string(),
                        decision: r.decision().map(String::from),
                        model: r.model().to_string(),
                        parameter: parameter.clone(),
                        value: value.clone(),
                        other: other.clone(),
                        comparison,
                    });
                }
            }
        }
    }
    let unmatched_b: Vec<String> = records_b
        .iter()
        .flat_map(|r| {
            r.criteria
                .iter()
                .enumerate()
                .map(move |(k, c)| (r, k, c.criterion()))
        })
        .filter(|&(r, k, _)| {
            !matched_b
                .iter()
                .any(|(e, i, kb)| *e == r.experiment && *i == r.config_index && *kb == k)
        })
        .map(|(r, _, c)| describe(r, c))
        .collect();
    if rows.is_empty() {
        return Err(Error::param(
            "ignore",
            format!(
                "no cell of A ({}) matches one of B ({}): they differ in more than the seed and the sessions; let parameters differ with --ignore, or name the experiments to compare",
                a.dir.display(),
                b.dir.display()
            ),
        ));
    }
    for (side, cells) in [("A", unmatched_a), ("B", unmatched_b)] {
        if !cells.is_empty() {
            let shown: Vec<&str> = cells.iter().take(5).map(String::as_str).collect();
            let more = if cells.len() > 5 { ", …" } else { "" };
            warnings.push(format!(
                "{} cells of {side} have no match on the other side and are left out: {}{more}",
                cells.len(),
                shown.join("; ")
            ));
        }
    }
    Ok(Compared { rows, warnings })
}

/// One side's records, restricted to its experiment when it names one.
fn read_side(
    side: &Side,
    read: report::Options,
) -> Result<(Vec<ConfigRecord>, Vec<String>), Error> {
    let (records, warnings) = report::read_sessions(&side.dir, read)?;
    let Some(experiment) = &side.experiment else {
        return Ok((records, warnings));
    };
    let mut names: Vec<&str> = records.iter().map(|r| r.experiment.as_str()).collect();
    names.dedup();
    if !names.contains(&experiment.as_str()) {
        return Err(Error::dataset(
            &side.dir,
            format!(
                "has no experiment `{experiment}`; it has {}",
                names
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    let records = records
        .into_iter()
        .filter(|r| &r.experiment == experiment)
        .collect();
    Ok((records, warnings))
}

/// Whether parameter `p` takes part in matching: not the seed, the sessions or an ignored one.
fn matched(p: &Parameter, ignore: &[&str]) -> bool {
    !matches!(p.name, "seed" | "sessions") && !ignore.contains(&p.name)
}

/// The parameters every model records: a cell's key covers them (with its criterion, and its
/// experiment's name when `by_name`), and [`compatible`] the others.
fn cell_key(r: &ConfigRecord, criterion: &str, by_name: bool, ignore: &[&str]) -> String {
    let mut key = if by_name {
        format!("{}|", r.experiment)
    } else {
        String::new()
    };
    for (p, value) in PARAMETERS.iter().zip(&r.parameters) {
        if !matched(p, ignore) || p.relevance != Relevance::Always {
            continue;
        }
        let _ = match value {
            Some(v) => write!(key, "{}={v}|", p.name),
            None => write!(key, "{}=|", p.name),
        };
    }
    key.push_str(criterion);
    key
}

/// Whether two cells of the same key agree on the parameters only some models use: equal
/// where both models use them, whatever they are where either ignores them (null, SPEC §6)
/// — so that, with `--ignore model`, an FB baseline matches FB+PU at its feedback rates.
fn compatible(a: &ConfigRecord, b: &ConfigRecord, ignore: &[&str]) -> bool {
    PARAMETERS
        .iter()
        .zip(a.parameters.iter().zip(&b.parameters))
        .filter(|(p, _)| matched(p, ignore) && p.relevance != Relevance::Always)
        .all(|(_, pair)| match pair {
            (Some(x), Some(y)) => x == y,
            _ => true,
        })
}

/// A cell as a warning names it.
fn describe(r: &ConfigRecord, criterion: &str) -> String {
    format!("{} config {} {criterion}", r.experiment, r.config_index)
}

/// The comparison as a table (or markdown), experiments in A's order.
pub fn render(compared: &Compared, format: Format, a: &Side, b: &Side, ci: f64) -> String {
    if format == Format::Csv {
        return csv(&compared.rows, ci);
    }
    let name = |side: &Side| match &side.experiment {
        Some(e) => format!("{} (experiment {e})", side.dir.display()),
        None => side.dir.display().to_string(),
    };
    let mut out = String::new();
    let _ = writeln!(out, "A: {}\nB: {}", name(a), name(b));
    let _ = writeln!(
        out,
        "cells: figure of steps to convergence over converged sessions [{ci} % percentile-bootstrap interval] (sessions not converged); B / A [{ci} % interval, {RESAMPLES} resamples of each side drawn independently]; *: the {ci} % interval of B − A excludes 0"
    );
    let mut groups: Vec<(&str, Vec<&Row>)> = Vec::new();
    for row in &compared.rows {
        match groups.iter_mut().find(|(e, _)| *e == row.experiment_a) {
            Some((_, rows)) => rows.push(row),
            None => groups.push((&row.experiment_a, vec![row])),
        }
    }
    for (experiment, rows) in groups {
        let other_name = &rows[0].experiment_b;
        let title = if other_name == experiment {
            experiment.to_string()
        } else {
            format!("{experiment} against {other_name}")
        };
        let _ = match format {
            Format::Markdown => writeln!(out, "\n## {title}\n"),
            _ => writeln!(out, "\n{title}"),
        };
        let swept = rows.iter().any(|r| !r.parameter.is_empty());
        let others = rows.iter().any(|r| !r.other.is_empty());
        let several_decisions = rows.iter().any(|r| r.decision != rows[0].decision);
        let mut header: Vec<String> = vec!["domain".into(), "criterion".into()];
        if several_decisions {
            header.push("decision".into());
        }
        header.push("model".into());
        if swept {
            header.push(rows[0].parameter.clone());
        }
        if others {
            header.push("also varying".into());
        }
        header.push("statistic".into());
        let labels = header.len();
        header.extend(["A", "B", "B / A", ""].map(String::from));
        let body: Vec<Vec<String>> = rows
            .iter()
            .map(|r| {
                let c = &r.comparison;
                let mut line = vec![r.domain_label.clone(), r.criterion.clone()];
                if several_decisions {
                    line.push(r.decision.clone().unwrap_or_else(|| "-".to_string()));
                }
                line.push(r.model.clone());
                if swept {
                    line.push(if r.value.is_empty() {
                        "-".to_string()
                    } else {
                        r.value.clone()
                    });
                }
                if others {
                    line.push(r.other.clone());
                }
                line.push(c.figure.name());
                line.push(interval_cell(c.a.value, c.a.interval, c.a.not_converged));
                line.push(interval_cell(c.b.value, c.b.interval, c.b.not_converged));
                line.push(ratio_cell(c.ratio, c.ratio_interval));
                line.push(if c.differs { "*" } else { "" }.to_string());
                line
            })
            .collect();
        out.push_str(&grid(&header, &body, labels, format));
    }
    let differ = compared
        .rows
        .iter()
        .filter(|r| r.comparison.differs)
        .count();
    let _ = writeln!(
        out,
        "\n{differ} of {} comparisons differ (*) at {ci} %",
        compared.rows.len()
    );
    out
}

/// A ratio with its interval: `0.97 [0.91, 1.04]`, `NA` without one.
fn ratio_cell(ratio: Option<f64>, interval: Interval) -> String {
    let Some(ratio) = ratio else {
        return "NA".to_string();
    };
    let end = |v: Option<f64>| v.map_or_else(|| "inf".to_string(), |v| format!("{v:.2}"));
    match interval.lo {
        Some(lo) => format!("{ratio:.2} [{:.2}, {}]", lo, end(interval.hi)),
        None => format!("{ratio:.2}"),
    }
}

/// The long CSV ([`CSV_HEADER`]).
fn csv(rows: &[Row], ci: f64) -> String {
    // As `tics report --format csv` writes its figures: two decimals; ratios four.
    let figure = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.2}"));
    let ratio = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.4}"));
    let upper = |interval: Interval, write: &dyn Fn(Option<f64>) -> String| match interval {
        Interval {
            lo: Some(_),
            hi: None,
        } => "inf".to_string(),
        Interval { hi, .. } => write(hi),
    };
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for r in rows {
        let c = &r.comparison;
        let fields = [
            r.experiment_a.clone(),
            r.experiment_b.clone(),
            r.domain.clone(),
            r.criterion.clone(),
            r.decision.clone().unwrap_or_default(),
            r.model.clone(),
            r.parameter.clone(),
            r.value.clone(),
            r.other.clone(),
            c.figure.name(),
            ci.to_string(),
            c.a.sessions.to_string(),
            c.a.not_converged.to_string(),
            figure(c.a.value),
            figure(c.a.interval.lo),
            upper(c.a.interval, &figure),
            c.b.sessions.to_string(),
            c.b.not_converged.to_string(),
            figure(c.b.value),
            figure(c.b.interval.lo),
            upper(c.b.interval, &figure),
            ratio(c.ratio),
            ratio(c.ratio_interval.lo),
            upper(c.ratio_interval, &ratio),
            figure(c.difference.lo),
            upper(c.difference, &figure),
            c.differs.to_string(),
        ];
        let quoted: Vec<String> = fields.iter().map(|f| quote(f)).collect();
        out.push_str(&quoted.join(","));
        out.push('\n');
    }
    out
}

/// A CSV field, quoted when it holds a comma or a quote.
fn quote(field: &str) -> String {
    if field.contains([',', '"', '\n']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}
