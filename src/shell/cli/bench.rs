//! `tics bench`: a short throughput table for this machine — the reference engine, the batch
//! engine on one thread and on every core, on four configurations — in well under a minute,
//! beside the machine it ran on and the instructions per session-step this code was counted
//! at (`benches/instructions.baseline`). Counts compare across machines (they depend only on
//! the build); the wall rates compare only with each other, from one run on one machine.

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

/// The budget's instructions per session-step of `benches/instructions.sh --check` (release
/// build, batch engine), as committed with this code.
const BASELINE: &str = include_str!("../../../benches/instructions.baseline");

/// The baseline's figure for `name`, from the release build's batch lines.
fn instructions(name: &str) -> Option<f64> {
    BASELINE
        .lines()
        .filter(|line| !line.starts_with('#'))
        .map(|line| line.split('\t').collect::<Vec<_>>())
        .find(|f| f.len() == 5 && f[0] == "release" && f[1] == "batch" && f[3] == name)
        .and_then(|f| f[4].parse().ok())
}

/// The CPU's model name, from `/proc/cpuinfo` where there is one.
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|line| line.starts_with("model name"))
                .and_then(|line| line.split_once(':'))
                .map(|(_, name)| name.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// The SIMD extensions the CPU has, and those the build uses (what the batch engine's vectors
/// compile to: `wide` chooses at compile time).
fn simd() -> (String, String) {
    #[cfg(target_arch = "x86_64")]
    {
        let cpu: Vec<&str> = [
            ("sse4.2", std::arch::is_x86_feature_detected!("sse4.2")),
            ("avx", std::arch::is_x86_feature_detected!("avx")),
            ("avx2", std::arch::is_x86_feature_detected!("avx2")),
            ("fma", std::arch::is_x86_feature_detected!("fma")),
            ("avx512f", std::arch::is_x86_feature_detected!("avx512f")),
        ]
        .into_iter()
        .filter_map(|(name, on)| on.then_some(name))
        .collect();
        let build: Vec<&str> = [
            ("sse4.2", cfg!(target_feature = "sse4.2")),
            ("avx", cfg!(target_feature = "avx")),
            ("avx2", cfg!(target_feature = "avx2")),
            ("fma", cfg!(target_feature = "fma")),
            ("avx512f", cfg!(target_feature = "avx512f")),
        ]
        .into_iter()
        .filter_map(|(name, on)| on.then_some(name))
        .collect();
        (cpu.join(" "), build.join(" "))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let arch = std::env::consts::ARCH.to_string();
        (arch.clone(), arch)
    }
}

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
    // Each line as soon as it is measured; a closed stdout ends the bench quietly, never
    // with a panic.
    let out = |line: String| super::write_stdout(&(line + "\n"));
    let (cpu, build) = simd();
    out(format!(
        "machine: {}, {cores} cores; CPU SIMD: {cpu}",
        cpu_model()
    ))?;
    out(format!("build: SIMD {build}"))?;
    out(
        "instr/step: instructions per session-step counted by callgrind for this code \
         (benches/instructions.baseline: release x86-64-v3 build, batch engine, one thread), \
         the same on any machine"
            .to_string(),
    )?;
    out(format!(
        "wall: median of {} runs, {} sessions × {} episodes, M session-steps/s \
         (compare only with each other: they depend on the machine and its load)",
        args.runs, args.sessions, args.episodes
    ))?;
    out(format!(
        "{:<14} {:>10} {:>10} {:>9} {:>9} {:>8} {:>8} {:>11}",
        "configuration",
        "instr/step",
        "reference",
        "batch 1t",
        format!("batch {cores}t"),
        "1t/ref",
        format!("{cores}t/1t"),
        "lanes busy"
    ))?;
    for (name, config) in configs {
        let (reference, _) = measure(&config, EngineKind::Reference, 1, args.runs).context(name)?;
        let (one, _) = measure(&config, EngineKind::Batch, 1, args.runs).context(name)?;
        let (all, utilisation) =
            measure(&config, EngineKind::Batch, cores, args.runs).context(name)?;
        let counted = instructions(name).map_or_else(|| "-".to_string(), |n| format!("{n:.1}"));
        out(format!(
            "{:<14} {:>10} {:>10.1} {:>9.1} {:>9.1} {:>7.1}× {:>7.2}× {:>10.1}%",
            name,
            counted,
            reference / 1e6,
            one / 1e6,
            all / 1e6,
            one / reference,
            all / one,
            utilisation * 100.0
        ))?;
    }
    Ok(())
}
