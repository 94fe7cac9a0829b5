//! SPEC §5's alternative readings of convergence, `horizon` and `convergence =
//! trailing-mean`, on real sessions: both engines agree on them, they change only the
//! measures, and they relate to the default reading as their definitions say.

use tics::config::{Config, ConvergenceRule, DomainKind, Model};
use tics::engine::{self, EngineKind, Experiment, RunOptions};

fn run(config: &Config, engine: EngineKind) -> Experiment {
    let domain = config.build_domain(None).unwrap();
    let options = RunOptions {
        threads: 2,
        ..RunOptions::new(engine)
    };
    engine::run(config, &domain, &options).unwrap()
}

/// A maze configuration whose sessions converge partly within 300 episodes.
fn maze(model: &str) -> Config {
    Config {
        domain: DomainKind::Maze,
        model: model.parse::<Model>().unwrap(),
        sessions: 40,
        episodes: 300,
        max_steps: 200,
        stable_episodes: 20,
        feedback_error: 0.1,
        seed: 5,
        ..Config::default()
    }
}

#[test]
fn both_engines_agree_under_every_reading() {
    for model in ["RL", "FB+PU", "RL+FB+RU"] {
        for (horizon, rule) in [
            (None, ConvergenceRule::TrailingMean),
            (Some(40), ConvergenceRule::Window),
            (Some(30), ConvergenceRule::TrailingMean),
        ] {
            let config = Config {
                horizon,
                convergence: rule,
                ..maze(model)
            };
            let reference = run(&config, EngineKind::Reference);
            let batch = run(&config, EngineKind::Batch);
            assert_eq!(
                reference.sessions, batch.sessions,
                "{model} {horizon:?} {rule}"
            );
        }
    }
}

#[test]
fn a_reading_changes_the_measures_not_the_sessions() {
    let base = run(&maze("FB+PU"), EngineKind::Batch);
    let other = run(
        &Config {
            horizon: Some(60),
            convergence: ConvergenceRule::TrailingMean,
            ..maze("FB+PU")
        },
        EngineKind::Batch,
    );
    assert_eq!(
        base.curves, other.curves,
        "the episodes themselves are the same"
    );
    for (a, b) in base.sessions.iter().zip(&other.sessions) {
        assert_eq!(
            (a.steps_total, a.feedback_total, a.instructions_total),
            (b.steps_total, b.feedback_total, b.instructions_total)
        );
    }
    assert_ne!(
        base.sessions, other.sessions,
        "another reading must move some session's k*"
    );
}

/// Every run of `W` episodes within `H` steps is one within any larger `H'`, so under the
/// window rule a larger horizon converges every session the smaller one does, no later.
#[test]
fn a_larger_horizon_converges_no_later() {
    let sessions = |h: u32| {
        run(
            &Config {
                horizon: Some(h),
                ..maze("RL")
            },
            EngineKind::Batch,
        )
        .sessions
    };
    let (tight, loose) = (sessions(24), sessions(48));
    let mut earlier = 0;
    for (t, l) in tight.iter().zip(&loose) {
        match (t.convergence[0], l.convergence[0]) {
            (Some(t), Some(l)) => {
                assert!(l.episode <= t.episode && l.steps <= t.steps);
                earlier += usize::from(l.episode < t.episode);
            }
            (Some(_), None) => panic!("session {} converged only under H = 24", t.session),
            _ => {}
        }
    }
    assert!(earlier > 0, "H = 48 should move some session earlier");
}

/// With `W = 1` a trailing mean is one episode's steps; in the maze an episode of at most
/// `H < max_steps` steps ended at the goal, so the two readings find the same `k*`.
#[test]
fn with_a_window_of_one_the_two_readings_agree_in_the_maze() {
    for model in ["RL", "FB", "RL+FB+PU"] {
        let config = Config {
            stable_episodes: 1,
            ..maze(model)
        };
        let window = run(&config, EngineKind::Batch);
        let trailing = run(
            &Config {
                convergence: ConvergenceRule::TrailingMean,
                ..config
            },
            EngineKind::Batch,
        );
        assert_eq!(window.sessions, trailing.sessions, "{model}");
    }
}
