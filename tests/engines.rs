//! One scenario table run against both engines: the batch engine must reproduce the
//! reference engine session for session, bit for bit, on every model and domain, with any
//! thread count and with session counts that leave lanes empty.

use tics::config::{
    Config, Contingency, Decision, DomainKind, FeedbackUpdate, LearnerKind, Model, Protocol,
    Representation, SignalChoice, TeacherPolicy, Ties,
};
use tics::domain::Outcome;
use tics::engine::{self, EngineKind, Experiment, Job, RunOptions};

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

/// The teacher and learner variants (SPEC §9) on every domain and interpreting model, each
/// variant off its default, noisy and not: asking at a threshold that asks at some steps and
/// not at others, several signals chosen both ways, an alternating teacher.
fn variant_scenarios() -> Vec<(String, Config)> {
    let mut out = Vec::new();
    let variants = [
        (
            "opaque",
            Protocol::Opaque,
            1,
            SignalChoice::Uniform,
            TeacherPolicy::Preferred,
        ),
        (
            "ask",
            Protocol::Ask,
            1,
            SignalChoice::Uniform,
            TeacherPolicy::Preferred,
        ),
        (
            "3 uniform",
            Protocol::Transparent,
            3,
            SignalChoice::Uniform,
            TeacherPolicy::Preferred,
        ),
        (
            "2 favourite",
            Protocol::Opaque,
            2,
            SignalChoice::Favourite,
            TeacherPolicy::Preferred,
        ),
        (
            "any-optimal",
            Protocol::Transparent,
            1,
            SignalChoice::Uniform,
            TeacherPolicy::AnyOptimal,
        ),
        (
            "ask 4 any",
            Protocol::Ask,
            4,
            SignalChoice::Uniform,
            TeacherPolicy::AnyOptimal,
        ),
    ];
    for (config_name, base) in scenarios() {
        if base.model.interpretation.is_none() && !base.model.fb {
            continue;
        }
        let k = out.len();
        let (name, protocol, signals, choice, policy) = variants[k % variants.len()];
        let config = Config {
            protocol,
            ask_below: 0.2,
            signals_per_action: signals,
            signal_choice: choice,
            teacher_policy: policy,
            ..base
        };
        out.push((format!("{config_name} {name}"), config));
    }
    out
}

/// The robot experiment (SPEC §8): both representations, TICS learners and q-robot's two
/// models under both tie rules, noisy and not, some with a variant teacher; the domain's
/// own episodes (12 or 18 presentations), and steps short enough that some are cut.
fn robot_scenarios() -> Vec<(String, Config)> {
    let mut out = Vec::new();
    let learners = [
        (LearnerKind::Tics, "FB+PU", Ties::Random),
        (LearnerKind::Tics, "RL+FB+RU", Ties::Random),
        (LearnerKind::Tics, "RL", Ties::Random),
        (LearnerKind::Tics, "FB+RU", Ties::Random),
        (LearnerKind::QRobot, "FB", Ties::Random),
        (LearnerKind::QRobot, "FB+RU", Ties::Random),
        (LearnerKind::QRobot, "FB", Ties::First),
        (LearnerKind::QRobot, "FB+RU", Ties::First),
    ];
    for representation in Representation::ALL.iter().copied() {
        for (learner, model, ties) in learners {
            for noisy in [false, true] {
                let k = out.len();
                let config = Config {
                    domain: DomainKind::RobotSorting,
                    representation,
                    learner,
                    model: model.parse().unwrap(),
                    ties,
                    sessions: 37,
                    max_steps: 40,
                    instruction_rate: if noisy { 0.6 } else { 1.0 },
                    instruction_error: if noisy { 0.2 } else { 0.0 },
                    feedback_rate: if noisy { 0.7 } else { 1.0 },
                    feedback_error: if noisy { 0.1 } else { 0.0 },
                    protocol: if k % 3 == 2 {
                        Protocol::Opaque
                    } else {
                        Protocol::Transparent
                    },
                    signals_per_action: if k % 4 == 3 { 2 } else { 1 },
                    q_rate: if noisy { 0.5 } else { 0.3 },
                    shaping_rate: if noisy { 0.1 } else { 0.3 },
                    seed: 13,
                    ..Config::default()
                };
                out.push((
                    format!("robot {representation} {learner} {model} ties={ties} noisy={noisy}"),
                    config,
                ));
            }
        }
    }
    out
}

#[test]
fn batch_equals_reference_on_the_robot() {
    for (name, config) in robot_scenarios() {
        assert!(config.validate().is_ok(), "{name}: {:?}", config.validate());
        let reference = run(&config, EngineKind::Reference, 1);
        let batch = run(&config, EngineKind::Batch, 2);
        assert_same(&name, &reference, &batch);
        let episodes = config.normalized().episodes;
        assert_eq!(reference.curves.curves().len(), episodes as usize, "{name}");
        let recording = run_recording(&config, EngineKind::Batch, 1);
        assert_same(&name, &reference, &recording);
        assert_eq!(
            recording.episodes,
            run_recording(&config, EngineKind::Reference, 1).episodes,
            "{name}"
        );
    }
}

#[test]
fn batch_equals_reference_on_every_variant() {
    for (name, config) in variant_scenarios() {
        assert!(config.validate().is_ok(), "{name}");
        let reference = run(&config, EngineKind::Reference, 1);
        let batch = run(&config, EngineKind::Batch, 2);
        assert_same(&name, &reference, &batch);
    }
}

/// The learner variants (SPEC §9) over the teacher variants' scenarios and the models':
/// the weighted contingency, where several signals per action, errors, an opaque or
/// alternating teacher make states that have seen several signals; COACH's feedback update,
/// alone and with it.
#[test]
fn batch_equals_reference_on_the_learner_variants() {
    let learner_variants = [
        ("weighted", Contingency::Weighted, FeedbackUpdate::Direct),
        ("coach", Contingency::Counts, FeedbackUpdate::Coach),
        (
            "weighted coach",
            Contingency::Weighted,
            FeedbackUpdate::Coach,
        ),
    ];
    let all = variant_scenarios().into_iter().chain(scenarios());
    for (k, (name, config)) in all.enumerate() {
        let (variant, contingency, feedback_update) = learner_variants[k % 3];
        let config = Config {
            contingency,
            feedback_update,
            ..config
        };
        let name = format!("{name} {variant}");
        assert!(config.validate().is_ok(), "{name}");
        let reference = run(&config, EngineKind::Reference, 1);
        let batch = run(&config, EngineKind::Batch, 2);
        assert_same(&name, &reference, &batch);
    }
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
    let jobs: Vec<_> = configs
        .iter()
        .zip(&domains)
        .map(|((_, c), d)| Job::new(c, d))
        .collect();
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
    let jobs: Vec<_> = configs
        .iter()
        .zip(&domains)
        .map(|(c, d)| Job::new(c, d))
        .collect();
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

fn run_recording(config: &Config, engine: EngineKind, threads: usize) -> Experiment {
    let domain = config.build_domain(None).unwrap();
    let options = RunOptions {
        threads,
        ..RunOptions::new(engine)
    };
    engine::run_job(Job::new(config, &domain).recording_episodes(), &options).unwrap()
}

/// Recorded episodes: the same rows from both engines, on any thread count, and the rows are
/// the sessions they come from — recording changes no other result.
#[test]
fn both_engines_record_the_same_episodes() {
    let mut returns = std::collections::HashSet::new();
    for (name, config) in scenarios().into_iter().step_by(3) {
        let plain = run(&config, EngineKind::Batch, 1);
        let reference = run_recording(&config, EngineKind::Reference, 1);
        let batch = run_recording(&config, EngineKind::Batch, 2);
        assert_same(&name, &plain, &reference);
        assert_same(&name, &plain, &batch);
        assert!(plain.episodes.is_empty(), "{name}: recorded unasked");
        assert_eq!(reference.episodes, batch.episodes, "{name}");
        assert_eq!(batch.episodes.len(), config.sessions as usize, "{name}");
        for (k, (rows, session)) in batch.episodes.iter().zip(&batch.sessions).enumerate() {
            assert_eq!(rows.session as usize, k, "{name}: in session order");
            assert_eq!(rows.len(), config.episodes as usize, "{name}");
            let sum = |column: &[u32]| column.iter().map(|&x| u64::from(x)).sum::<u64>();
            assert_eq!(sum(&rows.steps), session.steps_total, "{name}");
            assert_eq!(sum(&rows.feedback), session.feedback_total, "{name}");
            assert_eq!(
                sum(&rows.instructions),
                session.instructions_total,
                "{name}"
            );
            let cut = rows.outcome.iter().filter(|&&o| o == Outcome::Cut).count();
            assert_eq!(cut as u32, session.episodes_cut, "{name}");
            for e in 0..rows.len() {
                let record = rows.record(e);
                // Every step but a terminal one costs the domain's step reward; a terminal
                // step gives the outcome's reward.
                let (step_cost, last) = match (config.domain, record.outcome) {
                    (DomainKind::Sorting, Outcome::Success) => (-0.1f32, 1.0f32),
                    (DomainKind::Sorting, Outcome::Failure) => (-0.1, -1.0),
                    (DomainKind::Sorting, _) => (-0.1, -0.1),
                    (_, Outcome::Goal) => (-0.01, 1.0),
                    _ => (-0.01, -0.01),
                };
                let expected = (1..record.steps).fold(0.0f64, |sum, _| sum + f64::from(step_cost))
                    + f64::from(last);
                assert_eq!(
                    record.return_,
                    Some(expected),
                    "{name}: session {k} episode {e}"
                );
                returns.insert(expected.to_bits());
            }
        }
    }
    // Not one return repeated: episodes of many lengths and outcomes occurred.
    assert!(returns.len() > 50, "{} distinct returns", returns.len());
}
