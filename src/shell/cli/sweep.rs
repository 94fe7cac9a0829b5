//! `tics sweep FILE`: every configuration of a sweep file into a Parquet dataset, then the
//! report. Everything is checked before the first session runs; a run that is
//! stopped resumes where it stopped when given the same command again.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use crate::config::DomainKind;
use crate::domain::Domain;
use crate::engine::{self, EngineKind, Job, RunOptions};
use crate::measure::paper_cell;
use crate::shell::dataset::{self, Kind};
use crate::shell::report::{Format, Options};
use crate::shell::store::{self, Claim, FileInfo, Identity, ResultsDir, Verdict};
use crate::shell::sweep::{Point, Shard, Sweep};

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
    /// Stops the sweep early once set, by a caller that watches for interruptions itself
    /// (the Python module); `None`: Ctrl-C is handled here, by the process's own handler.
    pub cancel: Option<&'a AtomicBool>,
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
        cancel: None,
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
        cancel: None,
    })
}

/// Runs the sweep of `plan`, then prints its report.
pub fn execute(plan: &Plan) -> anyhow::Result<()> {
    simulate(plan)?;
    report::print(&plan.out, Format::Table, 99.0, Options::default())
}

/// Runs the sweep of `plan` into its results directory, saying on stderr what it finds and
/// does; the report is left to the caller.
pub fn simulate(plan: &Plan) -> anyhow::Result<()> {
    let sweep = plan.sweep;
    // The sweep was validated when parsed; the domains are built again here, once each.
    let mut domains: HashMap<(DomainKind, Option<PathBuf>), Domain> = HashMap::new();
    for point in sweep.shard(plan.shard) {
        let key = (point.config.domain, point.config.map.clone());
        if let std::collections::hash_map::Entry::Vacant(slot) = domains.entry(key) {
            let domain = crate::shell::maps::load_domain(&point.config)
                .with_context(|| format!("building the domain of {}", point.id()))?;
            slot.insert(domain);
        }
    }
    let domain_of = |point: &Point| &domains[&(point.config.domain, point.config.map.clone())];
    let dir = ResultsDir::new(&plan.out);
    let claim = dir
        .claim(sweep, plan.force)
        .context("preparing the results directory")?;
    let stale = dir.remove_stale_temporaries();
    if plan.cancel.is_none() {
        interrupt::install(&plan.out);
    }
    let shard_points: Vec<&Point> = sweep.shard(plan.shard).collect();
    let state = survey(&dir, sweep, plan.shard, &shard_points, &domain_of)
        .context("checking the results already in the directory")?;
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
        Claim::Resume { edited } => {
            if *edited {
                eprintln!(
                    "sweep `{}` (seed {}): the sweep file differs from the one recorded in {}; each configuration is matched by its parameters, not by the text",
                    sweep.name,
                    sweep.seed,
                    plan.out.display()
                );
            }
            eprintln!(
                "sweep `{}` (seed {}): resuming in {}{shard_note}: {} of {} configurations already done, {} to run",
                sweep.name,
                sweep.seed,
                plan.out.display(),
                shard_points.len() - state.compute.len(),
                shard_points.len(),
                state.compute.len()
            );
        }
        Claim::MovedAside { moved_to } => eprintln!(
            "--force: moved the previous contents of {} to {} (delete it yourself once you no longer need it); sweep `{}` (seed {}): {} configurations{shard_note}",
            plan.out.display(),
            moved_to.display(),
            sweep.name,
            sweep.seed,
            shard_points.len()
        ),
    }
    if !stale.is_empty() {
        eprintln!(
            "removed {} temporary files left by a stopped run",
            stale.len()
        );
    }
    for note in &state.notes {
        eprintln!("{note}");
    }
    for point in &shard_points {
        if !state
            .compute
            .iter()
            .any(|p| p.config_index == point.config_index)
        {
            interrupt::kept(point);
        }
    }

    // Each distinct recorded configuration runs once, and is written under every point
    // that names it.
    let mut groups: Vec<Vec<&Point>> = Vec::new();
    let mut group_of: HashMap<String, usize> = HashMap::new();
    for point in &state.compute {
        let key = Identity::of(sweep, point, domain_of(point)).key();
        let n = *group_of.entry(key).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[n].push(point);
    }
    if groups.len() < state.compute.len() {
        eprintln!(
            "{} configurations to run are {} distinct ones: each is simulated once and written under every configuration that names it",
            state.compute.len(),
            groups.len()
        );
    }
    let normalized: Vec<_> = groups.iter().map(|g| g[0].config.normalized()).collect();
    let jobs: Vec<_> = groups
        .iter()
        .zip(&normalized)
        // A configuration records its episodes when any point that names it asks for them.
        .map(|(g, config)| Job {
            record_episodes: g.iter().any(|p| p.record_episodes),
            ..Job::new(config, domain_of(g[0]))
        })
        .collect();
    super::memory::ensure_fits(&jobs, EngineKind::Batch, plan.threads)?;

    let bar = progress::configurations(state.compute.len() as u64);
    let started = Instant::now();
    let steps_done = AtomicU64::new(0);
    let speed = |steps: u64| {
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
        for &point in &groups[n] {
            let identity = Identity::of(sweep, point, domain);
            let metadata =
                store::provenance(sweep, point, &identity, domain, experiment.wall_seconds);
            // Episodes and curves first: the sessions file is what the report reads, so it
            // appears last.
            if point.record_episodes {
                let batches = dataset::episodes_batches(point, &experiment, store::ROW_GROUP_ROWS);
                store::write_parquet_batches(
                    &dir.episodes_path(point),
                    dataset::episodes_schema(),
                    batches,
                    metadata.clone(),
                )?;
            }
            let curves = dataset::curves_batch(point, &experiment)?;
            store::write_parquet(&dir.curves_path(point), &[curves], metadata.clone())?;
            let sessions = dataset::sessions_batch(point, domain, &experiment)?;
            store::write_parquet(&dir.sessions_path(point), &[sessions], metadata)?;
            let done = written.fetch_add(1, Ordering::Relaxed) + 1;
            interrupt::kept(point);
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
                point.id(),
                domain.name,
                point.config.model,
                swept.concat(),
                figures.join(", "),
                experiment.wall_seconds
            );
            bar.suspend(|| eprintln!("{line}"));
            bar.inc(1);
        }
        Ok::<(), anyhow::Error>(())
    });
    bar.finish_and_clear();
    if let Err(e) = outcome {
        let kept =
            shard_points.len() - state.compute.len() + written.load(Ordering::Relaxed) as usize;
        eprintln!(
            "stopped: {kept} of {} configurations{shard_note} are complete in {} and stay valid; run the same command again to finish",
            shard_points.len(),
            plan.out.display()
        );
        return Err(e.context("running the sweep"));
    }
    let total = steps_done.load(Ordering::Relaxed);
    let wall = started.elapsed().as_secs_f64();
    eprintln!(
        "ran {} configurations in {:.1} s ({:.1} M session-steps/s); results in {}",
        state.compute.len(),
        wall,
        total as f64 / wall.max(1e-9) / 1e6,
        plan.out.display()
    );
    let missing = sweep
        .points
        .iter()
        .filter(|p| Kind::of(p).iter().any(|&k| !dir.path(k, p).is_file()))
        .count();
    if missing > 0 {
        eprintln!("{missing} configurations of the sweep are not in {} yet (other shards); the report covers those that are", plan.out.display());
    }
    Ok(())
}

/// What a sweep still has to do in its directory.
struct Survey<'p> {
    /// The points to simulate, in grid order.
    compute: Vec<&'p Point>,
    /// What was found and done about it, one line each.
    notes: Vec<String>,
}

/// Judges the files of every point of this shard by what they hold ([`store::judge`]):
/// valid files are kept, and a point is done when every file it has ([`Kind::of`]) is valid
/// (one whose experiment asks for episodes after its sessions and curves were written is
/// simulated again, to write them); a point whose files are missing but whose results lie
/// elsewhere in the directory (its configuration moved in the grid, or appears twice) gets a
/// copy with its own `config_index`; files that are bad, of another configuration or of
/// another results version, and files at places no point of the sweep writes to any more,
/// are moved to `DIR/superseded/<time>/`, never deleted. A file belongs to the shard of the index in its
/// name, so shards sharing a directory never move each other's files.
fn survey<'p>(
    dir: &ResultsDir,
    sweep: &Sweep,
    shard: Shard,
    points: &[&'p Point],
    domain_of: &dyn Fn(&Point) -> &'p Domain,
) -> Result<Survey<'p>, crate::Error> {
    let stamp = store::superseded_stamp();
    let aside_dir = dir.root.join("superseded").join(&stamp);
    let mut inventory: HashMap<PathBuf, (Kind, Result<FileInfo, String>)> = HashMap::new();
    let mut by_key: HashMap<(Kind, String), Vec<PathBuf>> = HashMap::new();
    for kind in Kind::ALL {
        for path in dir.files(kind)? {
            let info = store::inspect(&path);
            if let Ok(info) = &info {
                let key = format!(
                    "{}\n{}\n{}",
                    info.results_version().unwrap_or(0),
                    info.get("tics.config"),
                    info.get("tics.stream_key")
                );
                by_key.entry((kind, key)).or_default().push(path.clone());
            }
            inventory.insert(path, (kind, info));
        }
    }
    let mut notes = Vec::new();
    let mut compute = Vec::new();
    let mut aside: Vec<(PathBuf, String)> = Vec::new();
    let mut copies: Vec<(&Point, Kind, PathBuf)> = Vec::new();
    let mut owned: Vec<PathBuf> = Vec::new();
    for &point in points {
        let identity = Identity::of(sweep, point, domain_of(point));
        let kinds = Kind::of(point);
        let mut sources = Vec::new();
        // All its paths are the point's, even when the loop stops at the first.
        owned.extend(kinds.iter().map(|&kind| dir.path(kind, point)));
        for &kind in kinds {
            let path = dir.path(kind, point);
            let verdict = inventory
                .get(&path)
                .map(|(_, info)| store::judge(info, &identity, kind));
            match verdict {
                Some(Verdict::Valid) => {
                    sources.push(None);
                    continue;
                }
                Some(Verdict::Bad(why)) | Some(Verdict::Superseded(why)) => {
                    aside.push((
                        path,
                        format!("{} ({}): {why}", point.id(), point.experiment),
                    ));
                }
                None => {}
            }
            let elsewhere = by_key
                .get(&(kind, identity.key()))
                .into_iter()
                .flatten()
                .find(|p| {
                    inventory.get(*p).is_some_and(|(_, info)| {
                        store::judge(info, &identity, kind) == Verdict::Valid
                    })
                });
            match elsewhere {
                Some(from) => sources.push(Some(from.clone())),
                None => break,
            }
        }
        if sources.len() < kinds.len() {
            compute.push(point);
            continue;
        }
        for (&kind, source) in kinds.iter().zip(sources) {
            if let Some(from) = source {
                copies.push((point, kind, from));
            }
        }
    }
    // Every source is first hard-linked to a temporary name of this process: moving files
    // aside and writing copies below then never changes what a later copy reads (a source
    // may be the target of an earlier copy, when points moved in the grid).
    let mut failed: Vec<u32> = Vec::new();
    let mut staged = Vec::new();
    let not_reused = |point: &Point, from: &Path, e: &dyn std::fmt::Display| {
        format!(
            "{} ({}): could not reuse {} ({e}); it is simulated",
            point.id(),
            point.experiment,
            from.display()
        )
    };
    for (point, _, from) in &copies {
        let link = store::temporary_path(from);
        match std::fs::hard_link(from, &link) {
            Ok(()) => staged.push(Some(link)),
            Err(e) => {
                notes.push(not_reused(point, from, &e));
                failed.push(point.config_index);
                staged.push(None);
            }
        }
    }
    for ((point, kind, from), link) in copies.iter().zip(&staged) {
        let Some(link) = link else { continue };
        if failed.contains(&point.config_index) {
            continue;
        }
        let target = dir.path(*kind, point);
        if let Some(i) = aside.iter().position(|(p, _)| *p == target) {
            let (path, why) = aside.remove(i);
            if let Some(to) = dir.move_aside(&path, &stamp)? {
                notes.push(format!("{why}; moved to {}", to.display()));
            }
        }
        match dir.copy_as(link, *kind, sweep, point) {
            Ok(()) => notes.push(format!(
                "{} ({}): the same configuration as {}, whose {} file is reused",
                point.id(),
                point.experiment,
                from.display(),
                kind.dir()
            )),
            Err(e) => {
                notes.push(not_reused(point, from, &e));
                failed.push(point.config_index);
            }
        }
    }
    for link in staged.into_iter().flatten() {
        let _ = std::fs::remove_file(link);
    }
    failed.sort_unstable();
    failed.dedup();
    for index in failed {
        if let Some(point) = points.iter().find(|p| p.config_index == index) {
            compute.push(point);
        }
    }
    compute.sort_by_key(|p| p.config_index);
    for path in inventory.keys() {
        if owned.contains(path) || !shard.contains(index_in_name(path)) {
            continue;
        }
        aside.push((
            path.clone(),
            format!(
                "{}: no configuration of the sweep is written here any more",
                path.display()
            ),
        ));
    }
    aside.sort();
    for (path, why) in aside {
        if let Some(to) = dir.move_aside(&path, &stamp)? {
            let redo = if owned.contains(&path) {
                "; recomputed"
            } else {
                ""
            };
            notes.push(format!("{why}; moved to {}{redo}", to.display()));
        }
    }
    if aside_dir.is_dir() {
        notes.push(format!(
            "files moved aside are in {} (nothing was deleted)",
            aside_dir.display()
        ));
    }
    Ok(Survey { compute, notes })
}

/// The `config_index` in a file name `config-0007.parquet`; 0 for a name of another form, so
/// that exactly one shard (the first) looks after it.
fn index_in_name(path: &Path) -> u32 {
    path.file_stem()
        .and_then(|s| s.to_str())
        .and_then(|s| s.strip_prefix("config-"))
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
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

    use crate::shell::store;
    use crate::shell::sweep::Point;

    /// Ctrl-C presses so far; the signal handler only counts, which is all it may safely do.
    static PRESSES: AtomicU32 = AtomicU32::new(0);

    /// The complete configurations, as `experiment/config-0007`.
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

    /// Notes that `point`'s files are complete.
    pub fn kept(point: &Point) {
        KEPT.lock().unwrap_or_else(|e| e.into_inner()).push(format!(
            "{}/{}",
            point.experiment,
            point.id()
        ));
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
            eprintln!(
                "\ninterrupted: {} configurations are complete in {} and kept ({list}); the others were in flight and are dropped. Run the same command again to finish.",
                kept.len(),
                out.display()
            );
            std::process::exit(130);
        });
    }
}
