//! `tics bench`: a short throughput table for this machine — the reference engine, the batch
//! engine on one thread and on every core, on four configurations — in well under a minute.

use std::time::Instant;

use anyhow::Context;
use clap::Args;

use crate::config::{Config, DomainKind};
use crate::engine::{self, EngineKind, Job, RunOptions};

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Timed runs per cell, from 1 to 1000; the table shows their median.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=MAX_RUNS))]
    runs: u32,
    /// Sessions per run (at least 1).
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u32).range(1..))]
    sessions: u32,
    /// Episodes per session (at least 1).
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u32).range(1..))]
    episodes: u32,
}

/// The most timed runs per cell: a median of more says nothing new, and each run is seconds.
const MAX_RUNS: i64 = 1000;

const CONFIGS: [(&str, DomainKind, &str); 4] = [
    ("sorting FB+PU", DomainKind::Sorting, "FB+PU"),
    ("sorting RL", DomainKind::Sorting, "RL"),
    ("maze RL+PU", DomainKind::Maze, "RL+PU"),
    ("maze FB", DomainKind::Maze, "FB"),
];

/// Median session-steps per second of `runs` runs, and the lane utilisation.
fn measure(
    config: &Config,
    engine: EngineKind,
    threads: usize,
    runs: u32,
) -> anyhow::Result<(f64, f64)> {
    let domain = config.build_domain(None)?;
    let options = RunOptions {
        engine,
        threads,
        progress: None,
        cancel: None,
    };
    let mut rates = Vec::with_capacity(runs as usize);
    let mut utilisation = 1.0;
    for _ in 0..runs {
        let started = Instant::now();
        let experiment = engine::run(config, &domain, &options)?;
        rates.push(experiment.session_steps as f64 / started.elapsed().as_secs_f64().max(1e-9));
        utilisation = experiment.lane_utilisation();
    }
    rates.sort_by(f64::total_cmp);
    Ok((rates[rates.len() / 2], utilisation))
}

pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    // Every configuration is checked, and its memory, before the first line is printed.
    let configs = CONFIGS
        .iter()
        .map(|&(name, domain, model)| {
            let config = Config {
                domain,
                model: model.parse()?,
                sessions: args.sessions,
                episodes: args.episodes,
                stable_episodes: 100.min(args.episodes),
                ..Config::default()
            };
            config.validate().context(name)?;
            let domain = config.build_domain(None)?;
            for (engine, threads) in [(EngineKind::Reference, 1), (EngineKind::Batch, cores)] {
                super::memory::ensure_fits(&[Job::new(&config, &domain)], engine, threads)
                    .context(name)?;
            }
            Ok((name, config))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    println!(
        "median of {} runs, {} sessions × {} episodes; M session-steps/s",
        args.runs, args.sessions, args.episodes
    );
    println!(
        "{:<14} {:>10} {:>9} {:>9} {:>8} {:>8} {:>11}",
        "configuration",
        "reference",
        "batch 1t",
        format!("batch {cores}t"),
        "1t/ref",
        format!("{cores}t/1t"),
        "lanes busy"
    );
    for (name, config) in configs {
        let (reference, _) = measure(&config, EngineKind::Reference, 1, args.runs).context(name)?;
        let (one, _) = measure(&config, EngineKind::Batch, 1, args.runs).context(name)?;
        let (all, utilisation) =
            measure(&config, EngineKind::Batch, cores, args.runs).context(name)?;
        println!(
            "{:<14} {:>10.1} {:>9.1} {:>9.1} {:>7.1}× {:>7.2}× {:>10.1}%",
            name,
            reference / 1e6,
            one / 1e6,
            all / 1e6,
            one / reference,
            all / one,
            utilisation * 100.0
        );
    }
    Ok(())
}
