//! `tics run`: one configuration, its convergence figures and its speed.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use tics::config::{Config, Decision, DomainKind, Model};
use tics::engine::{self, EngineKind, RunOptions};
use tics::metrics::CriterionSummary;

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
    #[arg(long, value_enum, default_value_t = EngineKind::Batch)]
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
}

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let config = args.config();
    config.validate().context("checking the configuration")?;
    let domain = config.build_domain().context("building the domain")?;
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
    let summary = Report {
        criteria: experiment.summary(&domain),
        session_steps: experiment.session_steps,
        wall_seconds: wall,
        session_steps_per_second: experiment.session_steps as f64 / wall.max(1e-9),
        lane_utilisation: experiment.lane_utilisation(),
        engine: args.engine,
        threads,
    };
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print_table(&config, &domain.name, &summary);
    }
    Ok(())
}

fn figure(value: Option<f64>) -> String {
    value.map_or_else(|| "NA".to_string(), |v| format!("{v:.1}"))
}

fn count(value: Option<u64>) -> String {
    value.map_or_else(|| "NA".to_string(), |v| v.to_string())
}

fn print_table(config: &Config, domain: &str, report: &Report) {
    println!(
        "{domain} {} {}, {} sessions × {} episodes, seed {}",
        config.model, config.decision, config.sessions, config.episodes, config.seed
    );
    println!(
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
        println!(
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
    println!(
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
}
