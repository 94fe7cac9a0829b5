//! Engine throughput in session-steps per second, one group per configuration, the engine
//! (reference, batch on 1 thread, batch on all cores) in the benchmark id; and one group per
//! arithmetic kernel, scalar against 16 lanes.
//!
//! `cargo bench` runs everything (about two minutes); `cargo bench -- sorting` one
//! group.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use tics::config::{Config, DomainKind};
use tics::engine::{self, EngineKind, RunOptions};
use tics::lane::{Wide, WIDTH};
use tics::learner::shaping::confidence;

const CONFIGS: [(&str, DomainKind, &str); 4] = [
    ("sorting FB+PU", DomainKind::Sorting, "FB+PU"),
    ("sorting RL", DomainKind::Sorting, "RL"),
    ("maze RL+PU", DomainKind::Maze, "RL+PU"),
    ("maze FB", DomainKind::Maze, "FB"),
];

fn engines(c: &mut Criterion) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    for (name, domain, model) in CONFIGS {
        let config = Config {
            domain,
            model: model.parse().expect("a valid model"),
            // Enough sessions to fill every lane of every core several times over.
            sessions: 512,
            episodes: 100,
            ..Config::default()
        };
        let d = config.build_domain(None).expect("a shipped domain");
        // Every engine simulates the same steps; count them once.
        let steps = engine::run(&config, &d, &RunOptions::new(EngineKind::Reference))
            .expect("a valid configuration")
            .session_steps;
        let mut group = c.benchmark_group(name);
        group.throughput(Throughput::Elements(steps));
        group.sample_size(10);
        group.warm_up_time(Duration::from_millis(500));
        group.measurement_time(Duration::from_secs(3));
        for (id, engine, threads) in [
            ("reference", EngineKind::Reference, 1),
            ("batch-1-thread", EngineKind::Batch, 1),
            ("batch-all-cores", EngineKind::Batch, cores),
        ] {
            let options = RunOptions {
                engine,
                threads,
                progress: None,
                cancel: None,
            };
            group.bench_function(BenchmarkId::new(id, threads), |b| {
                b.iter(|| engine::run(black_box(&config), &d, &options).expect("runs"))
            });
        }
        group.finish();
    }
}

fn kernels(c: &mut Criterion) {
    let prefs: Vec<[f32; 8]> = (0..WIDTH)
        .map(|l| std::array::from_fn(|a| ((l * 8 + a) as f32 * 0.37).sin() * 3.0))
        .collect();
    let lanes: [Wide; 8] = std::array::from_fn(|a| Wide::new(std::array::from_fn(|l| prefs[l][a])));
    let mut group = c.benchmark_group("confidence");
    group.throughput(Throughput::Elements(WIDTH as u64));
    group.bench_function("f32", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for row in &prefs {
                sum += confidence(black_box(row.as_slice()));
            }
            sum
        })
    });
    group.bench_function("f32x16", |b| {
        b.iter(|| confidence(black_box(lanes.as_slice())))
    });
    group.finish();
}

criterion_group!(benches, engines, kernels);
criterion_main!(benches);
