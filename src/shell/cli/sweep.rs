//! `tics sweep FILE`: every configuration of a sweep file into a Parquet dataset, then the
//! report. Everything is checked before the first session runs; a run that is
//! stopped resumes where it stopped when given the same command again.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use crate::config::DomainKey;
use crate::domain::Domain;
use crate::engine::{self, EngineKind, Job, RunOptions, SessionRange};
use crate::measure::paper_cell;
use crate::shell::dataset::{self, Kind};
use crate::shell::report::{Format, Options};
use crate::shell::store::{self, Claim, FileInfo, FileName, Identity, ResultsDir, Verdict};
use crate::shell::sweep::{parse_session_range, ConfigList, Point, Selection, Shard, Sweep};
use crate::shell::workload;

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
        Some(0) => {
            return Err(
                crate::Error::param("workers", "must be at least 1, e.g. --workers 8").into(),
            )
        }
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get() as u32),
    };
    let domains = domains(sweep.points.iter())?;
    let domain_of = |point: &Point| &domains[&point.config.domain_key()];
    let estimates =
        workload::pilot(sweep, &domain_of, args.threads).context("running the pilot")?;
    let dir = ResultsDir::new(out);
    let done = |point: &Point, part: Option<SessionRange>| {
        out.is_dir() && store::unit_done(&dir, sweep, point, part, domain_of(point))
    };
    let plan = workload::Plan::new(sweep, &estimates, workers, &done);
    if let Some(file) = &args.plan_out {
        plan.save(file)?;
    }
    super::write_stdout(&plan.describe())?;
    if let Some(file) = &args.plan_out {
        eprintln!(
            "plan written to {}; run worker K of {workers} with `tics sweep FILE --shard K/{workers} --plan {}`",
            file.display(),
            file.display()
        );
    }
    Ok(())
}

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
    let adopted = store::adopt(&ResultsDir::new(out), src, sweep, &domain_of)
        .with_context(|| format!("adopting {}", src.display()))?;
    for line in &adopted.notes {
        eprintln!("{line}");
    }
    eprintln!(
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
    })
}

/// Runs the sweep of `plan`, then prints its report.
pub fn execute(plan: &Plan) -> anyhow::Result<()> {
    simulate(plan)?;
    report::print(&plan.out, Format::Table, 99.0, Options::default())
}

/// One unit of work as the sweep runs it: a point, and the part of its sessions (`None`:
/// all of them, in whole files).
#[derive(Clone, Copy, Debug)]
struct Work<'p> {
    point: &'p Point,
    part: Option<SessionRange>,
}

impl Work<'_> {
    /// `config-0007` or `config-0007 sessions 0..250`, for messages.
    fn label(&self) -> String {
        match self.part {
            None => self.point.id(),
            Some(r) => format!("{} sessions {r}", self.point.id()),
        }
    }

    fn sessions(&self) -> SessionRange {
        self.part
            .unwrap_or_else(|| SessionRange::all(self.point.config.sessions))
    }
}

/// Runs the sweep of `plan` into its results directory, saying on stderr what it finds and
/// does; the report is left to the caller.
pub fn simulate(plan: &Plan) -> anyhow::Result<()> {
    let sweep = plan.sweep;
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
    let dir = ResultsDir::new(&plan.out);
    let claim = dir
        .claim(sweep, plan.force)
        .context("preparing the results directory")?;
    let stale = dir.remove_stale_temporaries();
    if plan.cancel.is_none() {
        interrupt::install(&plan.out);
    }
    let state = survey(&dir, sweep, &plan.selection, &units, &domain_of)
        .context("checking the results already in the directory")?;
    let what = if plan.selection == Selection::ALL {
        "configurations".to_string()
    } else {
        format!("units ({})", plan.selection)
    };
    match &claim {
        Claim::Fresh => eprintln!(
            "sweep `{}` (seed {}): {} {what} into {}",
            sweep.name,
            sweep.seed,
            units.len(),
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
                "sweep `{}` (seed {}): resuming in {}: {} of {} {what} already done, {} to run",
                sweep.name,
                sweep.seed,
                plan.out.display(),
                units.len() - state.compute.len(),
                units.len(),
                state.compute.len()
            );
        }
        Claim::MovedAside { moved_to } => eprintln!(
            "--force: moved the previous contents of {} to {} (delete it yourself once you no longer need it); sweep `{}` (seed {}): {} {what}",
            plan.out.display(),
            moved_to.display(),
            sweep.name,
            sweep.seed,
            units.len()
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
    let computing = |u: &Work| {
        state
            .compute
            .iter()
            .any(|c| c.point.config_index == u.point.config_index && c.part == u.part)
    };
    for unit in &units {
        if !computing(unit) {
            interrupt::kept(&unit.point.experiment, &unit.label());
        }
    }

    // Each distinct recorded configuration (and part) runs once, and is written under
    // every point that names it.
    let mut groups: Vec<Vec<Work>> = Vec::new();
    let mut group_of: HashMap<String, usize> = HashMap::new();
    for unit in &state.compute {
        let key = format!(
            "{}\n{:?}",
            Identity::of(sweep, unit.point, domain_of(unit.point)).key(),
            unit.part
        );
        let n = *group_of.entry(key).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[n].push(*unit);
    }
    if groups.len() < state.compute.len() {
        eprintln!(
            "{} units to run are {} distinct ones: each is simulated once and written under every configuration that names it",
            state.compute.len(),
            groups.len()
        );
    }
    let normalized: Vec<_> = groups
        .iter()
        .map(|g| g[0].point.config.normalized())
        .collect();
    let jobs: Vec<_> = groups
        .iter()
        .zip(&normalized)
        // A configuration records its episodes when any point that names it asks for them.
        .map(|(g, config)| Job {
            record_episodes: g.iter().any(|u| u.point.record_episodes),
            ..Job::new(config, domain_of(g[0].point)).sessions(g[0].sessions())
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
        for unit in &groups[n] {
            let point = unit.point;
            let identity = Identity::of(sweep, point, domain).part(unit.part);
            let mut metadata =
                store::provenance(sweep, point, &identity, domain, experiment.wall_seconds);
            let path = |kind| dir.part_path(kind, point, unit.part);
            // Episodes and curves first: the sessions file is what the report reads, so it
            // appears last.
            if point.record_episodes {
                let batches = dataset::episodes_batches(point, &experiment, store::ROW_GROUP_ROWS);
                store::write_parquet_batches(
                    &path(Kind::Episodes),
                    dataset::episodes_schema(),
                    batches,
                    metadata.clone(),
                )?;
            }
            let curves = dataset::curves_batch(point, &experiment)?;
            let mut curves_metadata = metadata.clone();
            if unit.part.is_some() {
                curves_metadata.push(dataset::histogram_metadata(&experiment.curves));
            }
            store::write_parquet(&path(Kind::Curves), &[curves], curves_metadata)?;
            let sessions = dataset::sessions_batch(point, domain, &experiment)?;
            store::write_parquet(
                &path(Kind::Sessions),
                &[sessions],
                std::mem::take(&mut metadata),
            )?;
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
            bar.suspend(|| eprintln!("{line}"));
            bar.inc(1);
        }
        Ok::<(), anyhow::Error>(())
    });
    bar.finish_and_clear();
    if let Err(e) = outcome {
        let kept = units.len() - state.compute.len() + written.load(Ordering::Relaxed) as usize;
        eprintln!(
            "stopped: {kept} of {} {what} are complete in {} and stay valid; run the same command again to finish",
            units.len(),
            plan.out.display()
        );
        return Err(e.context("running the sweep"));
    }
    let total = steps_done.load(Ordering::Relaxed);
    let wall = started.elapsed().as_secs_f64();
    eprintln!(
        "ran {} units in {:.1} s ({:.1} M session-steps/s); results in {}",
        state.compute.len(),
        wall,
        total as f64 / wall.max(1e-9) / 1e6,
        plan.out.display()
    );
    let missing = sweep.points.iter().filter(|p| !published(&dir, p)).count();
    if missing > 0 {
        eprintln!("{missing} configurations of the sweep are not complete in {} yet (other shards or parts); the report covers those that are", plan.out.display());
    }
    Ok(())
}

/// Whether every file of `point` is in `dir`, whole or as parts that cover its sessions
/// (by name; [`survey`] is what checks their contents).
fn published(dir: &ResultsDir, point: &Point) -> bool {
    Kind::of(point).iter().all(|&kind| {
        dir.path(kind, point).is_file() || {
            let ranges = dir
                .parts_of(kind, point)
                .unwrap_or_default()
                .into_iter()
                .map(|(r, _)| r)
                .collect::<Vec<_>>();
            store::tiles(&ranges, point.config.sessions)
        }
    })
}

/// What a sweep still has to do in its directory.
struct Survey<'p> {
    /// The units to simulate, in grid order.
    compute: Vec<Work<'p>>,
    /// What was found and done about it, one line each.
    notes: Vec<String>,
}

/// Judges the files of every unit of this process by what they hold ([`store::judge`]):
/// valid files are kept, and a unit is done when every file it has ([`Kind::of`]) is valid.
/// A part (`--session-range`) is done when its own files are, or when the configuration's
/// whole files are; a whole configuration is done when its whole files are, or when valid
/// parts cover its sessions exactly, no gap and no overlap (parts that do not are moved
/// aside when the configuration is computed whole, never merged; so are parts beside a
/// valid whole file, which would count sessions twice). One whose experiment asks for
/// episodes after its sessions and curves were written is simulated again, to write them;
/// a point whose whole files are missing but whose results lie elsewhere in the directory
/// (its configuration moved in the grid, or appears twice) gets a copy with its own
/// `config_index`; files that are bad, of another configuration or of another results
/// version, and files at places no point of the sweep writes to any more, are moved to
/// `DIR/superseded/<time>/`, never deleted. A file belongs to the process whose selection
/// holds the index in its name ([`Selection::covers`]), so processes sharing a directory
/// never move each other's files.
fn survey<'p>(
    dir: &ResultsDir,
    sweep: &Sweep,
    selection: &Selection,
    units: &[Work<'p>],
    domain_of: &dyn Fn(&Point) -> &'p Domain,
) -> Result<Survey<'p>, crate::Error> {
    let stamp = store::superseded_stamp();
    let aside_dir = dir.root.join("superseded").join(&stamp);
    let mut inventory: HashMap<PathBuf, (Kind, Result<FileInfo, String>)> = HashMap::new();
    let mut by_key: HashMap<(Kind, String), Vec<PathBuf>> = HashMap::new();
    for kind in Kind::ALL {
        for path in dir.files(kind)? {
            let info = store::inspect(&path);
            let whole = FileName::of(&path).is_some_and(|n| n.part.is_none());
            if let (Ok(info), true) = (&info, whole) {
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
    let mut owned: HashSet<PathBuf> = HashSet::new();
    for &unit in units {
        let point = unit.point;
        let identity = Identity::of(sweep, point, domain_of(point));
        let kinds = Kind::of(point);
        let verdict = |path: &Path, part: Option<SessionRange>, kind: Kind| {
            inventory
                .get(path)
                .map(|(_, info)| store::judge(info, &identity.part(part), kind))
        };
        // Every file named for the point, of a kind it writes, is the point's: this unit's,
        // or another part. Files of kinds it no longer writes (episodes, once an experiment
        // stops recording them) are at places no point writes to, and go aside below.
        let mut parts: Vec<(Kind, SessionRange, PathBuf)> = Vec::new();
        for &kind in kinds {
            owned.insert(dir.path(kind, point));
            for (range, path) in dir.parts_of(kind, point)? {
                owned.insert(path.clone());
                parts.push((kind, range, path));
            }
        }
        let whole_valid = kinds
            .iter()
            .all(|&k| verdict(&dir.path(k, point), None, k) == Some(Verdict::Valid));
        let why = |what: &str| format!("{} ({}): {what}", unit.label(), point.experiment);
        // Bad whole files beside parts would refuse the report; they are never merged.
        let bad_whole = |aside: &mut Vec<(PathBuf, String)>| {
            for &kind in kinds {
                let path = dir.path(kind, point);
                if let Some(Verdict::Bad(w)) | Some(Verdict::Superseded(w)) =
                    verdict(&path, None, kind)
                {
                    aside.push((path, why(&w)));
                }
            }
        };
        if let Some(range) = unit.part {
            bad_whole(&mut aside);
            if whole_valid {
                notes.push(why(
                    "its configuration's whole files are valid here, so it is done",
                ));
                continue;
            }
            let mut valid = 0;
            for &kind in kinds {
                let path = dir.part_path(kind, point, Some(range));
                match verdict(&path, Some(range), kind) {
                    Some(Verdict::Valid) => valid += 1,
                    Some(Verdict::Bad(w)) | Some(Verdict::Superseded(w)) => {
                        aside.push((path, why(&w)))
                    }
                    None => {}
                }
            }
            if valid < kinds.len() {
                compute.push(unit);
            }
            continue;
        }
        // A whole configuration: its valid parts, by kind.
        let mut valid_parts: HashMap<Kind, Vec<SessionRange>> = HashMap::new();
        let mut part_files = Vec::new();
        for (kind, range, path) in &parts {
            match verdict(path, Some(*range), *kind) {
                Some(Verdict::Valid) => {
                    valid_parts.entry(*kind).or_default().push(*range);
                    part_files.push(path.clone());
                }
                Some(Verdict::Bad(w)) | Some(Verdict::Superseded(w)) => {
                    aside.push((path.clone(), why(&w)))
                }
                None => {}
            }
        }
        let sessions_ranges = valid_parts
            .get(&Kind::Sessions)
            .cloned()
            .unwrap_or_default();
        let by_parts = store::tiles(&sessions_ranges, point.config.sessions)
            && kinds.iter().all(|k| {
                let mut mine = valid_parts.get(k).cloned().unwrap_or_default();
                let mut theirs = sessions_ranges.clone();
                mine.sort_unstable();
                theirs.sort_unstable();
                mine == theirs
            });
        if by_parts && !whole_valid {
            bad_whole(&mut aside);
            continue;
        }
        let set_aside = |aside: &mut Vec<(PathBuf, String)>, what: &str| {
            for path in &part_files {
                aside.push((path.clone(), why(what)));
            }
        };
        if whole_valid {
            set_aside(
                &mut aside,
                "a part beside the configuration's valid whole files, which hold its sessions already",
            );
            continue;
        }
        if !part_files.is_empty() {
            set_aside(
                &mut aside,
                "a part of parts that do not cover the sessions exactly (a gap, or an overlap), so the configuration is computed whole",
            );
        }
        let mut sources = Vec::new();
        for &kind in kinds {
            let path = dir.path(kind, point);
            match verdict(&path, None, kind) {
                Some(Verdict::Valid) => {
                    sources.push(None);
                    continue;
                }
                Some(Verdict::Bad(w)) | Some(Verdict::Superseded(w)) => {
                    aside.push((path, why(&w)));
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
            compute.push(unit);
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
        if let Some(unit) = units
            .iter()
            .find(|u| u.point.config_index == index && u.part.is_none())
        {
            compute.push(*unit);
        }
    }
    compute.sort_by_key(|u| (u.point.config_index, u.part));
    for path in inventory.keys() {
        if owned.contains(path) || !selection.covers(index_in_name(path)) {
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
    aside.dedup_by(|a, b| a.0 == b.0);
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

/// The `config_index` in a file name `config-0007.parquet` (or a part's); 0 for a name of
/// another form, so that exactly one shard (the first) looks after it.
fn index_in_name(path: &Path) -> u32 {
    FileName::of(path).map_or(0, |n| n.config_index)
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
            eprintln!(
                "\ninterrupted: {} configurations are complete in {} and kept ({list}); the others were in flight and are dropped. Run the same command again to finish.",
                kept.len(),
                out.display()
            );
            std::process::exit(130);
        });
    }
}
