//! Coverage of the bootstrap intervals (`tics::measure::interval`): over many
//! independent seeds of a small configuration, the 95 % interval for p50 must contain the
//! large-sample p50 about 95 % of the time.

use tics::config::{Config, DomainKind};
use tics::engine::{self, EngineKind, RunOptions};
use tics::measure::{percentile_interval, samples};

/// Sorting FB over 200 short sessions; `seed` makes them independent of another seed's.
fn p50_sample(sessions: u32, seed: u64) -> tics::measure::CriterionSample {
    let config = Config {
        domain: DomainKind::Sorting,
        model: "FB".parse().unwrap(),
        sessions,
        episodes: 300,
        stable_episodes: 50,
        seed,
        ..Config::default()
    };
    let domain = config.build_domain(None).unwrap();
    let experiment = engine::run(&config, &domain, &RunOptions::new(EngineKind::Batch)).unwrap();
    samples(&domain.criteria, &experiment.sessions).remove(0)
}

/// R = 400 repetitions: the count of intervals that cover is Binomial(400, 0.95) for a
/// correct 95 % interval, sd = sqrt(400 · 0.95 · 0.05) ≈ 4.36 (1.09 points of rate); a band
/// of ±4 sd, [0.906, 0.994], fails by chance with probability below 1e-4. The reference p50
/// comes from 40 000 sessions, whose own standard error is sqrt(200 / 40 000) ≈ 7 % of one
/// 200-session estimate's, a shift of the coverage far inside the band. Every session
/// converges here, so the intervals are never open.
#[test]
fn the_95_percent_interval_of_p50_covers_the_large_sample_p50() {
    const REPETITIONS: u64 = 400;
    let truth = p50_sample(40_000, 1_000_000).percentile(50.0).unwrap();
    let mut covered = 0;
    for seed in 0..REPETITIONS {
        let sample = p50_sample(200, seed);
        assert_eq!(sample.not_converged(), 0);
        let interval = percentile_interval(&sample, 50.0, 0.95);
        let (lo, hi) = (interval.lo.unwrap(), interval.hi.unwrap());
        if lo <= truth && truth <= hi {
            covered += 1;
        }
    }
    let rate = covered as f64 / REPETITIONS as f64;
    eprintln!("p50 {truth}: {covered} of {REPETITIONS} intervals cover it ({rate:.3})");
    assert!((0.906..=0.994).contains(&rate), "coverage {rate}");
}
