//! `tics compare A B`: two results directories, or two experiments, matched cell by cell
//! (see [`crate::shell::compare`]).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::progress::say;
use super::report::parse_ci;
use crate::measure::compare::Figure;
use crate::shell::compare::{self, ignored_parameter, Options, Side};
use crate::shell::report::{self, Format};

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The baseline: a results directory written by `tics sweep`.
    a: PathBuf,
    /// The one compared with it: another results directory, or the same with
    /// --experiment-a and --experiment-b.
    b: PathBuf,
    /// Only this experiment of A; cells then match whatever B's experiment is called.
    #[arg(long, value_name = "NAME")]
    experiment_a: Option<String>,
    /// Only this experiment of B.
    #[arg(long, value_name = "NAME")]
    experiment_b: Option<String>,
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
    /// The confidence of every interval, in percent.
    #[arg(long, value_name = "PERCENT", default_value_t = 95.0, value_parser = parse_ci)]
    ci: f64,
    /// The figures compared, comma-separated: percentiles of steps to convergence (`p99`)
    /// and the interquartile mean (`iqm`).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "p50,p90,p99,iqm",
        value_parser = parse_statistic
    )]
    statistics: Vec<Figure>,
    /// Parameters that may differ between matched cells, comma-separated (the seed and the
    /// number of sessions always may): `--ignore model` sets a variant against its baseline.
    #[arg(long, value_delimiter = ',', value_name = "PARAMETER")]
    ignore: Vec<String>,
    /// Leave out the files that cannot be trusted, as `tics report --skip-bad` does.
    #[arg(long)]
    skip_bad: bool,
    /// Merge files of different results versions within a side, as `tics report
    /// --allow-mixed` does.
    #[arg(long)]
    allow_mixed: bool,
}

fn parse_statistic(text: &str) -> Result<Figure, String> {
    text.parse().map_err(|e: crate::Error| e.to_string())
}

pub fn run(args: CompareArgs) -> anyhow::Result<()> {
    let ignore = args
        .ignore
        .iter()
        .map(|name| ignored_parameter(name))
        .collect::<Result<Vec<_>, _>>()?;
    let options = Options {
        statistics: args.statistics,
        ci: args.ci,
        ignore,
        read: report::Options {
            skip_bad: args.skip_bad,
            allow_mixed: args.allow_mixed,
            ci: None,
            behaviour: false,
        },
    };
    let a = Side {
        dir: args.a,
        experiment: args.experiment_a,
    };
    let b = Side {
        dir: args.b,
        experiment: args.experiment_b,
    };
    let compared = compare::compare_dirs(&a, &b, &options)
        .with_context(|| format!("comparing {} with {}", a.dir.display(), b.dir.display()))?;
    for warning in &compared.warnings {
        say!("warning: {warning}");
    }
    super::write_stdout(&compare::render(&compared, args.format, &a, &b, args.ci))
}
