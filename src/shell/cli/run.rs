//! `tics run`: one configuration, its convergence figures and its speed.
//!
//! A parameter given on the command line that the model ignores (SPEC §6) is warned about on
//! stderr, not refused: the run is the one the user meant, minus a setting that cannot
//! matter to it.

use std::ffi::OsStr;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::builder::{PossibleValue, TypedValueParser};
use clap::error::ErrorKind;
use clap::parser::ValueSource;
use clap::{Arg, ArgMatches, Args};
use serde::Serialize;

use crate::config::{Config, DomainKind, Parameter, Relevance, Switch, Value, PARAMETERS, TASK};
use crate::domain::Domain;
use crate::engine::snapshot::{self, SnapshotSpec, DEFAULT_SNAPSHOT_SESSIONS};
use crate::engine::{self, EngineKind, Experiment, Job, RunOptions};
use crate::measure::{
    samples, BehaviourSample, CriterionIntervals, CriterionSummary, Interval, MEASURES,
};
use crate::shell::dataset;
use crate::shell::store::{self, Identity, ResultsDir};
use crate::shell::sweep::Sweep;

use super::progress;
use super::progress::say;

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    parameters: ConfigArgs,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// The engine: `batch` (SIMD lockstep, the fast path) or `reference` (one session at a
    /// time, the readable oracle); the results are the same bits.
    #[arg(long, value_parser = super::one_of(&EngineKind::ALL, EngineKind::name), default_value = "batch")]
    engine: EngineKind,
    /// Print one JSON object on stdout instead of the table.
    #[arg(long)]
    json: bool,
    /// Add confidence intervals at this level in percent (e.g. 95): a bootstrap interval to
    /// p50, p90 and p99, and the interquartile mean of steps to convergence with its interval.
    #[arg(long, value_name = "PERCENT", value_parser = super::report::parse_ci)]
    ci: Option<f64>,
    /// Also write every episode of every session to DIR/episodes/experiment=run/
    /// config-0000.parquet, the layout and columns of a sweep's `record-episodes = true`
    /// (analysis/README.md); DIR must be new, empty or this very run's.
    #[arg(long, value_name = "DIR")]
    episodes_out: Option<PathBuf>,
    /// Snapshot the learner's tables at the ends of these episodes, counted from 1 (e.g.
    /// 1,10,100,1000), in the first --snapshot-sessions sessions, replayed through the
    /// reference engine (SPEC §5.1); written to DIR/snapshots/experiment=run/config-0000.parquet
    /// of --snapshots-out DIR.
    #[arg(
        long,
        value_name = "K,K,...",
        value_delimiter = ',',
        requires = "snapshots_out"
    )]
    snapshot_episodes: Option<Vec<u32>>,
    /// How many sessions, the first of the configuration, --snapshot-episodes snapshots
    /// [default: 4, or --sessions when fewer].
    #[arg(long, value_name = "N", requires = "snapshot_episodes")]
    snapshot_sessions: Option<u32>,
    /// Where --snapshot-episodes writes: a directory new, empty or this very run's (the same
    /// as --episodes-out's when both are given).
    #[arg(long, value_name = "DIR", requires = "snapshot_episodes")]
    snapshots_out: Option<PathBuf>,
}

/// The configuration's flags, one `--NAME VALUE` per entry of the table of parameters
/// ([`crate::config::parameters`]), with its help text and default, and `--task FILE`, the
/// `map` parameter under the name it has with domain `task` (SPEC §10).
#[derive(Clone, Debug, Default)]
pub(crate) struct ConfigArgs {
    pub(crate) config: Config,
    /// The parameters given on the command line, as opposed to defaulted, in table order.
    pub(crate) given: Vec<&'static str>,
}

impl Args for ConfigArgs {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        let map = PARAMETERS.iter().find(|p| p.name == "map");
        PARAMETERS.iter().fold(cmd, |cmd, p| cmd.arg(flag(p))).arg(
            Arg::new(TASK)
                .long(TASK)
                .value_name("FILE")
                .help("A task file (SPEC §10), with --domain task")
                .value_parser(FlagParser(map.expect("the table has `map`")))
                .conflicts_with("map"),
        )
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

impl clap::FromArgMatches for ConfigArgs {
    fn from_arg_matches(matches: &ArgMatches) -> Result<Self, clap::Error> {
        let mut args = ConfigArgs::default();
        args.update_from_arg_matches(matches)?;
        Ok(args)
    }

    /// Sets the parameters given on the command line; the others keep their values (the
    /// defaults, from [`Config::default`], not from the flags' help).
    fn update_from_arg_matches(&mut self, matches: &ArgMatches) -> Result<(), clap::Error> {
        let invalid = |e: &dyn std::fmt::Display| {
            clap::Error::raw(ErrorKind::ValueValidation, format!("{e}\n"))
        };
        for p in PARAMETERS {
            if matches.value_source(p.field) != Some(ValueSource::CommandLine) {
                continue;
            }
            if let Some(value) = matches
                .try_get_one::<Value>(p.field)
                .map_err(|e| invalid(&e))?
            {
                p.set(&mut self.config, value.clone())
                    .map_err(|e| invalid(&e))?;
                if !self.given.contains(&p.name) {
                    self.given.push(p.name);
                }
            }
        }
        if matches.value_source(TASK) == Some(ValueSource::CommandLine) {
            if let Some(Value::Text(path)) = matches
                .try_get_one::<Value>(TASK)
                .map_err(|e| invalid(&e))?
            {
                self.config.map = Some(PathBuf::from(path));
                if !self.given.contains(&TASK) {
                    self.given.push(TASK);
                }
            }
        }
        // The domain's file is `--map` with a maze and `--task` with a task file: the other
        // flag would read the file as what it is not.
        let task = self.config.domain == DomainKind::Task;
        if self.given.contains(&TASK) && !task {
            return Err(invalid(&format!(
                "--task names a task file, which goes with --domain task, not {}; a maze's map is --map",
                self.config.domain
            )));
        }
        if self.given.contains(&"map") && task {
            return Err(invalid(
                &"--domain task takes its file as --task FILE, not --map",
            ));
        }
        Ok(())
    }
}

/// The flag of parameter `p`, named and shown as a derived flag would be:
/// `--max-steps <MAX_STEPS>`.
fn flag(p: &'static Parameter) -> Arg {
    let help = match p.default_value() {
        Some(default) => format!("{} [default: {default}]", p.help()),
        None => p.help(),
    };
    Arg::new(p.field)
        .long(p.name)
        .value_name(p.field.to_uppercase())
        .help(help)
        .value_parser(FlagParser(p))
}

/// Parses a flag's value with its parameter ([`Parameter::parse`]), whose messages name the
/// parameter and what it takes, and lists the parameter's choices in the help.
#[derive(Clone)]
struct FlagParser(&'static Parameter);

impl TypedValueParser for FlagParser {
    type Value = Value;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&Arg>,
        value: &OsStr,
    ) -> Result<Value, clap::Error> {
        let p = self.0;
        (|text: &str| p.parse(text)).parse_ref(cmd, arg, value)
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        let choices = self.0.choices();
        (!choices.is_empty()).then(|| {
            Box::new(choices.into_iter().map(PossibleValue::new)) as Box<dyn Iterator<Item = _>>
        })
    }
}

/// One criterion's figures and, with `--ci`, their intervals (`intervals` in `--json`).
#[derive(Serialize)]
struct CriterionReport {
    #[serde(flatten)]
    summary: CriterionSummary,
    #[serde(skip_serializing_if = "Option::is_none")]
    intervals: Option<RunIntervals>,
}

/// The intervals `--ci` adds to a criterion; an interval's `hi` is `null` when it is open
/// above, both ends are `null` when no session converged.
#[derive(Serialize)]
struct RunIntervals {
    p50: Interval,
    p90: Interval,
    p99: Interval,
    #[serde(flatten)]
    rest: CriterionIntervals,
}

/// What `--json` prints.
#[derive(Serialize)]
struct Report {
    criteria: Vec<CriterionReport>,
    session_steps: u64,
    wall_seconds: f64,
    session_steps_per_second: f64,
    lane_utilisation: f64,
    engine: EngineKind,
    threads: usize,
    /// Sessions whose learner ended with a value that is not finite.
    diverged: u32,
    /// What the sessions did, one entry per measure ([`crate::measure::behaviour`]).
    behaviour: Vec<BehaviourReport>,
}

/// One measure of what the sessions did, over the sessions; all `null` where the domain does
/// not define it.
#[derive(Serialize)]
struct BehaviourReport {
    measure: &'static str,
    mean: Option<f64>,
    p50: Option<f64>,
    p90: Option<f64>,
    p99: Option<f64>,
}

/// The behaviour of `experiment`'s sessions.
fn behaviour(experiment: &Experiment) -> Vec<BehaviourReport> {
    let mut sample = BehaviourSample::default();
    experiment
        .sessions
        .iter()
        .for_each(|s| sample.push_session(s));
    let sample = sample.finish();
    MEASURES
        .iter()
        .enumerate()
        .map(|(m, measure)| BehaviourReport {
            measure: measure.label,
            mean: sample.mean(m),
            p50: sample.percentile(m, 50.0),
            p90: sample.percentile(m, 90.0),
            p99: sample.percentile(m, 99.0),
        })
        .collect()
}

impl Report {
    fn new(
        experiment: &Experiment,
        domain: &Domain,
        wall: f64,
        engine: EngineKind,
        threads: usize,
        ci: Option<f64>,
    ) -> Report {
        let criteria = samples(&domain.criteria, &experiment.sessions)
            .iter()
            .map(|sample| CriterionReport {
                summary: sample.summary(),
                intervals: ci.map(|ci| {
                    let rest = CriterionIntervals::new(sample, &[50.0, 90.0, 99.0], ci);
                    RunIntervals {
                        p50: rest.percentile(50.0),
                        p90: rest.percentile(90.0),
                        p99: rest.percentile(99.0),
                        rest,
                    }
                }),
            })
            .collect();
        Report {
            criteria,
            session_steps: experiment.session_steps,
            wall_seconds: wall,
            session_steps_per_second: experiment.session_steps as f64 / wall.max(1e-9),
            lane_utilisation: experiment.lane_utilisation(),
            engine,
            threads,
            diverged: experiment.diverged(),
            behaviour: behaviour(experiment),
        }
    }
}

/// Runs `args`.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let ConfigArgs { config, given } = args.parameters;
    config.validate().context("checking the configuration")?;
    let domain = crate::shell::maps::load_domain(&config).context("building the domain")?;
    for name in &given {
        if let Some(why) = config.ignored_because(name) {
            say!("warning: --{name} has no effect {why}; it is ignored");
        }
    }
    let threads = if args.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        args.threads
    };
    let snapshot = match &args.snapshot_episodes {
        Some(episodes) => {
            let spec = SnapshotSpec {
                episodes: episodes.clone(),
                sessions: args
                    .snapshot_sessions
                    .unwrap_or(DEFAULT_SNAPSHOT_SESSIONS.min(config.sessions)),
            };
            spec.check(&config).context("checking the snapshots")?;
            Some(spec)
        }
        None => None,
    };
    if let (Some(episodes), Some(snapshots)) = (&args.episodes_out, &args.snapshots_out) {
        if episodes != snapshots {
            return Err(crate::Error::param(
                "snapshots-out",
                "a run writes one results directory; give --episodes-out and --snapshots-out the same DIR",
            )
            .into());
        }
    }
    let job = Job {
        record_episodes: args.episodes_out.is_some(),
        ..Job::new(&config, &domain)
    }
    .snapshotted(snapshot.as_ref());
    super::memory::ensure_fits(&[job], args.engine, threads)?;
    // The directory is claimed once every check has passed, before anything runs, as `tics
    // sweep` claims its own; the claim is held until the episodes are written.
    let episodes_out = match args.episodes_out.as_ref().or(args.snapshots_out.as_ref()) {
        Some(out) => {
            let sweep =
                Sweep::of_run_writing(&config, args.episodes_out.is_some(), snapshot.as_ref())
                    .context("recording the configuration")?;
            let dir = ResultsDir::new(out);
            let flag = if args.episodes_out.is_some() {
                "--episodes-out"
            } else {
                "--snapshots-out"
            };
            let writer = dir
                .claim_exact(&sweep)
                .with_context(|| format!("preparing the {flag} directory"))?;
            Some((sweep, dir, writer))
        }
        None => None,
    };
    // The bar's length is a guess (sessions × episodes × the horizon); it only paces the bar.
    let estimate = u64::from(config.sessions)
        * u64::from(config.episodes)
        * u64::from(domain.horizon().max(1));
    let bar = progress::session_steps(estimate);
    let report = |steps: u64| {
        bar.inc(steps);
    };
    let options = RunOptions {
        engine: args.engine,
        threads,
        progress: Some(&report),
        cancel: None,
    };
    let started = Instant::now();
    let experiment = engine::run_job(job, &options).context("running the sessions")?;
    let wall = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    if let Some((sweep, dir, _writer)) = &episodes_out {
        let point = &sweep.points[0];
        let identity = Identity::of(sweep, point, &domain);
        let metadata = store::provenance(sweep, point, &identity, &domain, wall);
        if point.record_episodes {
            store::write_parquet_batches(
                &dir.episodes_path(point),
                dataset::episodes_schema(),
                dataset::episodes_batches(point, &experiment, store::ROW_GROUP_ROWS),
                metadata.clone(),
            )
            .context("writing the episodes")?;
        }
        if let Some(spec) = &point.snapshot {
            let snapshots = snapshot::replay(&config, &domain, spec, 0..spec.sessions);
            let grid = dataset::grid(&domain, config.map.as_deref());
            let mut metadata = metadata;
            metadata.extend(dataset::snapshot_metadata(spec, &domain, grid.as_ref()));
            store::write_parquet_batches(
                &dir.path(dataset::Kind::Snapshots, point),
                dataset::snapshots_schema(),
                dataset::snapshots_batches(point, &domain, &snapshots, store::ROW_GROUP_ROWS),
                metadata,
            )
            .context("writing the snapshots")?;
        }
    }
    let summary = Report::new(&experiment, &domain, wall, args.engine, threads, args.ci);
    let text = if args.json {
        format!("{}\n", serde_json::to_string(&summary)?)
    } else {
        // The table of what the sessions did comes with their counts (`--behaviour on`, or
        // the robot domain); `--json` always has it.
        let behaviour = config.behaviour == Switch::On || !domain.undesired.is_empty();
        table(&config, &domain.name, &summary, behaviour)
    };
    super::write_stdout(&text)
}

fn figure(value: Option<f64>) -> String {
    value.map_or_else(|| "NA".to_string(), |v| format!("{v:.1}"))
}

fn count(value: Option<u64>) -> String {
    value.map_or_else(|| "NA".to_string(), |v| v.to_string())
}

/// A figure with its interval, `503.0 [481.0, 530.0]` (`inf`: open above), or the figure
/// alone without `--ci`.
fn figure_with(value: Option<f64>, interval: Option<Interval>) -> String {
    match (value, interval) {
        (Some(_), Some(Interval { lo: Some(lo), hi })) => format!(
            "{} [{lo:.1}, {}]",
            figure(value),
            hi.map_or_else(|| "inf".to_string(), |hi| format!("{hi:.1}"))
        ),
        _ => figure(value),
    }
}

/// The human-readable report: a header, one row per criterion, a line of diverged sessions
/// when there are any, with `behaviour` the table of what the sessions did, and the speed.
fn table(config: &Config, domain: &str, report: &Report, behaviour: bool) -> String {
    let mut out = String::new();
    // The configuration the sessions ran (SPEC §6): the decision rule only where the model
    // has one, and the domain's own episodes where it fixes them (robot-sorting's
    // presentations), so that the header never shows a value that was ignored.
    let ran = config.normalized();
    let decision = if ran.uses(Relevance::Arbitration) {
        format!(" {}", ran.decision)
    } else {
        String::new()
    };
    // Writing to a String cannot fail.
    let _ = writeln!(
        out,
        "{domain} {}{decision}, {} sessions × {} episodes, seed {}",
        ran.model, ran.sessions, ran.episodes, ran.seed
    );
    let ci = report.criteria.iter().find_map(|c| c.intervals.as_ref());
    // Figures with their intervals need room for three numbers.
    let w = if ci.is_some() { 26 } else { 10 };
    let _ = write!(
        out,
        "{:<9} {:>8} {:>13} {:>w$} {:>w$} {:>w$} {:>12} {:>16} {:>11}",
        "criterion",
        "sessions",
        "not converged",
        "p50",
        "p90",
        "p99",
        "max feedback",
        "max instructions",
        "max signals"
    );
    if ci.is_some() {
        let _ = write!(out, " {:>w$}", "IQM");
    }
    out.push('\n');
    for c in &report.criteria {
        let s = &c.summary;
        let i = c.intervals.as_ref();
        let _ = write!(
            out,
            "{:<9} {:>8} {:>13} {:>w$} {:>w$} {:>w$} {:>12} {:>16} {:>11}",
            s.criterion,
            s.sessions,
            s.not_converged,
            figure_with(s.p50, i.map(|i| i.p50)),
            figure_with(s.p90, i.map(|i| i.p90)),
            figure_with(s.p99, i.map(|i| i.p99)),
            count(s.max_feedback),
            count(s.max_instructions),
            count(s.max_signals)
        );
        if let Some(i) = i {
            let _ = write!(
                out,
                " {:>w$}",
                figure_with(i.rest.iqm, Some(i.rest.iqm_interval))
            );
        }
        out.push('\n');
    }
    if let Some(i) = ci {
        let _ = writeln!(
            out,
            "[lo, hi]: {} % percentile-bootstrap intervals over sessions ({} resamples); IQM: interquartile mean of steps to convergence",
            i.rest.ci,
            crate::measure::RESAMPLES
        );
    }
    if report.diverged > 0 {
        let _ = writeln!(
            out,
            "diverged: {} of {} sessions ended with a value of the learner that is not finite",
            report.diverged, config.sessions
        );
    }
    if behaviour {
        let _ = writeln!(
            out,
            "{:<26} {:>10} {:>10} {:>10} {:>10}",
            "what the sessions did", "mean", "p50", "p90", "p99"
        );
        for b in &report.behaviour {
            let _ = writeln!(
                out,
                "{:<26} {:>10} {:>10} {:>10} {:>10}",
                b.measure,
                figure(b.mean),
                figure(b.p50),
                figure(b.p90),
                figure(b.p99)
            );
        }
    }
    let _ = writeln!(
        out,
        "{} session-steps in {:.2} s: {:.1} M session-steps/s ({} engine, {} threads, lane utilisation {:.1}%)",
        report.session_steps,
        report.wall_seconds,
        report.session_steps_per_second / 1e6,
        match report.engine {
            EngineKind::Batch => "batch",
            EngineKind::Reference => "reference",
        },
        report.threads,
        report.lane_utilisation * 100.0
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Validation keeps a learner's values finite (α, β in [0, 1]), so no run `tics run`
    /// accepts diverges; the test marks sessions of a real run as diverged to see the line the
    /// table gains.
    #[test]
    fn the_table_shows_diverged_sessions_only_when_there_are_some() {
        let config = Config {
            domain: DomainKind::Maze,
            model: "RL".parse().unwrap(),
            sessions: 20,
            episodes: 50,
            stable_episodes: 10,
            ..Config::default()
        };
        let domain = config.build_domain(None).unwrap();
        let mut experiment =
            engine::run(&config, &domain, &RunOptions::new(EngineKind::Batch)).unwrap();
        let table_of = |experiment: &Experiment| {
            let report = Report::new(experiment, &domain, 1.0, EngineKind::Batch, 1, None);
            (
                report.diverged,
                table(&config, &domain.name, &report, false),
            )
        };
        let (diverged, text) = table_of(&experiment);
        assert_eq!(diverged, 0);
        assert!(!text.contains("diverged"), "{text}");
        for session in experiment.sessions.iter_mut().step_by(7) {
            session.diverged = true;
        }
        let (diverged, text) = table_of(&experiment);
        assert_eq!(diverged, 3);
        assert!(text.contains("\ndiverged: 3 of 20 sessions"), "{text}");
    }
}
