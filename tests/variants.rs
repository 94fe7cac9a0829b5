//! The teacher and learner variants of SPEC §9, checked on whole experiments against
//! what each one means (the crate's docs, `tics::teacher`): where the variant must change
//! the counts of teaching signals, and where it must leave them alone.

use tics::config::{Config, DomainKind, Model, Protocol, SignalChoice, TeacherPolicy};
use tics::engine::{self, EngineKind, Experiment, RunOptions};

fn run(config: &Config) -> Experiment {
    assert!(config.validate().is_ok(), "{:?}", config.validate());
    let domain = config.build_domain(None).unwrap();
    engine::run(config, &domain, &RunOptions::new(EngineKind::Batch)).unwrap()
}

fn small(domain: DomainKind, model: &str) -> Config {
    Config {
        domain,
        model: model.parse::<Model>().unwrap(),
        sessions: 48,
        episodes: 60,
        stable_episodes: 10,
        seed: 12,
        ..Config::default()
    }
}

fn instructions(experiment: &Experiment) -> u64 {
    experiment
        .sessions
        .iter()
        .map(|s| s.instructions_total)
        .sum()
}

#[test]
fn an_opaque_teacher_instructs_at_every_step_and_saves_nothing() {
    for domain in [DomainKind::Sorting, DomainKind::Maze] {
        for model in ["FB+PU", "RL+PU", "FB+RU"] {
            let transparent = run(&small(domain, model));
            let opaque = run(&Config {
                protocol: Protocol::Opaque,
                ..small(domain, model)
            });
            // Every state instructable and the teacher blind: one instruction per step.
            for s in &opaque.sessions {
                assert_eq!(s.instructions_total, s.steps_total, "{domain} {model}");
            }
            // Transparency saves: fewer instructions than steps, in every session.
            for s in &transparent.sessions {
                assert!(s.instructions_total < s.steps_total, "{domain} {model}");
            }
            assert!(instructions(&opaque) > instructions(&transparent));
            // Sparse: only the instructable states, so fewer than the steps, yet more than
            // the transparent teacher with the same rate.
            let sparse = |protocol| Config {
                protocol,
                instruction_rate: 0.5,
                ..small(domain, model)
            };
            let (sparse_opaque, sparse_transparent) = (
                run(&sparse(Protocol::Opaque)),
                run(&sparse(Protocol::Transparent)),
            );
            assert!(instructions(&sparse_opaque) > instructions(&sparse_transparent));
            assert!(sparse_opaque
                .sessions
                .iter()
                .any(|s| s.instructions_total < s.steps_total));
        }
    }
}

#[test]
fn asking_below_zero_confidence_never_asks_and_above_one_always_does() {
    for domain in [DomainKind::Sorting, DomainKind::Maze] {
        for model in ["FB+PU", "RL+PU", "RL+FB+RU"] {
            let ask = |ask_below| Config {
                protocol: Protocol::Ask,
                ask_below,
                ..small(domain, model)
            };
            let never = run(&ask(0.0));
            assert_eq!(instructions(&never), 0, "{domain} {model}");
            let always = run(&ask(1.5));
            for s in &always.sessions {
                assert_eq!(s.instructions_total, s.steps_total, "{domain} {model}");
            }
            // In between the learner asks at some steps and not at others.
            let some = run(&ask(0.3));
            let (asked, steps) = some.sessions.iter().fold((0, 0), |(a, n), s| {
                (a + s.instructions_total, n + s.steps_total)
            });
            assert!(
                asked > 0 && asked < steps,
                "{domain} {model}: {asked} of {steps}"
            );
        }
    }
    // Without PU or RU the learner has nothing to ask with: the parameters are inert.
    let fb = small(DomainKind::Sorting, "FB");
    let asking = Config {
        protocol: Protocol::Ask,
        ask_below: 0.9,
        ..fb.clone()
    };
    assert_eq!(asking.normalized(), fb.normalized());
}

#[test]
fn several_signals_still_teach_and_transparency_still_saves() {
    for domain in [DomainKind::Sorting, DomainKind::Maze] {
        for choice in [SignalChoice::Uniform, SignalChoice::Favourite] {
            let config = Config {
                signals_per_action: 4,
                signal_choice: choice,
                episodes: 200,
                ..small(domain, "FB+PU")
            };
            let experiment = run(&config);
            // Error-free: whichever of an action's signals the teacher shows, the model then
            // shows one of that action's, and the transparent teacher falls silent there; so
            // at most one instruction per state (as with one signal per action).
            let states = config.build_domain(None).unwrap().n_states as u64;
            for s in &experiment.sessions {
                assert!(s.instructions_total <= states, "{domain} {choice}");
                assert!(s.instructions_total >= 1);
            }
            // And the meaning of 32 or 16 signals is learned as that of 8 or 4 is: sessions
            // converge.
            let converged = experiment
                .sessions
                .iter()
                .filter(|s| s.convergence[0].is_some())
                .count();
            assert!(
                converged * 10 >= experiment.sessions.len() * 9,
                "{domain} {choice}: {converged}"
            );
        }
    }
    let too_many = Config {
        signals_per_action: 32,
        ..Config::default()
    };
    let message = too_many.validate().unwrap_err().to_string();
    assert!(
        message.contains("signals-per-action") && message.contains("at most 31"),
        "{message}"
    );
}

#[test]
fn a_teacher_alternating_between_optimal_actions_instructs_more_where_there_are_several() {
    let preferred = run(&small(DomainKind::Maze, "FB+PU"));
    let alternating = run(&Config {
        teacher_policy: TeacherPolicy::AnyOptimal,
        ..small(DomainKind::Maze, "FB+PU")
    });
    // 9 cells with two optimal actions: the transparent teacher re-instructs there whenever
    // its pick differs from what the model shows, so beyond one instruction per state.
    let cells = 43;
    assert!(preferred
        .sessions
        .iter()
        .all(|s| s.instructions_total <= cells));
    assert!(alternating
        .sessions
        .iter()
        .any(|s| s.instructions_total > cells));
    assert!(instructions(&alternating) > instructions(&preferred));
    // Its feedback approves every optimal action, so FB alone still learns the maze.
    let fb = run(&Config {
        teacher_policy: TeacherPolicy::AnyOptimal,
        episodes: 400,
        stable_episodes: 20,
        ..small(DomainKind::Maze, "FB")
    });
    assert!(fb.sessions.iter().all(|s| s.convergence[0].is_some()));
}

fn converged(experiment: &Experiment) -> usize {
    experiment
        .sessions
        .iter()
        .filter(|s| s.convergence[0].is_some())
        .count()
}

#[test]
fn the_learner_variants_are_inert_where_the_model_lacks_their_component() {
    use tics::config::{Contingency, FeedbackUpdate};
    let weighted = |model| Config {
        contingency: Contingency::Weighted,
        feedback_update: FeedbackUpdate::Coach,
        ..small(DomainKind::Sorting, model)
    };
    // No interpretation: the contingency is not read; no feedback: nothing to update by.
    assert_eq!(
        weighted("FB").normalized(),
        Config {
            feedback_update: FeedbackUpdate::Coach,
            ..small(DomainKind::Sorting, "FB")
        }
        .normalized()
    );
    assert_eq!(
        weighted("RL+PU").normalized(),
        Config {
            contingency: Contingency::Weighted,
            ..small(DomainKind::Sorting, "RL+PU")
        }
        .normalized()
    );
    assert_eq!(
        weighted("RL").normalized(),
        small(DomainKind::Sorting, "RL")
    );
    let rl = weighted("RL");
    for name in ["contingency", "feedback-update"] {
        let why = rl.ignored_because(name).expect("inert on RL");
        assert!(why.contains("model RL"), "{name}: {why}");
        assert_eq!(weighted("RL+FB+PU").ignored_because(name), None);
    }
}

#[test]
fn a_weighted_instruction_model_learns_where_states_collect_several_signals() {
    use tics::config::Contingency;
    // Several signals per action, erroneous instructions, a teacher alternating between
    // optimal actions: each makes states whose counts hold several signals, which the
    // weighted model interprets and follows by their weights.
    let cases = [
        (DomainKind::Sorting, 4, 0.0, TeacherPolicy::Preferred),
        (DomainKind::Maze, 4, 0.0, TeacherPolicy::Preferred),
        (DomainKind::Sorting, 1, 0.3, TeacherPolicy::Preferred),
        (DomainKind::Maze, 1, 0.3, TeacherPolicy::Preferred),
        (DomainKind::Maze, 1, 0.0, TeacherPolicy::AnyOptimal),
    ];
    for (domain, signals_per_action, instruction_error, teacher_policy) in cases {
        let config = Config {
            contingency: Contingency::Weighted,
            signals_per_action,
            instruction_error,
            teacher_policy,
            episodes: 300,
            ..small(domain, "FB+PU")
        };
        let experiment = run(&config);
        let what = format!("{domain} C={signals_per_action} e_i={instruction_error}");
        assert!(instructions(&experiment) > 0, "{what}");
        assert!(
            converged(&experiment) * 10 >= experiment.sessions.len() * 9,
            "{what}: {}",
            converged(&experiment)
        );
        assert_eq!(experiment.diverged(), 0, "{what}");
    }
}

/// The median episode of convergence (`k*`) under the first criterion, every session
/// converged.
fn median_episode(experiment: &Experiment, what: &str) -> u32 {
    let mut episodes: Vec<u32> = experiment
        .sessions
        .iter()
        .map(|s| s.convergence[0].as_ref().expect(what).episode)
        .collect();
    episodes.sort_unstable();
    episodes[episodes.len() / 2]
}

#[test]
fn coach_feedback_teaches_as_direct_feedback_does() {
    use tics::config::FeedbackUpdate;
    for domain in [DomainKind::Sorting, DomainKind::Maze] {
        for model in ["FB", "FB+PU", "RL+FB"] {
            let config = |feedback_update| Config {
                feedback_update,
                episodes: if model == "FB+PU" { 100 } else { 600 },
                stable_episodes: 20,
                ..small(domain, model)
            };
            let [direct, coach] =
                [FeedbackUpdate::Direct, FeedbackUpdate::Coach].map(|u| run(&config(u)));
            for (update, experiment) in [("direct", &direct), ("coach", &coach)] {
                let what = format!("{domain} {model} {update}");
                assert_eq!(converged(experiment), experiment.sessions.len(), "{what}");
                // Full feedback: one per step, whichever the update.
                for s in &experiment.sessions {
                    assert_eq!(s.feedback_total, s.steps_total, "{what}");
                }
            }
            // As fast: the medians within half again of each other. Over 48 sessions a
            // median's standard error is a few percent; the bound leaves room for the updates'
            // real differences (the widest, maze RL+FB: 130 against 161 episodes).
            let (d, c) = (
                median_episode(&direct, "direct"),
                median_episode(&coach, "coach"),
            );
            assert!(
                2 * c <= 3 * d && 2 * d <= 3 * c,
                "{domain} {model}: median k* direct {d}, coach {c}"
            );
        }
    }
}
