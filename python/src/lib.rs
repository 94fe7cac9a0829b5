//! `tics._tics`, the compiled half of the Python module `tics` (the experiments are
//! SPEC §1–§7's): `tics run`, `tics sweep` and `tics report` as Python functions. Each calls
//! the library functions the command line calls (`src/shell/cli`), so it checks the same
//! things with the same messages; the Python half (`python/tics/__init__.py`) gives them
//! their signatures, derived from the core's table of parameters, and their docstrings.
//!
//! * Tables cross over as Parquet files in memory (`bytes`), written by the writer that
//!   writes the results files ([`tics::shell::table`]), so that they have the dataset's
//!   column types; the Python half reads them with `pyarrow.parquet`. The crate needs no
//!   Arrow library for it, and the tables are small beside the simulation that makes them.
//! * A simulation runs on a thread of its own with the GIL released, its sessions on the
//!   crate's workers. The calling thread wakes every [`TICK`] to let Python run its signal
//!   handlers — Ctrl-C raises `KeyboardInterrupt`, which sets the run's cancel flag
//!   ([`RunOptions::cancel`]) — and to report progress to a Python callback.
//! * Errors the user must fix (what the CLI exits 2 for) become `ValueError`, failures
//!   while running `OSError` or `RuntimeError`, each with the CLI's message.

use std::any::Any;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use clap::ValueEnum;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

use tics::config::{Config, Value, ValueKind, PARAMETERS};
use tics::domain::Domain;
use tics::engine::snapshot::{self, SnapshotSpec, DEFAULT_SNAPSHOT_SESSIONS};
use tics::engine::{self, EngineKind, Experiment, RunOptions};
use tics::measure::{samples, CriterionIntervals, CriterionSummary, Interval};
use tics::shell::report::{self, Format, Options};
use tics::shell::sweep::{Point, Selection, Shard, Sweep};
use tics::shell::table::{self, Column, DataType, Field, KeyValue, Schema, Table};
use tics::shell::{cli, dataset, maps, store};

/// How often the calling thread looks for Ctrl-C and reports progress while a simulation
/// runs: well under the second a user waits.
const TICK: Duration = Duration::from_millis(50);

/// The percentiles `tics run` reports.
const PERCENTILES: [f64; 3] = [50.0, 90.0, 99.0];

/// The Python exception for a library error: `ValueError` for input to fix, `OSError` for a
/// file that could not be written, `RuntimeError` otherwise.
fn py_error(e: &tics::Error) -> PyErr {
    exception(Some(e), e.to_string())
}

/// The Python exception for a failure of a CLI function, with the message the CLI prints
/// after `error: `; its kind is that of the first library error in the chain, as the CLI's
/// exit status is.
fn py_anyhow(e: &anyhow::Error) -> PyErr {
    let cause = e.chain().find_map(|c| c.downcast_ref::<tics::Error>());
    exception(cause, format!("{e:#}"))
}

fn exception(cause: Option<&tics::Error>, message: String) -> PyErr {
    match cause {
        Some(e) if e.is_input() => PyValueError::new_err(message),
        Some(tics::Error::Io { .. }) => PyOSError::new_err(message),
        _ => PyRuntimeError::new_err(message),
    }
}

/// `value` as text, as it would be typed after a flag: Python's `str()`, whose floats are the
/// shortest text that reads back to the same bits, as Rust's are.
fn text_of(value: &Bound<'_, PyAny>) -> PyResult<String> {
    value.str()?.extract()
}

/// `table` as the bytes of a Parquet file, for the Python half to read; `what` names it in
/// an error.
fn parquet_bytes(
    table: Result<Table, tics::Error>,
    metadata: Vec<KeyValue>,
    what: &str,
) -> Result<Vec<u8>, tics::Error> {
    table::to_bytes(&table?, metadata).map_err(|e| tics::Error::Dataset {
        path: PathBuf::new(),
        message: format!("cannot build the {what} table: {e}"),
    })
}

/// A worker's panic, in words.
fn panic_message(panic: &(dyn Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".to_string())
}

/// Progress for a Python callback: it is called as `callback(done, total)` with the
/// session-steps so far and the run's estimate.
struct Progress<'a> {
    callback: Py<PyAny>,
    done: &'a AtomicU64,
    total: u64,
}

/// What the calling thread does for Python at each [`TICK`] while a simulation runs: report
/// its progress to a callback.
trait Tick {
    fn tick(&self, py: Python<'_>) -> PyResult<()>;
}

impl Tick for Progress<'_> {
    fn tick(&self, py: Python<'_>) -> PyResult<()> {
        self.callback
            .call1(py, (self.done.load(Ordering::Relaxed), self.total))
            .map(drop)
    }
}

impl<T: Tick> Tick for &T {
    fn tick(&self, py: Python<'_>) -> PyResult<()> {
        (*self).tick(py)
    }
}

/// Runs `work` on a thread of its own with the GIL released, waking every [`TICK`] to run
/// Python's signal handlers and the progress callback. An exception from either (Ctrl-C's
/// `KeyboardInterrupt`) sets `cancel`, waits for `work` to stop, and is raised.
fn supervise<T: Send, P: Tick + Sync>(
    py: Python<'_>,
    cancel: &AtomicBool,
    progress: Option<P>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let (joined, interrupted) = py.detach(|| {
        std::thread::scope(|scope| {
            let caller = std::thread::current();
            let worker = scope.spawn(move || {
                let result = work();
                caller.unpark();
                result
            });
            let mut interrupted: Option<PyErr> = None;
            while !worker.is_finished() {
                std::thread::park_timeout(TICK);
                if interrupted.is_some() || worker.is_finished() {
                    continue;
                }
                Python::attach(|py| {
                    let outcome = py.check_signals().and_then(|()| match &progress {
                        Some(p) => p.tick(py),
                        None => Ok(()),
                    });
                    if let Err(e) = outcome {
                        cancel.store(true, Ordering::Relaxed);
                        interrupted = Some(e);
                    }
                });
            }
            (worker.join(), interrupted)
        })
    });
    if let Some(e) = interrupted {
        return Err(e);
    }
    let result = joined.map_err(|panic| {
        PyRuntimeError::new_err(format!(
            "the simulation stopped on an internal error ({}); please report it",
            panic_message(panic.as_ref())
        ))
    })?;
    // Once more at the end, so that a bar shows the final count even for a run shorter than
    // a tick.
    if let Some(p) = &progress {
        p.tick(py)?;
    }
    Ok(result)
}

/// The configuration of `parameters` (keyword → value, keywords being the table's field
/// names), each value read as its flag's text would be, and the parameters given, by their
/// `tics run` names in table order. `None` leaves an optional parameter (`map`) unset.
fn config_of(parameters: &Bound<'_, PyDict>) -> PyResult<(Config, Vec<&'static str>)> {
    let mut config = Config::default();
    let mut given = Vec::new();
    for (key, value) in parameters.iter() {
        let key: String = key.extract()?;
        let p = PARAMETERS.iter().find(|p| p.field == key).ok_or_else(|| {
            PyTypeError::new_err(format!("run() got an unexpected keyword argument '{key}'"))
        })?;
        if value.is_none() && p.optional {
            continue;
        }
        let parsed = p.parse(&text_of(&value)?).map_err(|e| py_error(&e))?;
        p.set(&mut config, parsed).map_err(|e| py_error(&e))?;
        given.push(p.name);
    }
    given.sort_by_key(|name| PARAMETERS.iter().position(|p| p.name == *name));
    Ok((config, given))
}

fn engine_of(value: &Bound<'_, PyAny>) -> PyResult<EngineKind> {
    let text = text_of(value)?;
    EngineKind::ALL
        .into_iter()
        .find(|e| e.name() == text)
        .ok_or_else(|| {
            let names: Vec<&str> = EngineKind::ALL.iter().map(|e| e.name()).collect();
            PyValueError::new_err(format!(
                "invalid value '{text}' for engine [possible values: {}]",
                names.join(", ")
            ))
        })
}

fn threads_of(value: &Bound<'_, PyAny>) -> PyResult<usize> {
    let text = text_of(value)?;
    text.parse().map_err(|_| {
        PyValueError::new_err(format!(
            "invalid value '{text}' for threads: give a whole number of worker threads, 0 for one per core"
        ))
    })
}

/// `--ci`'s level, checked by the CLI's parser; `None` for no intervals.
fn ci_of(value: Option<&Bound<'_, PyAny>>) -> PyResult<Option<f64>> {
    value
        .filter(|v| !v.is_none())
        .map(|v| cli::parse_ci(&text_of(v)?).map_err(PyValueError::new_err))
        .transpose()
}

/// The lower and upper end of `interval`; an upper end open above is +∞.
fn ends(interval: Interval) -> (Option<f64>, Option<f64>) {
    match interval {
        Interval { lo: Some(lo), hi } => (Some(lo), Some(hi.unwrap_or(f64::INFINITY))),
        Interval { lo: None, .. } => (None, None),
    }
}

/// One figure of a criterion's summary.
type Figure<T> = fn(&CriterionSummary) -> Option<T>;

/// The two ends of one of a criterion's intervals.
type Ends<'a> = dyn Fn(&CriterionIntervals) -> (Option<f64>, Option<f64>) + 'a;

/// The `tics run` table, a row per criterion: the figures `--json` prints and, with a
/// confidence `ci`, each percentile's interval (`p50_lo`, `p50_hi`, …), the IQM of steps to
/// convergence with its interval, and Wilson's interval of the share not converged.
fn summary_batch(
    experiment: &Experiment,
    domain: &Domain,
    ci: Option<f64>,
) -> Result<Table, tics::Error> {
    let samples = samples(&domain.criteria, &experiment.sessions);
    let summaries: Vec<CriterionSummary> = samples.iter().map(|s| s.summary()).collect();
    let mut fields = vec![
        Field::new("criterion", DataType::Utf8, false),
        Field::new("sessions", DataType::UInt32, false),
        Field::new("not_converged", DataType::UInt32, false),
    ];
    let mut columns = vec![
        Column::from_values(summaries.iter().map(|s| s.criterion.as_str())),
        Column::from_values(summaries.iter().map(|s| s.sessions)),
        Column::from_values(summaries.iter().map(|s| s.not_converged)),
    ];
    let mut floats = |name: &str, values: Vec<Option<f64>>| {
        fields.push(Field::new(name, DataType::Float64, true));
        columns.push(Column::from_options(values));
    };
    let percentiles: [fn(&CriterionSummary) -> Option<f64>; 3] = [|s| s.p50, |s| s.p90, |s| s.p99];
    for (q, figure) in PERCENTILES.iter().zip(percentiles) {
        floats(&format!("p{q}"), summaries.iter().map(figure).collect());
    }
    let counts: [(&str, Figure<u64>); 3] = [
        ("max_feedback", |s| s.max_feedback),
        ("max_instructions", |s| s.max_instructions),
        ("max_signals", |s| s.max_signals),
    ];
    for (name, count) in counts {
        fields.push(Field::new(name, DataType::UInt64, true));
        columns.push(Column::from_options(summaries.iter().map(count)));
    }
    if let Some(ci) = ci {
        let intervals: Vec<CriterionIntervals> = samples
            .iter()
            .map(|s| CriterionIntervals::new(s, &PERCENTILES, ci))
            .collect();
        let mut floats = |name: &str, values: Vec<Option<f64>>| {
            fields.push(Field::new(name, DataType::Float64, true));
            columns.push(Column::from_options(values));
        };
        let pair = |name: &str, of: &Ends| {
            let (lo, hi): (Vec<_>, Vec<_>) = intervals.iter().map(of).unzip();
            [(format!("{name}_lo"), lo), (format!("{name}_hi"), hi)]
        };
        for q in PERCENTILES {
            for (name, values) in pair(&format!("p{q}"), &|i| ends(i.percentile(q))) {
                floats(&name, values);
            }
        }
        floats("iqm", intervals.iter().map(|i| i.iqm).collect());
        for (name, values) in pair("iqm", &|i| ends(i.iqm_interval)) {
            floats(&name, values);
        }
        let share = |i: &CriterionIntervals| {
            i.not_converged_share
                .map_or((None, None), |(lo, hi)| (Some(lo), Some(hi)))
        };
        for (name, values) in pair("not_converged", &share) {
            floats(&name, values);
        }
    }
    Table::new(Arc::new(Schema::new(fields)), columns).map_err(|e| tics::Error::Dataset {
        path: PathBuf::new(),
        message: format!("cannot build the summary table: {e}"),
    })
}

/// What a run hands back: its three tables as Parquet files, built off the GIL.
struct Tables {
    experiment: Experiment,
    episodes: Option<Vec<u8>>,
    snapshots: Option<Vec<u8>>,
    sessions: Vec<u8>,
    curves: Vec<u8>,
    summary: Vec<u8>,
}

/// `tics run`: one configuration. `parameters` maps the table's field names to values (read
/// as their flags' texts); the others keep their defaults. Returns a dict of the three tables
/// (as Parquet files, `bytes`), the figures `tics run --json` prints beside its criteria, and the
/// warnings for parameters the model ignores.
///
/// `record_episodes` adds the episodes table (a row per session and episode, the columns of
/// a sweep's `episodes` dataset); `snapshot_episodes` (1-based episode numbers) with
/// `snapshot_sessions` the snapshots table (SPEC §5.1), whose schema metadata holds the
/// action names, the grid and what the snapshots were made with, as a snapshots file's
/// footer does.
#[pyfunction]
#[pyo3(signature = (parameters, engine, threads, ci, progress, record_episodes = false, snapshot_episodes = None, snapshot_sessions = None))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    parameters: &Bound<'py, PyDict>,
    engine: &Bound<'py, PyAny>,
    threads: &Bound<'py, PyAny>,
    ci: Option<&Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
    record_episodes: bool,
    snapshot_episodes: Option<Vec<u32>>,
    snapshot_sessions: Option<u32>,
) -> PyResult<Bound<'py, PyDict>> {
    let (config, given) = config_of(parameters)?;
    let engine = engine_of(engine)?;
    let threads = threads_of(threads)?;
    let ci = ci_of(ci)?;
    config.validate().map_err(|e| py_error(&e))?;
    let snapshot = match (snapshot_episodes, snapshot_sessions) {
        (Some(episodes), sessions) => {
            let spec = SnapshotSpec {
                episodes,
                sessions: sessions.unwrap_or(DEFAULT_SNAPSHOT_SESSIONS.min(config.sessions)),
            };
            spec.check(&config).map_err(|e| py_error(&e))?;
            Some(spec)
        }
        (None, Some(_)) => {
            return Err(PyValueError::new_err(
                "snapshot_sessions says how many sessions to snapshot, but no snapshot_episodes says at which episodes; give e.g. snapshot_episodes=[1, 10, 100]",
            ))
        }
        (None, None) => None,
    };
    let domain = maps::load_domain(&config).map_err(|e| py_error(&e))?;
    let warnings: Vec<String> = PARAMETERS
        .iter()
        .filter(|p| given.contains(&p.name))
        .filter_map(|p| {
            let why = config.ignored_because(p.name)?;
            Some(format!("{} has no effect {why}; it is ignored", p.field))
        })
        .collect();
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let job = engine::Job {
        record_episodes,
        ..engine::Job::new(&config, &domain)
    }
    .snapshotted(snapshot.as_ref());
    cli::ensure_fits(&[job], engine, threads).map_err(|e| py_anyhow(&e))?;
    // As `tics run`'s bar: a guess that only paces the bar.
    let total = u64::from(config.sessions)
        * u64::from(config.episodes)
        * u64::from(domain.horizon().max(1));
    let done = AtomicU64::new(0);
    let count = |steps: u64| {
        done.fetch_add(steps, Ordering::Relaxed);
    };
    let cancel = AtomicBool::new(false);
    let options = RunOptions {
        engine,
        threads,
        progress: Some(&count),
        cancel: Some(&cancel),
    };
    let point = Point {
        config_index: 0,
        experiment: "run".to_string(),
        config: config.clone(),
        swept: Vec::new(),
        map: config.map.as_ref().map(|path| path.display().to_string()),
        record_episodes,
        snapshot: snapshot.clone(),
    };
    let started = Instant::now();
    let progress = progress.map(|callback| Progress {
        callback,
        done: &done,
        total,
    });
    let tables = supervise(py, &cancel, progress, || {
        let experiment = engine::run_job(job, &options)?;
        let wall = started.elapsed().as_secs_f64();
        let episodes = if record_episodes {
            let batches = dataset::episodes_batches(&point, &experiment, usize::MAX)
                .collect::<Result<Vec<_>, _>>()?;
            let table = Table::concat(dataset::episodes_schema(), &batches).map_err(|e| {
                tics::Error::Dataset {
                    path: PathBuf::new(),
                    message: format!("cannot build the episodes table: {e}"),
                }
            });
            Some(parquet_bytes(table, Vec::new(), "episodes")?)
        } else {
            None
        };
        let snapshots = match &snapshot {
            Some(spec) => {
                let replayed = snapshot::replay(&config, &domain, spec, 0..spec.sessions);
                let (table, metadata) = dataset::snapshots_table(&point, &domain, spec, &replayed)?;
                Some(parquet_bytes(Ok(table), metadata, "snapshots")?)
            }
            None => None,
        };
        let tables = Tables {
            episodes,
            snapshots,
            sessions: parquet_bytes(
                dataset::sessions_batch(&point, &domain, &experiment),
                Vec::new(),
                "sessions",
            )?,
            curves: parquet_bytes(
                dataset::curves_batch(&point, &experiment),
                Vec::new(),
                "curves",
            )?,
            summary: parquet_bytes(
                summary_batch(&experiment, &domain, ci),
                Vec::new(),
                "summary",
            )?,
            experiment,
        };
        Ok::<_, tics::Error>((tables, wall))
    })?;
    let (tables, wall) = tables.map_err(|e| py_error(&e))?;
    let out = PyDict::new(py);
    out.set_item("sessions", PyBytes::new(py, &tables.sessions))?;
    out.set_item("curves", PyBytes::new(py, &tables.curves))?;
    out.set_item("summary", PyBytes::new(py, &tables.summary))?;
    if let Some(bytes) = &tables.episodes {
        out.set_item("episodes", PyBytes::new(py, bytes))?;
    }
    if let Some(bytes) = &tables.snapshots {
        out.set_item("snapshots", PyBytes::new(py, bytes))?;
    }
    let experiment = &tables.experiment;
    out.set_item("session_steps", experiment.session_steps)?;
    out.set_item("wall_seconds", wall)?;
    out.set_item(
        "session_steps_per_second",
        experiment.session_steps as f64 / wall.max(1e-9),
    )?;
    out.set_item("lane_utilisation", experiment.lane_utilisation())?;
    out.set_item("engine", engine.name())?;
    out.set_item("threads", threads)?;
    out.set_item("diverged", experiment.diverged())?;
    out.set_item("ci", ci)?;
    out.set_item("domain", &domain.name)?;
    out.set_item("warnings", warnings)?;
    Ok(out)
}

/// What a sweep tells the Python caller ([`cli::SweepWatch`]): gathered on the sweep's
/// threads, handed to the callback at each tick by the thread that holds the GIL, as
/// `callback(done, total, session_steps, lines)` — units written of those to run (`total` 0
/// until known), session-steps simulated, and the lines `tics sweep` prints since the last
/// call.
struct SweepProgress {
    callback: Py<PyAny>,
    lines: Mutex<Vec<String>>,
    done: AtomicU64,
    total: AtomicU64,
    steps: AtomicU64,
}

impl cli::SweepWatch for SweepProgress {
    fn line(&self, line: String) {
        self.lines
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(line);
    }

    fn units(&self, done: u64, total: u64) {
        self.total.store(total, Ordering::Relaxed);
        // Units are written on several workers: a count told late must not go back.
        self.done.fetch_max(done, Ordering::Relaxed);
    }

    fn session_steps(&self, steps: u64) {
        self.steps.fetch_add(steps, Ordering::Relaxed);
    }
}

impl Tick for SweepProgress {
    fn tick(&self, py: Python<'_>) -> PyResult<()> {
        let lines = std::mem::take(&mut *self.lines.lock().unwrap_or_else(|e| e.into_inner()));
        let args = (
            self.done.load(Ordering::Relaxed),
            self.total.load(Ordering::Relaxed),
            self.steps.load(Ordering::Relaxed),
            lines,
        );
        self.callback.call1(py, args).map(drop)
    }
}

/// `tics sweep FILE --no-report`: runs the sweep into `out` (default `results/<name>`),
/// resuming what is there, telling `progress` ([`SweepProgress`]) what `tics sweep` prints.
/// Returns the results directory. Ctrl-C stops it as in the CLI: complete configurations
/// stay, the others are dropped.
#[pyfunction]
#[pyo3(signature = (path, out, shard, threads, force, progress))]
fn sweep(
    py: Python<'_>,
    path: PathBuf,
    out: Option<PathBuf>,
    shard: Option<&Bound<'_, PyAny>>,
    threads: &Bound<'_, PyAny>,
    force: bool,
    progress: Py<PyAny>,
) -> PyResult<PathBuf> {
    let sweep = Sweep::load(&path).map_err(|e| py_error(&e))?;
    let shard = match shard.filter(|s| !s.is_none()) {
        Some(s) => text_of(s)?.parse::<Shard>().map_err(|e| py_error(&e))?,
        None => Shard::ALL,
    };
    let threads = threads_of(threads)?;
    let out = out.unwrap_or_else(|| Path::new("results").join(&sweep.name));
    let cancel = AtomicBool::new(false);
    let progress = SweepProgress {
        callback: progress,
        lines: Mutex::new(Vec::new()),
        done: AtomicU64::new(0),
        total: AtomicU64::new(0),
        steps: AtomicU64::new(0),
    };
    let plan = cli::SweepPlan {
        sweep: &sweep,
        out,
        threads,
        selection: Selection::Shard(shard),
        force,
        cancel: Some(&cancel),
        watch: Some(&progress),
    };
    let outcome = supervise(py, &cancel, Some(&progress), || cli::simulate_sweep(&plan));
    if outcome.is_err() {
        // A stopped sweep's last lines say what was kept; the exception raised is the
        // interruption's, not a second one from this call.
        let _ = progress.tick(py);
    }
    outcome?.map_err(|e| py_anyhow(&e))?;
    Ok(plan.out)
}

/// `tics report DIR`: the report's text in `format` (`table`, `markdown`, `csv`) and its
/// warnings, with the CLI's checks of the percentile and the confidence.
#[pyfunction]
#[pyo3(name = "report", signature = (dir, format, percentile, skip_bad, allow_mixed, ci, behaviour))]
#[allow(clippy::too_many_arguments)]
fn render_report(
    py: Python<'_>,
    dir: PathBuf,
    format: &Bound<'_, PyAny>,
    percentile: &Bound<'_, PyAny>,
    skip_bad: bool,
    allow_mixed: bool,
    ci: Option<&Bound<'_, PyAny>>,
    behaviour: bool,
) -> PyResult<(String, Vec<String>)> {
    let text = text_of(format)?;
    let format = Format::from_str(&text, false).map_err(|_| {
        let names: Vec<String> = Format::value_variants()
            .iter()
            .filter_map(|f| f.to_possible_value().map(|v| v.get_name().to_string()))
            .collect();
        PyValueError::new_err(format!(
            "invalid value '{text}' for format [possible values: {}]",
            names.join(", ")
        ))
    })?;
    let q = cli::parse_percentile(&text_of(percentile)?).map_err(PyValueError::new_err)?;
    let options = Options {
        skip_bad,
        allow_mixed,
        ci: ci_of(ci)?,
        behaviour,
    };
    let rendered = py
        .detach(|| report::render(&dir, format, q, options))
        .map_err(|e| py_error(&e))?;
    Ok((rendered.text, rendered.warnings))
}

/// Checks the results directory `dir` as `tics report` does before reading it (every
/// sessions file against the directory's sweep); returns the warnings.
#[pyfunction]
#[pyo3(signature = (dir, allow_mixed))]
fn check(py: Python<'_>, dir: PathBuf, allow_mixed: bool) -> PyResult<Vec<String>> {
    let options = Options {
        skip_bad: false,
        allow_mixed,
        ..Options::default()
    };
    let (_, warnings) = py
        .detach(|| report::read_sessions(&dir, options))
        .map_err(|e| py_error(&e))?;
    Ok(warnings)
}

/// Writes every configuration's learning curves in `dir` to the Parquet file `out`, as
/// `tics report DIR --curves OUT` does (a configuration split into parts merged); returns
/// the warnings.
#[pyfunction]
#[pyo3(signature = (dir, out))]
fn write_curves(py: Python<'_>, dir: PathBuf, out: PathBuf) -> PyResult<Vec<String>> {
    py.detach(|| {
        let (batches, warnings) = tics::shell::curves::merged(&dir)?;
        tics::shell::curves::write(&out, &batches)?;
        Ok(warnings)
    })
    .map_err(|e: tics::Error| py_error(&e))
}

/// A parameter's value as a Python value.
fn py_value<'py>(py: Python<'py>, value: Option<Value>) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        None => py.None().into_bound(py),
        Some(Value::Text(v)) => v.into_pyobject(py)?.into_any(),
        Some(Value::Float(v)) => v.into_pyobject(py)?.into_any(),
        Some(Value::Int(v)) => v.into_pyobject(py)?.into_any(),
        Some(Value::Seed(v)) => v.into_pyobject(py)?.into_any(),
    })
}

/// The table of parameters, from which the Python half builds `run`'s signature and
/// docstring: per parameter its keyword (the field), its `tics run` name, its kind, default,
/// help text and choices.
#[pyfunction]
fn parameters(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let list = PyList::empty(py);
    for p in PARAMETERS {
        let entry = PyDict::new(py);
        entry.set_item("keyword", p.field)?;
        entry.set_item("name", p.name)?;
        entry.set_item(
            "kind",
            match p.kind {
                ValueKind::Text => "str",
                ValueKind::Float => "float",
                ValueKind::Int | ValueKind::Seed => "int",
            },
        )?;
        entry.set_item("optional", p.optional)?;
        entry.set_item("default", py_value(py, p.default_value())?)?;
        entry.set_item("help", p.help())?;
        entry.set_item("choices", p.choices())?;
        list.append(entry)?;
    }
    Ok(list)
}

#[pymodule]
fn _tics(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(render_report, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(write_curves, m)?)?;
    m.add_function(wrap_pyfunction!(parameters, m)?)?;
    m.add("__version__", store::VERSION)?;
    Ok(())
}
