//! `tics sweep FILE`: every configuration of a sweep file into a Parquet dataset, then the
//! report. Everything is checked before the first session runs; a run that is
//! stopped resumes where it stopped when given the same command again.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use indicatif::ProgressBar;

use crate::config::{Config, DomainKey};
use crate::domain::Domain;
use crate::engine::{self, EngineKind, Job, RunOptions, SessionRange};
use crate::measure::paper_cell;
use crate::shell::report::{Format, Options};
use crate::shell::store::{self, Claim, Identity, ResultsDir, Store, Work};
use crate::shell::sweep::{parse_session_range, ConfigList, Point, Selection, Shard, Sweep};
use crate::shell::workload;

use super::progress::{self, say};
use super::report;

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
    /// i % N == K − 1, or with --plan FILE the units the plan gives worker K. Shards may
    /// share one results directory.
    #[arg(long, value_name = "K/N", conflicts_with = "configs")]
    shard: Option<Shard>,
    /// Run only these configurations: indices (`config_index`) and inclusive ranges,
    /// e.g. `3,7-9`.
    #[arg(long, value_name = "LIST")]
    configs: Option<String>,
    /// Run only sessions A..B (0-based, B excluded) of each configuration of --configs,
    /// published as part files (`config-0003.part-000-250.parquet`).
    #[arg(long, value_name = "A..B", requires = "configs")]
    session_range: Option<String>,
    /// Do not print the report at the end.
    #[arg(long)]
    no_report: bool,
    /// Alone: print the balanced plan (a pilot run's cost estimate, units, assignment to
    /// --workers) and exit. With --shard K/N and a plan file: run worker K's units.
    #[arg(long, value_name = "PLAN.json", num_args = 0..=1, conflicts_with = "configs")]
    plan: Option<Option<PathBuf>>,
    /// Also write the plan as JSON to this file (implies --plan).
    #[arg(long, value_name = "PLAN.json", conflicts_with_all = ["configs", "shard"])]
    plan_out: Option<PathBuf>,
    /// The workers the plan balances over [default: the number of cores].
    #[arg(long, value_name = "N")]
    workers: Option<u32>,
    /// Publish into --out the files of SRC, a results directory that `tics sweep` of the
    /// same sweep file wrote (one unit's files shipped back from a worker); runs nothing.
    #[arg(long, value_name = "SRC", conflicts_with_all = ["configs", "shard", "plan", "plan_out"])]
    adopt: Option<PathBuf>,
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
    /// What of the sweep this process runs.
    pub selection: Selection,
    pub force: bool,
    /// Stops the sweep early once set, by a caller that watches for interruptions itself
    /// (the Python module); `None`: Ctrl-C is handled here, by the process's own handler.
    pub cancel: Option<&'a AtomicBool>,
    /// Where the sweep tells what it does, for a caller that shows it itself (the Python
    /// module's one progress bar); `None`: on stderr, `tics sweep`'s lines and its bar.
    pub watch: Option<&'a dyn Watch>,
}

/// What a sweep tells a caller that shows its progress itself, in place of `tics sweep`'s
/// stderr: the same lines but the one per configuration, which a count replaces (a notebook
/// wants one bar, not a line per configuration). Called from the sweep's threads.
pub trait Watch: Sync {
    /// A line `tics sweep` would print on stderr.
    fn line(&self, line: String);
    /// `done` of the `total` units this run computes are written; first called with
    /// `done` 0 once `total` is known.
    fn units(&self, done: u64, total: u64);
    /// `steps` more session-steps were simulated.
    fn session_steps(&self, steps: u64);
}

pub fn run(args: SweepArgs) -> anyhow::Result<()> {
    let sweep = Sweep::load(&args.file).context("checking the sweep file")?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("results").join(&sweep.name));
    if let Some(src) = &args.adopt {
        return adopt(&sweep, &out, src);
    }
    if args.workers.is_some() && args.plan.is_none() && args.plan_out.is_none() {
        return Err(crate::Error::param(
            "workers",
            "--workers is the plan's; give it with --plan (and --plan-out)",
        )
        .into());
    }
    let plan_file = match (&args.plan, &args.shard) {
        (Some(Some(file)), Some(shard)) => Some((*shard, file.clone())),
        (Some(Some(_)), None) => {
            return Err(crate::Error::param(
                "plan",
                "--plan FILE runs one worker's units and needs --shard K/N; to make a plan, give --plan alone (with --plan-out FILE to keep it)",
            )
            .into())
        }
        (Some(None), Some(_)) => {
            return Err(crate::Error::param(
                "plan",
                "--shard K/N --plan needs the plan's file: --plan PLAN.json (made with --plan-out)",
            )
            .into())
        }
        (Some(None), None) => return make_plan(&args, &sweep, &out),
        (None, _) if args.plan_out.is_some() => return make_plan(&args, &sweep, &out),
        (None, _) => None,
    };
    let selection = match (&args.configs, args.shard, plan_file) {
        (Some(list), _, _) => Selection::Configs {
            configs: list.parse::<ConfigList>()?,
            range: args
                .session_range
                .as_deref()
                .map(parse_session_range)
                .transpose()?,
        },
        (None, _, Some((shard, file))) => {
            let plan = workload::Plan::load(&file)?;
            Selection::Units(plan.worker_units(&sweep, shard, &file)?)
        }
        (None, shard, None) => Selection::Shard(shard.unwrap_or(Shard::ALL)),
    };
    let plan = Plan {
        sweep: &sweep,
        out,
        threads: args.threads,
        selection,
        force: args.force,
        cancel: None,
        watch: None,
    };
    if args.no_report {
        simulate(&plan)
    } else {
        execute(&plan)
    }
}

/// `tics sweep FILE --plan`: the pilot, the units and their assignment, printed (and
/// written with `--plan-out`).
fn make_plan(args: &SweepArgs, sweep: &Sweep, out: &Path) -> anyhow::Result<()> {
    let workers = match args.workers {
        Some(n) if !(1..=MAX_WORKERS).contains(&n) => {
            return Err(crate::Error::param(
                "workers",
                format!("must be between 1 and {MAX_WORKERS}, e.g. --workers 8 (one per process the plan runs in)"),
            )
            .into())
        }
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get() as u32),
    };
    // Refused before the pilot runs, not after.
    if let Some(file) = &args.plan_out {
        store::check_output_path(file, "--plan-out")?;
    }
    let domains = domains(sweep.points.iter())?;
    let domain_of = |point: &Point| &domains[&point.config.domain_key()];
    let estimates =
        workload::pilot(sweep, &domain_of, args.threads).context("running the pilot")?;
    let store = Store::open(out).context("reading the results directory")?;
    let done = |point: &Point, part: Option<SessionRange>| {
        store.unit_done(sweep, point, part, domain_of(point))
    };
    let plan = workload::Plan::new(sweep, &estimates, workers, &done);
    if let Some(file) = &args.plan_out {
        plan.save(file)?;
    }
    super::write_stdout(&plan.describe())?;
    if let Some(file) = &args.plan_out {
        say!(
            "plan written to {}; run worker K of {workers} with `tics sweep FILE --shard K/{workers} --plan {}`",
            file.display(),
            file.display()
        );
    }
    Ok(())
}

/// The most workers a plan balances over: far more processes than any cluster runs one sweep
/// on, and a bound on the plan's memory.
const MAX_WORKERS: u32 = 1 << 16;

/// The domain of every point of `points`, built once per (domain, map).
fn domains<'p>(
    points: impl Iterator<Item = &'p Point>,
) -> anyhow::Result<HashMap<DomainKey, Domain>> {
    let mut domains: HashMap<DomainKey, Domain> = HashMap::new();
    for point in points {
        let key = point.config.domain_key();
        if let std::collections::hash_map::Entry::Vacant(slot) = domains.entry(key) {
            let domain = crate::shell::maps::load_domain(&point.config)
                .with_context(|| format!("building the domain of {}", point.id()))?;
            slot.insert(domain);
        }
    }
    Ok(domains)
}

/// `tics sweep FILE --out DIR --adopt SRC`: every file of `src` is verified against this
/// sweep, then published into `out` ([`store::adopt`]).
fn adopt(sweep: &Sweep, out: &Path, src: &Path) -> anyhow::Result<()> {
    let domains = domains(sweep.points.iter())?;
    let domain_of = |point: &Point| &domains[&point.config.domain_key()];
    let adopted = store::adopt(out, src, sweep, &domain_of)
        .with_context(|| format!("adopting {}", src.display()))?;
    for line in &adopted.notes {
        say!("{line}");
    }
    say!(
        "adopted {} files of {} into {} ({} already there and valid, kept)",
        adopted.written + adopted.kept,
        src.display(),
        out.display(),
        adopted.kept
    );
    Ok(())
}

/// `tics` with no arguments: the built-in paper sweep into `results/paper`.
pub fn paper() -> anyhow::Result<()> {
    let sweep = Sweep::paper().context("checking the built-in paper sweep")?;
    execute(&Plan {
        sweep: &sweep,
        out: Path::new("results").join(&sweep.name),
        threads: 0,
        selection: Selection::ALL,
        force: false,
        cancel: None,
        watch: None,
    })
}

/// Runs the sweep of `plan`, then prints its report.
pub fn execute(plan: &Plan) -> anyhow::Result<()> {
    simulate(plan)?;
    report::print(&plan.out, Format::Table, 99.0, Options::default())
}

/// Runs the sweep of `plan` into its results directory, saying on stderr (or to the plan's
/// [`Watch`]) what it finds and does; the report is left to the caller. Every check that can refuse comes before the
/// directory is touched; the store ([`Store::survey`]) decides what is done, and the claim
/// keeps other versions of the sweep out until the last file is published.
pub fn simulate(plan: &Plan) -> anyhow::Result<()> {
    let sweep = plan.sweep;
    let tell = |line: String| match plan.watch {
        Some(watch) => watch.line(line),
        None => say!("{line}"),
    };
    let units: Vec<Work> = sweep
        .units(&plan.selection)?
        .into_iter()
        .map(|u| Work {
            point: &sweep.points[u.config_index as usize],
            part: u.part,
        })
        .collect();
    // The sweep was validated when parsed; the domains are built again here, once each.
    let domains = domains(units.iter().map(|u| u.point))?;
    let domain_of = |point: &Point| &domains[&point.config.domain_key()];
    // Each distinct recorded configuration (and part) runs once, and is written under
    // every point that names it. Grouped over all the selected units first, so that the
    // memory check refuses before anything is written.
    let group = |units: &[Work<'_>]| -> Vec<Vec<usize>> {
        let mut groups: Vec<Vec<usize>> = Vec::new();
        let mut group_of: HashMap<(String, Option<SessionRange>), usize> = HashMap::new();
        for (i, unit) in units.iter().enumerate() {
            let key = (
                Identity::of(sweep, unit.point, domain_of(unit.point)).key(),
                unit.part,
            );
            let n = *group_of.entry(key).or_insert_with(|| {
                groups.push(Vec::new());
                groups.len() - 1
            });
            groups[n].push(i);
        }
        groups
    };
    let normalized = |units: &[Work<'_>], groups: &[Vec<usize>]| -> Vec<Config> {
        groups
            .iter()
            .map(|g| units[g[0]].point.config.normalized())
            .collect()
    };
    {
        let groups = group(&units);
        let configs = normalized(&units, &groups);
        let jobs = jobs_of(&units, &groups, &configs, &domains);
        super::memory::ensure_fits(&jobs, EngineKind::Batch, plan.threads)?;
    }
    let dir = ResultsDir::new(&plan.out);
    let writer = dir
        .claim(sweep, plan.force)
        .context("preparing the results directory")?;
    let stale = dir.remove_stale_temporaries();
    if plan.cancel.is_none() {
        interrupt::install(&plan.out);
    }
    let store = Store::open(&plan.out).context("reading the results directory")?;
    let state = store
        .survey(sweep, &plan.selection, &units, &domain_of)
        .context("checking the results already in the directory")?;
    drop(store);
    let what = if plan.selection == Selection::ALL {
        "configurations".to_string()
    } else {
        format!("units ({})", plan.selection)
    };
    match &writer.claim {
        Claim::Fresh => tell(format!(
            "sweep `{}` (seed {}): {} {what} into {}",
            sweep.name,
            sweep.seed,
            units.len(),
            plan.out.display()
        )),
        Claim::Resume { edited } => {
            if *edited {
                tell(format!(
                    "sweep `{}` (seed {}): the sweep file differs from the one recorded in {}; each configuration is matched by its parameters, not by the text",
                    sweep.name,
                    sweep.seed,
                    plan.out.display()
                ));
            }
            tell(format!(
                "sweep `{}` (seed {}): resuming in {}: {} of {} {what} already done, {} to run",
                sweep.name,
                sweep.seed,
                plan.out.display(),
                units.len() - state.compute.len(),
                units.len(),
                state.compute.len()
            ));
        }
        Claim::MovedAside { moved_to } => tell(format!(
            "--force: moved the previous contents of {} to {} (delete it yourself once you no longer need it); sweep `{}` (seed {}): {} {what}",
            plan.out.display(),
            moved_to.display(),
            sweep.name,
            sweep.seed,
            units.len()
        )),
    }
    if !stale.is_empty() {
        tell(format!(
            "removed {} temporary files left by a stopped run",
            stale.len()
        ));
    }
    for note in &state.notes {
        tell(note.clone());
    }
    let computing: HashSet<_> = state.compute.iter().map(Work::key).collect();
    for unit in &units {
        if !computing.contains(&unit.key()) {
            interrupt::kept(&unit.point.experiment, &unit.label());
        }
    }

    let groups = group(&state.compute);
    if groups.len() < state.compute.len() {
        tell(format!(
            "{} units to run are {} distinct ones: each is simulated once and written under every configuration that names it",
            state.compute.len(),
            groups.len()
        ));
    }
    let configs = normalized(&state.compute, &groups);
    let jobs = jobs_of(&state.compute, &groups, &configs, &domains);

    let to_run = state.compute.len() as u64;
    let bar = match plan.watch {
        Some(watch) => {
            watch.units(0, to_run);
            ProgressBar::hidden()
        }
        None => progress::configurations(to_run),
    };
    let started = Instant::now();
    let steps_done = AtomicU64::new(0);
    let speed = |steps: u64| {
        if let Some(watch) = plan.watch {
            watch.session_steps(steps);
        }
        let total = steps_done.fetch_add(steps, Ordering::Relaxed) + steps;
        let rate = total as f64 / started.elapsed().as_secs_f64().max(1e-9);
        bar.set_message(format!("{:.1} M session-steps/s", rate / 1e6));
    };
    let options = RunOptions {
        engine: EngineKind::Batch,
        threads: plan.threads,
        progress: Some(&speed),
        cancel: plan.cancel,
    };
    let written = AtomicU64::new(0);
    // Configurations follow one another on the same workers; each is written as soon as its
    // last session ends, while the workers go on with the next ones.
    let outcome = engine::run_each(&jobs, &options, |n, experiment| {
        let domain = jobs[n].domain;
        for &i in &groups[n] {
            let unit = state.compute[i];
            let point = unit.point;
            dir.publish(sweep, unit, domain, &experiment, &state.keep)?;
            let done = written.fetch_add(1, Ordering::Relaxed) + 1;
            interrupt::kept(&point.experiment, &unit.label());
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
                "[{done}/{}] {} {} {} {}{}: p99 {} ({:.1} s)",
                state.compute.len(),
                point.experiment,
                unit.label(),
                domain.name,
                point.config.model,
                swept.concat(),
                figures.join(", "),
                experiment.wall_seconds
            );
            match plan.watch {
                Some(watch) => watch.units(done, to_run),
                None => bar.suspend(|| say!("{line}")),
            }
            bar.inc(1);
        }
        Ok::<(), anyhow::Error>(())
    });
    bar.finish_and_clear();
    if let Err(e) = outcome {
        let kept = units.len() - state.compute.len() + written.load(Ordering::Relaxed) as usize;
        tell(format!(
            "stopped: {kept} of {} {what} are complete in {} and stay valid; run the same command again to finish",
            units.len(),
            plan.out.display()
        ));
        return Err(e.context("running the sweep"));
    }
    let total = steps_done.load(Ordering::Relaxed);
    let wall = started.elapsed().as_secs_f64();
    tell(format!(
        "ran {} units in {:.1} s ({:.1} M session-steps/s); results in {}",
        state.compute.len(),
        wall,
        total as f64 / wall.max(1e-9) / 1e6,
        plan.out.display()
    ));
    let store = Store::open(&plan.out).context("reading the results directory")?;
    let missing = sweep.points.iter().filter(|p| !store.published(p)).count();
    if missing > 0 {
        tell(format!("{missing} configurations of the sweep are not complete in {} yet (other shards or parts); the report covers those that are", plan.out.display()));
    }
    drop(writer);
    Ok(())
}

/// The jobs of `groups` of `units`, one per group: its first unit's sessions on its
/// normalised configuration (`configs`, in group order).
fn jobs_of<'a>(
    units: &[Work<'a>],
    groups: &[Vec<usize>],
    configs: &'a [Config],
    domains: &'a HashMap<DomainKey, Domain>,
) -> Vec<Job<'a>> {
    groups
        .iter()
        .zip(configs)
        .map(|(g, config)| {
            let first = units[g[0]];
            Job {
                // A configuration records its episodes when any point that names it asks
                // for them.
                record_episodes: g.iter().any(|&i| units[i].point.record_episodes),
                ..Job::new(config, &domains[&first.point.config.domain_key()])
                    .sessions(first.sessions())
                    // Points naming the configuration may snapshot it differently: the
                    // largest is what the memory must hold.
                    .snapshotted(
                        g.iter()
                            .filter_map(|&i| units[i].point.snapshot.as_ref())
                            .max_by_key(|s| s.episodes.len() as u64 * u64::from(s.sessions)),
                    )
            }
        })
        .collect()
}

/// Ctrl-C during a sweep: the first stops the process within a poll interval, after saying
/// which configurations are complete (their files are published whole, so they are kept)
/// and removing this process's temporary files; a second one, should the first hang, kills
/// at once.
mod interrupt {
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicU32, Ordering};
    use std::sync::Mutex;
    use std::time::Duration;

    use crate::shell::cli::progress::say;
    use crate::shell::store;

    /// Ctrl-C presses so far; the signal handler only counts, which is all it may safely do.
    static PRESSES: AtomicU32 = AtomicU32::new(0);

    /// The complete units, as `experiment/config-0007` (and a part's sessions).
    static KEPT: Mutex<Vec<String>> = Mutex::new(Vec::new());

    /// How often the watcher looks for a press: well under the second a user waits.
    const POLL: Duration = Duration::from_millis(50);

    extern "C" fn on_sigint(_: libc::c_int) {
        if PRESSES.fetch_add(1, Ordering::SeqCst) >= 1 {
            // The second press: exit now, without running anything that is not
            // async-signal-safe.
            unsafe { libc::_exit(130) };
        }
    }

    /// Notes that the files of unit `label` of `experiment` are complete.
    pub fn kept(experiment: &str, label: &str) {
        KEPT.lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(format!("{experiment}/{label}"));
    }

    /// Installs the handler and its watcher for a sweep into `out`.
    pub fn install(out: &Path) {
        let handler: extern "C" fn(libc::c_int) = on_sigint;
        // SAFETY: the handler only touches an atomic and calls `_exit`, both
        // async-signal-safe; `signal` is given a valid function pointer.
        unsafe { libc::signal(libc::SIGINT, handler as libc::sighandler_t) };
        let out: PathBuf = out.to_path_buf();
        std::thread::spawn(move || loop {
            std::thread::sleep(POLL);
            if PRESSES.load(Ordering::SeqCst) == 0 {
                continue;
            }
            store::remove_temporaries_in_progress();
            let kept = KEPT.lock().unwrap_or_else(|e| e.into_inner()).clone();
            let list = if kept.is_empty() {
                "none".to_string()
            } else {
                kept.join(", ")
            };
            say!(
                "\ninterrupted: {} configurations are complete in {} and kept ({list}); the others were in flight and are dropped. Run the same command again to finish.",
                kept.len(),
                out.display()
            );
            std::process::exit(130);
        });
    }
}
