//! One scenario table run against both engines: the batch engine must reproduce the
//! reference engine session for session, bit for bit, on every model and domain, with any
//! thread count and with session counts that leave lanes empty.

use tics::config::{Config, Decision, DomainKind, Model};
use tics::engine::{self, EngineKind, Experiment, RunOptions};

fn run(config: &Config, engine: EngineKind, threads: usize) -> Experiment {
    let domain = config.build_domain(None).unwrap();
    let options = RunOptions {
        engine,
        threads,
        progress: None,
        cancel: None,
    };
    engine::run(config, &domain, &options).unwrap()
}

fn assert_same(what: &str, a: &Experiment, b: &Experiment) {
    assert_eq!(a.sessions.len(), b.sessions.len(), "{what}");
    for (x, y) in a.sessions.iter().zip(&b.sessions) {
        assert_eq!(x, y, "{what}: session {} differs", x.session);
    }
    assert_eq!(a.curves, b.curves, "{what}: learning curves differ");
    assert_eq!(a.session_steps, b.session_steps, "{what}");
}

/// Short sessions with a noisy, sparse teacher, so that every kind of random draw, cut
/// episodes and RU's pending updates all occur.
fn scenarios() -> Vec<(String, Config)> {
    let mut out = Vec::new();
    for domain in [
        DomainKind::Sorting,
        DomainKind::Maze,
        DomainKind::MazeSimplified,
    ] {
        for model in Model::ALL {
            for decision in [Decision::Arbitrate, Decision::ImOnly] {
                let model: Model = model.parse().unwrap();
                if model.interpretation.is_none() && decision == Decision::ImOnly {
                    continue;
                }
                let noisy = out.len() % 2 == 1;
                let config = Config {
                    domain,
                    model,
                    decision,
                    sessions: 37,
                    episodes: 40,
                    max_steps: 60,
                    stable_episodes: 3,
                    instruction_rate: if noisy { 0.6 } else { 1.0 },
                    instruction_error: if noisy { 0.2 } else { 0.0 },
                    feedback_rate: if noisy { 0.7 } else { 1.0 },
                    feedback_error: if noisy { 0.1 } else { 0.0 },
                    seed: 11,
                    ..Config::default()
                };
                out.push((format!("{domain} {model} {decision} noisy={noisy}"), config));
            }
        }
    }
    out
}

#[test]
fn batch_equals_reference_on_every_model_and_domain() {
    for (name, config) in scenarios() {
        let reference = run(&config, EngineKind::Reference, 1);
        let batch = run(&config, EngineKind::Batch, 1);
        assert_same(&name, &reference, &batch);
        assert!(
            reference
                .sessions
                .iter()
                .any(|s| s.feedback_total + s.instructions_total > 0)
                || !config.model.fb && config.model.interpretation.is_none()
        );
    }
}

#[test]
fn thread_count_changes_nothing() {
    for (name, config) in scenarios().into_iter().step_by(5) {
        let one = run(&config, EngineKind::Batch, 1);
        let two = run(&config, EngineKind::Batch, 2);
        let three = run(&config, EngineKind::Reference, 3);
        assert_same(&format!("{name}, batch 1 vs 2 threads"), &one, &two);
        assert_same(
            &format!("{name}, batch vs reference on 3 threads"),
            &one,
            &three,
        );
    }
}

#[test]
fn a_session_does_not_depend_on_how_many_run_with_it() {
    let config = Config {
        sessions: 40,
        episodes: 50,
        stable_episodes: 5,
        seed: 5,
        ..Config::default()
    };
    let all = run(&config, EngineKind::Batch, 2);
    let few = run(
        &Config {
            sessions: 3,
            ..config.clone()
        },
        EngineKind::Batch,
        1,
    );
    assert_eq!(&all.sessions[..3], &few.sessions[..]);
    let other_seed = run(&Config { seed: 6, ..config }, EngineKind::Batch, 2);
    assert_ne!(all.sessions, other_seed.sessions);
}

#[test]
fn the_batch_engine_keeps_lanes_busy() {
    let config = Config {
        sessions: 200,
        episodes: 100,
        stable_episodes: 10,
        ..Config::default()
    };
    let experiment = run(&config, EngineKind::Batch, 1);
    // 200 sessions over 16 lanes: only the last few sessions leave lanes idle.
    assert!(
        experiment.lane_utilisation() > 0.9,
        "{}",
        experiment.lane_utilisation()
    );
    assert!(experiment.lane_utilisation() <= 1.0);
}

#[test]
fn configurations_run_back_to_back_give_what_each_gives_alone() {
    let configs: Vec<(String, Config)> = scenarios().into_iter().step_by(4).collect();
    let domains: Vec<_> = configs
        .iter()
        .map(|(_, c)| c.build_domain(None).unwrap())
        .collect();
    let jobs: Vec<_> = configs.iter().map(|(_, c)| c).zip(&domains).collect();
    for (engine, threads) in [
        (EngineKind::Batch, 1),
        (EngineKind::Batch, 3),
        (EngineKind::Reference, 2),
    ] {
        let options = RunOptions {
            engine,
            threads,
            progress: None,
            cancel: None,
        };
        let mut seen = Vec::new();
        engine::run_each(&jobs, &options, |index, experiment| {
            let (name, config) = &configs[index];
            assert_same(name, &run(config, EngineKind::Reference, 1), &experiment);
            seen.push(index);
            Ok::<(), tics::Error>(())
        })
        .unwrap();
        assert_eq!(
            seen,
            (0..jobs.len()).collect::<Vec<_>>(),
            "in order, each once"
        );
    }
}

#[test]
fn a_failing_consumer_stops_the_run_and_its_error_is_returned() {
    let configs: Vec<Config> = scenarios().into_iter().map(|(_, c)| c).take(12).collect();
    let domains: Vec<_> = configs
        .iter()
        .map(|c| c.build_domain(None).unwrap())
        .collect();
    let jobs: Vec<_> = configs.iter().zip(&domains).collect();
    let sessions_run = std::sync::atomic::AtomicU32::new(0);
    let count = |_steps: u64| {
        sessions_run.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    let options = RunOptions {
        engine: EngineKind::Batch,
        threads: 2,
        progress: Some(&count),
        cancel: None,
    };
    let mut calls = 0;
    let result = engine::run_each(&jobs, &options, |index, _| {
        calls += 1;
        if index == 1 {
            Err(tics::Error::Dataset {
                path: "results".into(),
                message: "disk full".into(),
            })
        } else {
            Ok(())
        }
    });
    let error = result.unwrap_err().to_string();
    assert!(error.contains("disk full"), "{error}");
    assert_eq!(calls, 2, "nothing is handed over after the error");
    // Workers run at most a few configurations ahead, and start none after the error.
    let all: u32 = configs.iter().map(|c| c.sessions).sum();
    let run = sessions_run.into_inner();
    assert!(run < all, "{run} of {all} sessions ran");
}
