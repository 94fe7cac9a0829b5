//! `tics sweep FILE`: every configuration of a sweep file into a Parquet dataset, then the
//! report. Everything is checked before the first session runs; a run that is
//! stopped resumes where it stopped when given the same command again.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use tics::config::DomainKind;
use tics::domain::Domain;
use tics::engine::{self, EngineKind, RunOptions};
use tics::metrics::paper_cell;
use tics::output::{self, Claim, ResultsDir};
use tics::report::Format;
use tics::sweep::{Point, Shard, Sweep};

use super::{progress, report};

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// A sweep file (format: sweeps/README.md), e.g. sweeps/quick.toml.
    file: PathBuf,
    /// The results directory [default: results/<the sweep's name>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (0: one per core); the configurations run back to back on them.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Run only shard K of N (1-based): configuration i belongs to shard K iff
    /// i % N == K − 1. Shards may share one results directory.
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    /// Move results of another sweep found in the directory to DIR.old-<time> and start
    /// afresh (nothing is deleted).
    #[arg(long)]
    force: bool,
}

/// How a sweep is run, whichever way it was asked for.
pub struct Plan<'a> {
    pub sweep: &'a Sweep,
    pub out: PathBuf,
    pub threads: usize,
    pub shard: Shard,
    pub force: bool,
}

pub fn run(args: SweepArgs) -> anyhow::Result<()> {
    let sweep = Sweep::load(&args.file).context("checking the sweep file")?;
    let out = args
        .out
        .unwrap_or_else(|| Path::new("results").join(&sweep.name));
    execute(&Plan {
        sweep: &sweep,
        out,
        threads: args.threads,
        shard: args.shard.unwrap_or(Shard::ALL),
        force: args.force,
    })
}

/// `tics` with no arguments: the built-in paper sweep into `results/paper`.
pub fn paper() -> anyhow::Result<()> {
    let sweep = Sweep::paper().context("checking the built-in paper sweep")?;
    execute(&Plan {
        sweep: &sweep,
        out: Path::new("results").join(&sweep.name),
        threads: 0,
        shard: Shard::ALL,
        force: false,
    })
}

pub fn execute(plan: &Plan) -> anyhow::Result<()> {
    let sweep = plan.sweep;
    // The sweep was validated when parsed; the domains are built again here, once each.
    let mut domains: HashMap<(DomainKind, Option<PathBuf>), Domain> = HashMap::new();
    for point in sweep.shard(plan.shard) {
        let key = (point.config.domain, point.config.map.clone());
        if let std::collections::hash_map::Entry::Vacant(slot) = domains.entry(key) {
            let domain = point
                .config
                .build_domain()
                .with_context(|| format!("building the domain of {}", point.id()))?;
            slot.insert(domain);
        }
    }
    let dir = ResultsDir::new(&plan.out);
    let claim = dir
        .claim(sweep, plan.force)
        .context("preparing the results directory")?;
    let shard_points: Vec<&Point> = sweep.shard(plan.shard).collect();
    let todo: Vec<&Point> = shard_points
        .iter()
        .copied()
        .filter(|p| !dir.is_done(p))
        .collect();
    let shard_note = if plan.shard == Shard::ALL {
        String::new()
    } else {
        format!(", shard {}", plan.shard)
    };
    match &claim {
        Claim::Fresh => eprintln!(
            "sweep `{}` (seed {}): {} configurations{shard_note} into {}",
            sweep.name,
            sweep.seed,
            shard_points.len(),
            plan.out.display()
        ),
        Claim::Resume => eprintln!(
            "sweep `{}` (seed {}): resuming in {}{shard_note}: {} of {} configurations already done, {} to run",
            sweep.name,
            sweep.seed,
            plan.out.display(),
            shard_points.len() - todo.len(),
            shard_points.len(),
            todo.len()
        ),
        Claim::MovedAside { moved_to } => eprintln!(
            "--force: moved the previous contents of {} to {} (delete it yourself once you no longer need it); sweep `{}` (seed {}): {} configurations{shard_note}",
            plan.out.display(),
            moved_to.display(),
            sweep.name,
            sweep.seed,
            shard_points.len()
        ),
    }

    let bar = progress::configurations(todo.len() as u64);
    let started = Instant::now();
    let steps_done = AtomicU64::new(0);
    let speed = |steps: u64| {
        let total = steps_done.fetch_add(steps, Ordering::Relaxed) + steps;
        let rate = total as f64 / started.elapsed().as_secs_f64().max(1e-9);
        bar.set_message(format!("{:.1} M session-steps/s", rate / 1e6));
    };
    let jobs: Vec<_> = todo
        .iter()
        .map(|point| {
            let key = (point.config.domain, point.config.map.clone());
            (&point.config, &domains[&key])
        })
        .collect();
    super::memory::ensure_fits(&jobs, EngineKind::Batch, plan.threads)?;
    let options = RunOptions {
        engine: EngineKind::Batch,
        threads: plan.threads,
        progress: Some(&speed),
    };
    // Configurations follow one another on the same workers; each is written as soon as its
    // last session ends, while the workers go on with the next ones.
    engine::run_each(&jobs, &options, |n, experiment| {
        let point = todo[n];
        let domain = jobs[n].1;
        let metadata = output::provenance(sweep, point, experiment.wall_seconds);
        // Curves first: the sessions file is what the report reads, so it appears last.
        let curves = output::curves_batch(point, &experiment)?;
        output::write_parquet(&dir.curves_path(point), &curves, metadata.clone())?;
        let sessions = output::sessions_batch(point, domain, &experiment)?;
        output::write_parquet(&dir.sessions_path(point), &sessions, metadata)?;
        let figures: Vec<String> = experiment
            .summary(domain)
            .iter()
            .map(|c| format!("{} {}", c.criterion, paper_cell(c.p99, c.not_converged)))
            .collect();
        let swept: Vec<String> = point
            .swept
            .iter()
            .filter(|(k, _)| k != "domain" && k != "model")
            .map(|(k, v)| format!(" {k}={v}"))
            .collect();
        let line = format!(
            "[{}/{}] {} {} {} {}{}: p99 {} ({:.1} s)",
            n + 1,
            todo.len(),
            point.experiment,
            point.id(),
            domain.name,
            point.config.model,
            swept.concat(),
            figures.join(", "),
            experiment.wall_seconds
        );
        bar.suspend(|| eprintln!("{line}"));
        bar.inc(1);
        Ok::<(), anyhow::Error>(())
    })
    .context("running the sweep")?;
    bar.finish_and_clear();
    let total = steps_done.load(Ordering::Relaxed);
    let wall = started.elapsed().as_secs_f64();
    eprintln!(
        "ran {} configurations in {:.1} s ({:.1} M session-steps/s); results in {}",
        todo.len(),
        wall,
        total as f64 / wall.max(1e-9) / 1e6,
        plan.out.display()
    );
    let missing = sweep.points.iter().filter(|p| !dir.is_done(p)).count();
    if missing > 0 {
        eprintln!("{missing} configurations of the sweep are not in {} yet (other shards); the report covers those that are", plan.out.display());
    }
    report::print(&plan.out, Format::Table, 99.0)
}
