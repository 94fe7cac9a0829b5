//! `tics report DIR`: the paper's tables from a sweep's Parquet files.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::progress::say;
use crate::shell::report::{self, Format, Options};

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A results directory written by `tics sweep`.
    dir: PathBuf,
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
    /// The percentile of steps to convergence in the cells (the paper's is 99).
    #[arg(long, default_value_t = 99.0, value_parser = parse_percentile)]
    percentile: f64,
    /// Report without the files that cannot be trusted (unreadable, truncated, foreign, with
    /// the wrong number of rows), each named in a warning; without it they stop the report.
    #[arg(long)]
    skip_bad: bool,
    /// Merge files written with different results versions of tics (their numbers may not be
    /// comparable); without it such a mix is refused, naming the files.
    #[arg(long)]
    allow_mixed: bool,
    /// Add confidence intervals at this level in percent (e.g. 95): a bootstrap interval to
    /// each percentile, the interquartile mean with its interval, and Wilson's interval of the
    /// share not converged; CSV gains their columns.
    #[arg(long, value_name = "PERCENT", value_parser = parse_ci)]
    ci: Option<f64>,
    /// Add each experiment's table of what the sessions did (steps, feedback, negative
    /// feedback, instructions, states visited, undesired states, values learned: mean, median
    /// and the percentile); with `--format csv`, print that table's long CSV instead. The robot
    /// experiment's domain gets the table without it.
    #[arg(long)]
    behaviour: bool,
    /// Instead of the tables, write every configuration's learning curves to this Parquet
    /// file (the curves dataset's columns): a configuration split into parts as their
    /// histograms merged, the curves of all its sessions. This is what to plot.
    #[arg(long, value_name = "FILE.parquet")]
    curves: Option<PathBuf>,
}

/// A confidence level in percent for `--ci`, strictly between 0 and 100.
pub fn parse_ci(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(ci) if ci > 0.0 && ci < 100.0 => Ok(ci),
        _ => Err(format!(
            "`{text}` is not a confidence level; give a percentage above 0 and below 100, such as 95"
        )),
    }
}

/// A percentile for `--percentile`, from 0 to 100.
pub fn parse_percentile(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(q) if (0.0..=100.0).contains(&q) => Ok(q),
        _ => Err(format!(
            "`{text}` is not a percentile; give a number from 0 to 100"
        )),
    }
}

pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    if let Some(out) = &args.curves {
        crate::shell::store::check_output_path(out, "--curves")?;
        let (batches, warnings) = crate::shell::curves::merged(&args.dir)
            .with_context(|| format!("reading the curves of {}", args.dir.display()))?;
        for warning in &warnings {
            say!("warning: {warning}");
        }
        crate::shell::curves::write(out, &batches)?;
        say!(
            "wrote the curves of {} configurations to {}",
            batches.len(),
            out.display()
        );
        return Ok(());
    }
    let options = Options {
        skip_bad: args.skip_bad,
        allow_mixed: args.allow_mixed,
        ci: args.ci,
        behaviour: args.behaviour,
    };
    print(&args.dir, args.format, args.percentile, options)
}

/// Prints the report of `dir` on stdout, and what was skipped or is missing on stderr.
pub fn print(
    dir: &std::path::Path,
    format: Format,
    q: f64,
    options: Options,
) -> anyhow::Result<()> {
    let rendered = report::render(dir, format, q, options)
        .with_context(|| format!("reporting on {}", dir.display()))?;
    for warning in &rendered.warnings {
        say!("warning: {warning}");
    }
    super::write_stdout(&rendered.text)
}
