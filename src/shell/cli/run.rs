//! `tics run`: one configuration, its convergence figures and its speed.
//!
//! A parameter given on the command line that the model ignores (SPEC §6) is warned about on
//! stderr, not refused: the run is the one the user meant, minus a setting that cannot
//! matter to it.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use crate::config::{Config, Decision, DomainKind, Model};
use crate::domain::Domain;
use crate::engine::{self, EngineKind, Experiment, RunOptions};
use crate::measure::CriterionSummary;

use super::progress;

#[derive(Debug, Args)]
pub struct RunArgs {
    #[arg(long, value_enum, default_value_t = DomainKind::Sorting)]
    domain: DomainKind,
    /// A maze map file (`#` wall, `.` free, `G` goal) replacing the shipped map.
    #[arg(long)]
    map: Option<PathBuf>,
    /// RL, FB, RL+FB, RL+PU, FB+PU, RL+FB+PU, RL+RU, FB+RU or RL+FB+RU.
    #[arg(long, default_value = "FB+PU")]
    model: Model,
    #[arg(long, value_enum, default_value_t = Decision::Arbitrate)]
    decision: Decision,
    #[arg(long, default_value_t = 1000)]
    sessions: u32,
    #[arg(long, default_value_t = 1000)]
    episodes: u32,
    #[arg(long, default_value_t = 1000)]
    max_steps: u32,
    #[arg(long, default_value_t = 1.0)]
    instruction_rate: f64,
    #[arg(long, default_value_t = 0.0)]
    instruction_error: f64,
    #[arg(long, default_value_t = 1.0)]
    feedback_rate: f64,
    #[arg(long, default_value_t = 0.0)]
    feedback_error: f64,
    #[arg(long, default_value_t = 0.9)]
    gamma: f64,
    #[arg(long, default_value_t = 0.1)]
    alpha: f64,
    #[arg(long, default_value_t = 0.1)]
    beta: f64,
    #[arg(long, default_value_t = 0.1)]
    epsilon: f64,
    #[arg(long, default_value_t = 0.001)]
    epsilon_decay: f64,
    #[arg(long, default_value_t = 100)]
    stable_episodes: u32,
    #[arg(long, default_value_t = 0)]
    seed: u64,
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
}

impl RunArgs {
    fn config(&self) -> Config {
        Config {
            domain: self.domain,
            map: self.map.clone(),
            model: self.model,
            decision: self.decision,
            sessions: self.sessions,
            episodes: self.episodes,
            max_steps: self.max_steps,
            instruction_rate: self.instruction_rate,
            instruction_error: self.instruction_error,
            feedback_rate: self.feedback_rate,
            feedback_error: self.feedback_error,
            gamma: self.gamma,
            alpha: self.alpha,
            beta: self.beta,
            epsilon: self.epsilon,
            epsilon_decay: self.epsilon_decay,
            stable_episodes: self.stable_episodes,
            seed: self.seed,
        }
    }
}

/// What `--json` prints.
#[derive(Serialize)]
struct Report {
    criteria: Vec<CriterionSummary>,
    session_steps: u64,
    wall_seconds: f64,
    session_steps_per_second: f64,
    lane_utilisation: f64,
    engine: EngineKind,
    threads: usize,
    /// Sessions whose learner ended with a value that is not finite.
    diverged: u32,
}

impl Report {
    fn new(
        experiment: &Experiment,
        domain: &Domain,
        wall: f64,
        engine: EngineKind,
        threads: usize,
    ) -> Report {
        Report {
            criteria: experiment.summary(domain),
            session_steps: experiment.session_steps,
            wall_seconds: wall,
            session_steps_per_second: experiment.session_steps as f64 / wall.max(1e-9),
            lane_utilisation: experiment.lane_utilisation(),
            engine,
            threads,
            diverged: experiment.diverged(),
        }
    }
}

/// Runs `args`; `given` holds the ids of the arguments given on the command line (clap's ids,
/// the field names), as opposed to defaulted.
pub fn run(args: RunArgs, given: &[String]) -> anyhow::Result<()> {
    let config = args.config();
    config.validate().context("checking the configuration")?;
    let domain = config.build_domain().context("building the domain")?;
    for name in config.inert_parameters() {
        if given.iter().any(|id| id.replace('_', "-") == name) {
            eprintln!(
                "warning: --{name} has no effect on model {} (SPEC §6); it is ignored",
                config.model
            );
        }
    }
    let threads = if args.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        args.threads
    };
    super::memory::ensure_fits(&[(&config, &domain)], args.engine, threads)?;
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
    };
    let started = Instant::now();
    let experiment = engine::run(&config, &domain, &options).context("running the sessions")?;
    let wall = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let summary = Report::new(&experiment, &domain, wall, args.engine, threads);
    let text = if args.json {
        format!("{}\n", serde_json::to_string(&summary)?)
    } else {
        table(&config, &domain.name, &summary)
    };
    // A report that cannot be written is a failure while running (exit status 1), not a panic.
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
        .context("writing the report to stdout")?;
    Ok(())
}

fn figure(value: Option<f64>) -> String {
    value.map_or_else(|| "NA".to_string(), |v| format!("{v:.1}"))
}

fn count(value: Option<u64>) -> String {
    value.map_or_else(|| "NA".to_string(), |v| v.to_string())
}

/// The human-readable report: a header, one row per criterion, a line of diverged sessions
/// when there are any, and the speed.
fn table(config: &Config, domain: &str, report: &Report) -> String {
    let mut out = String::new();
    // Writing to a String cannot fail.
    let _ = writeln!(
        out,
        "{domain} {} {}, {} sessions × {} episodes, seed {}",
        config.model, config.decision, config.sessions, config.episodes, config.seed
    );
    let _ = writeln!(
        out,
        "{:<9} {:>8} {:>13} {:>10} {:>10} {:>10} {:>12} {:>16} {:>11}",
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
    for c in &report.criteria {
        let _ = writeln!(
            out,
            "{:<9} {:>8} {:>13} {:>10} {:>10} {:>10} {:>12} {:>16} {:>11}",
            c.criterion,
            c.sessions,
            c.not_converged,
            figure(c.p50),
            figure(c.p90),
            figure(c.p99),
            count(c.max_feedback),
            count(c.max_instructions),
            count(c.max_signals)
        );
    }
    if report.diverged > 0 {
        let _ = writeln!(
            out,
            "diverged: {} of {} sessions ended with a value of the learner that is not finite",
            report.diverged, config.sessions
        );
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
        let domain = config.build_domain().unwrap();
        let mut experiment =
            engine::run(&config, &domain, &RunOptions::new(EngineKind::Batch)).unwrap();
        let table_of = |experiment: &Experiment| {
            let report = Report::new(experiment, &domain, 1.0, EngineKind::Batch, 1);
            (report.diverged, table(&config, &domain.name, &report))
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
