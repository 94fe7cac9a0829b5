//! `tics report DIR`: the paper's tables from a sweep's Parquet files.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use tics::report::{self, Format};

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A results directory written by `tics sweep`.
    dir: PathBuf,
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
    /// The percentile of steps to convergence in the cells (the paper's is 99).
    #[arg(long, default_value_t = 99.0, value_parser = parse_percentile)]
    percentile: f64,
}

fn parse_percentile(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(q) if (0.0..=100.0).contains(&q) => Ok(q),
        _ => Err(format!(
            "`{text}` is not a percentile; give a number from 0 to 100"
        )),
    }
}

pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    print(&args.dir, args.format, args.percentile)
}

/// Prints the report of `dir` on stdout.
pub fn print(dir: &std::path::Path, format: Format, q: f64) -> anyhow::Result<()> {
    let text = report::render(dir, format, q)
        .with_context(|| format!("reporting on {}", dir.display()))?;
    print!("{text}");
    Ok(())
}
