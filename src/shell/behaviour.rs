//! The behaviour table of `tics report`: what the sessions did on their way, in the layout of
//! the study's robot experiment table (SPEC §8; the measures are
//! [`crate::measure::behaviour`]'s).
//!
//! Per experiment, a row per measure in the study's order and a column per configuration.
//! A cell is the mean over the configuration's sessions, then its median and its `q`-th
//! percentile: `135.2 (131 / 190)`. A measure the domain does not define is `-`.
//!
//! A column is named by what tells the experiment's configurations apart: every parameter
//! that takes two values among them, as `name=value` (`-` where the model ignores it), or
//! the model alone when none does.

use std::fmt::Write as _;

use super::report::{grid, ConfigRecord, Format};
use crate::config::PARAMETERS;
use crate::measure::MEASURES;

/// Whether any of `configs` ran on a domain with undesired states, whose experiments get the
/// table without being asked.
pub fn has_undesired(configs: &[&ConfigRecord]) -> bool {
    let undesired = MEASURES
        .iter()
        .position(|m| m.column == "undesired_steps")
        .expect("the measures include the steps in undesired states");
    configs.iter().any(|c| c.behaviour.count(undesired) > 0)
}

/// The parameters, by index into [`PARAMETERS`], that take two values in `configs`. A
/// model that ignores a parameter (null) takes none, so FB beside FB+PU does not make the
/// instruction rates vary.
fn distinguishing(configs: &[&ConfigRecord]) -> Vec<usize> {
    (0..PARAMETERS.len())
        .filter(|&i| {
            let mut values = configs.iter().filter_map(|c| c.parameters[i].as_ref());
            values
                .next()
                .is_some_and(|first| values.any(|v| v != first))
        })
        .collect()
}

/// The column label of `config` among the configurations that `parameters` tell apart.
fn label(config: &ConfigRecord, parameters: &[usize]) -> String {
    if parameters.is_empty() {
        return config.model().to_string();
    }
    parameters
        .iter()
        .map(|&i| {
            let value = config.parameters[i]
                .as_ref()
                .map_or_else(|| "-".to_string(), ToString::to_string);
            format!("{}={value}", PARAMETERS[i].name)
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// A figure as the table shows it: whole numbers as such, others to one decimal.
fn figure(value: f64) -> String {
    let tenths = (value * 10.0).round() / 10.0;
    if tenths.fract() == 0.0 {
        format!("{tenths:.0}")
    } else {
        format!("{tenths:.1}")
    }
}

/// One experiment's behaviour table, with its title.
pub fn table(experiment: &str, configs: &[&ConfigRecord], format: Format, q: f64) -> String {
    let parameters = distinguishing(configs);
    let mut header = vec!["measure".to_string()];
    header.extend(configs.iter().map(|c| label(c, &parameters)));
    let rows: Vec<Vec<String>> = MEASURES
        .iter()
        .enumerate()
        .map(|(m, measure)| {
            let mut row = vec![measure.label.to_string()];
            row.extend(configs.iter().map(|c| {
                let b = &c.behaviour;
                match (b.mean(m), b.percentile(m, 50.0), b.percentile(m, q)) {
                    (Some(mean), Some(median), Some(high)) => {
                        format!("{} ({} / {})", figure(mean), figure(median), figure(high))
                    }
                    _ => "-".to_string(),
                }
            }));
            row
        })
        .collect();
    let what = format!("what the sessions did: mean (median / p{q}) over sessions");
    let mut out = String::new();
    let _ = match format {
        Format::Markdown => writeln!(out, "\n### {experiment}: {what}\n"),
        _ => writeln!(out, "\n{experiment}: {what}"),
    };
    out.push_str(&grid(&header, &rows, 1, format));
    out
}

/// The first line of [`csv`], with `q` the report's percentile.
pub fn csv_header(q: f64) -> String {
    format!("experiment,config_index,configuration,measure,sessions,mean,p50,p{q}")
}

/// Every experiment's behaviour table as one long CSV: a row per configuration × measure,
/// empty cells where the domain does not define the measure.
pub fn csv(records: &[ConfigRecord], q: f64) -> String {
    let mut out = csv_header(q);
    out.push('\n');
    for (experiment, configs) in super::report::by_experiment(records) {
        let parameters = distinguishing(&configs);
        for c in &configs {
            let configuration = label(c, &parameters);
            for (m, measure) in MEASURES.iter().enumerate() {
                let b = &c.behaviour;
                let cell = |x: Option<f64>| x.map(|x| x.to_string()).unwrap_or_default();
                let _ = writeln!(
                    out,
                    "{experiment},{},{},{},{},{},{},{}",
                    c.config_index,
                    quoted(&configuration),
                    measure.label,
                    b.count(m),
                    cell(b.mean(m)),
                    cell(b.percentile(m, 50.0)),
                    cell(b.percentile(m, q)),
                );
            }
        }
    }
    out
}

/// A CSV field, quoted when it holds a comma or a quote.
fn quoted(text: &str) -> String {
    if text.contains([',', '"']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_and_fields() {
        assert_eq!(figure(135.0), "135");
        assert_eq!(figure(135.24), "135.2");
        assert_eq!(
            figure(175.99),
            "176",
            "a whole number once rounded to tenths"
        );
        assert_eq!(quoted("model=FB+RU"), "model=FB+RU");
        assert_eq!(quoted("a,b"), "\"a,b\"");
        assert_eq!(
            csv_header(99.0),
            "experiment,config_index,configuration,measure,sessions,mean,p50,p99"
        );
    }
}
