//! Property tests: what must hold for every configuration that validation
//! accepts, checked over random configurations, seeds and thread counts, and the parsers'
//! promise never to panic, whatever text they are given (SPEC §2.2, §3, §5, §6).
//!
//! Engine cases are small (at most 40 sessions, 30 episodes, 50 steps) so that each runs in
//! milliseconds, yet they cover partly filled SIMD vectors (16 lanes), the batch engine's
//! one-at-a-time tail, cut episodes and every kind of random draw. α and β are drawn from
//! [0, 1], the range the SPEC's learner implies.
//!
//! The runner's seed is fixed so that CI sees the same cases every time; set
//! `PROPTEST_RNG_SEED` to explore others.

use std::cell::Cell;
use std::collections::VecDeque;

use proptest::prelude::*;
use proptest::test_runner::{RngSeed, TestCaseError, TestRunner};

use tics::config::{
    Config, Contingency, ConvergenceRule, Decision, DomainKind, FeedbackUpdate, LearnerKind, Model,
    Protocol, Representation, SignalChoice, Switch, TeacherPolicy, Ties,
};
use tics::domain::{maze, robot, Domain, Outcome};
use tics::engine::{self, EngineKind, Experiment, Job, RunOptions};
use tics::measure::{EpisodeRecord, Measure};

/// The runner's seed when `PROPTEST_RNG_SEED` is not set.
const RUNNER_SEED: u64 = 0x7105_2026;

/// Cases of each engine property: a case runs a small configuration one to five times, so
/// the whole file takes about half a second in release mode.
const ENGINE_CASES: u32 = 96;

/// Cases of each parser property: a parse takes microseconds.
const PARSER_CASES: u32 = 512;

fn runner(cases: u32) -> TestRunner {
    let mut config = ProptestConfig::with_cases(cases);
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        config.rng_seed = RngSeed::Fixed(RUNNER_SEED);
    }
    // A failure is reproduced by the fixed seed, and minimised cases become named tests.
    config.failure_persistence = None;
    TestRunner::new(config)
}

/// Runs `property` over `cases` values of `strategy`; a failure panics with the minimised
/// value.
fn check<S: Strategy>(
    cases: u32,
    strategy: S,
    property: impl Fn(S::Value) -> Result<(), TestCaseError>,
) where
    S::Value: std::fmt::Debug,
{
    if let Err(failure) = runner(cases).run(&strategy, property) {
        panic!("{failure}");
    }
}

// ---------------------------------------------------------------------------------------
// Configurations
// ---------------------------------------------------------------------------------------

/// A probability, with its two ends (where the teacher draws no subset) often.
fn unit() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), Just(1.0), 0.0..=1.0f64]
}

fn domains() -> impl Strategy<Value = DomainKind> {
    prop::sample::select(vec![
        DomainKind::Sorting,
        DomainKind::Maze,
        DomainKind::MazeSimplified,
        DomainKind::RobotSorting,
    ])
}

fn models() -> impl Strategy<Value = Model> {
    prop::sample::select(Model::ALL.to_vec()).prop_map(|name| name.parse().unwrap())
}

/// The teacher and learner variants (SPEC §9): each at its default half the time.
fn variants() -> impl Strategy<Value = (Protocol, f64, u32, SignalChoice, TeacherPolicy)> {
    (
        prop_oneof![
            2 => Just(Protocol::Transparent),
            1 => Just(Protocol::Opaque),
            1 => Just(Protocol::Ask),
        ],
        prop_oneof![Just(0.0), Just(1.5), 0.0..=1.0f64],
        prop_oneof![2 => Just(1u32), 1 => 2u32..=4],
        prop::sample::select(SignalChoice::ALL.to_vec()),
        prop::sample::select(TeacherPolicy::ALL.to_vec()),
    )
}

/// The learner variants (SPEC §9), each at its default half the time.
fn learner_variants() -> impl Strategy<Value = (Contingency, FeedbackUpdate)> {
    (
        prop::sample::select(Contingency::ALL.to_vec()),
        prop::sample::select(FeedbackUpdate::ALL.to_vec()),
    )
}

/// The robot experiment's parameters (SPEC §8): the representation, and learner
/// q-robot a third of the time, with its rates and tie rule.
fn robot_parameters() -> impl Strategy<Value = (Representation, bool, f64, f64, Ties)> {
    (
        prop::sample::select(Representation::ALL.to_vec()),
        prop_oneof![2 => Just(false), 1 => Just(true)],
        0.0..=1.0f64,
        0.0..=1.0f64,
        prop::sample::select(Ties::ALL.to_vec()),
    )
}

/// Any small configuration that validation accepts.
fn configs() -> impl Strategy<Value = Config> {
    (
        (domains(), models(), any::<bool>(), any::<bool>(), 1u32..=60),
        (1u32..=40, 1u32..=30, 1u32..=50, 0.0..=1.0f64),
        (unit(), unit(), unit(), unit()),
        (unit(), unit(), unit(), unit(), 0.0..=0.05f64),
        any::<u64>(),
        variants(),
        robot_parameters(),
        learner_variants(),
    )
        .prop_map(
            |(
                (domain, model, im_only, trailing, horizon),
                (sessions, episodes, max_steps, window),
                (instruction_rate, instruction_error, feedback_rate, feedback_error),
                (gamma, alpha, beta, epsilon, epsilon_decay),
                seed,
                (protocol, ask_below, signals_per_action, signal_choice, teacher_policy),
                (representation, q_robot, q_rate, shaping_rate, ties),
                (contingency, feedback_update),
            )| {
                // q-robot has FB and FB+RU only, and does not ask.
                let model = match (q_robot, model.interpretation) {
                    (false, _) => model,
                    (true, None) => "FB".parse().unwrap(),
                    (true, Some(_)) => "FB+RU".parse().unwrap(),
                };
                let protocol = if q_robot && protocol == Protocol::Ask {
                    Protocol::Opaque
                } else {
                    protocol
                };
                // The robot's sessions are its presentations.
                let episodes = if domain == DomainKind::RobotSorting {
                    robot::episodes(representation)
                } else {
                    episodes
                };
                Config {
                    domain,
                    map: None,
                    model,
                    decision: if im_only {
                        Decision::ImOnly
                    } else {
                        Decision::Arbitrate
                    },
                    sessions,
                    episodes,
                    max_steps,
                    instruction_rate,
                    instruction_error,
                    feedback_rate,
                    feedback_error,
                    gamma,
                    alpha,
                    beta,
                    epsilon,
                    epsilon_decay,
                    // Short windows mostly, so that sessions converge and the rule is exercised.
                    stable_episodes: 1 + (window * window * f64::from(episodes - 1)) as u32,
                    // Half the mazes under another threshold, half the configurations under the
                    // other reading.
                    horizon: (matches!(domain, DomainKind::Maze | DomainKind::MazeSimplified)
                        && horizon % 2 == 0)
                        .then_some(horizon),
                    convergence: if trailing {
                        ConvergenceRule::TrailingMean
                    } else {
                        ConvergenceRule::Window
                    },
                    // Counting what the sessions did in half of them: it changes no other
                    // result.
                    behaviour: if seed % 2 == 0 {
                        Switch::On
                    } else {
                        Switch::Off
                    },
                    protocol,
                    ask_below,
                    signals_per_action,
                    signal_choice,
                    teacher_policy,
                    contingency,
                    feedback_update,
                    representation,
                    learner: if q_robot {
                        LearnerKind::QRobot
                    } else {
                        LearnerKind::Tics
                    },
                    q_rate,
                    shaping_rate,
                    ties,
                    seed,
                }
            },
        )
}

fn run(config: &Config, domain: &Domain, engine: EngineKind, threads: usize) -> Experiment {
    let options = RunOptions {
        engine,
        threads,
        progress: None,
        cancel: None,
    };
    engine::run(config, domain, &options).expect("a valid configuration runs")
}

/// Runs `config` with the batch engine on one thread.
fn batch(config: &Config) -> (Domain, Experiment) {
    let domain = config.build_domain(None).expect("shipped domains build");
    let experiment = run(config, &domain, EngineKind::Batch, 1);
    (domain, experiment)
}

// ---------------------------------------------------------------------------------------
// Engines
// ---------------------------------------------------------------------------------------

#[test]
fn batch_equals_reference_bit_for_bit_on_any_thread_count() {
    check(ENGINE_CASES, configs(), |config| {
        prop_assert!(config.validate().is_ok(), "{:?}", config.validate());
        let domain = config.build_domain(None).unwrap();
        let reference = run(&config, &domain, EngineKind::Reference, 1);
        for threads in 1..=3 {
            let batch = run(&config, &domain, EngineKind::Batch, threads);
            prop_assert_eq!(batch.sessions.len(), config.sessions as usize);
            // `SessionResult`'s equality covers every field: the index, each criterion's
            // convergence (episode, steps, feedback) and the four totals.
            for (r, b) in reference.sessions.iter().zip(&batch.sessions) {
                prop_assert_eq!(r, b, "batch on {} threads", threads);
            }
            prop_assert_eq!(&reference.curves, &batch.curves, "{} threads", threads);
            prop_assert_eq!(reference.session_steps, batch.session_steps);
        }
        let spread = run(&config, &domain, EngineKind::Reference, 3);
        prop_assert_eq!(
            &reference.sessions,
            &spread.sessions,
            "reference, 3 threads"
        );
        prop_assert_eq!(&reference.curves, &spread.curves);
        Ok(())
    });
}

#[test]
fn episodes_steps_and_signals_stay_within_their_bounds() {
    check(ENGINE_CASES, configs(), |config| {
        let (_, experiment) = batch(&config);
        for (e, point) in experiment.curves.curves().iter().enumerate() {
            prop_assert_eq!(point.sessions, u64::from(config.sessions), "episode {}", e);
            prop_assert!(
                point.min >= 1.0,
                "episode {e}: an episode of {} steps",
                point.min
            );
            prop_assert!(
                point.max <= f64::from(config.max_steps),
                "episode {e}: {} steps beyond max-steps {}",
                point.max,
                config.max_steps
            );
        }
        let bound = u64::from(config.episodes) * u64::from(config.max_steps);
        let mut steps = 0;
        for s in &experiment.sessions {
            steps += s.steps_total;
            prop_assert!(s.steps_total <= bound, "{} > {bound}", s.steps_total);
            prop_assert!(s.steps_total >= u64::from(config.episodes));
            prop_assert!(s.episodes_cut <= config.episodes);
            // At most one feedback and one instruction per step.
            prop_assert!(s.feedback_total <= s.steps_total);
            prop_assert!(s.instructions_total <= s.steps_total);
            if !config.model.fb {
                prop_assert_eq!(s.feedback_total, 0, "feedback for {}", config.model);
            }
            if config.model.interpretation.is_none() {
                prop_assert_eq!(s.instructions_total, 0, "instructions for {}", config.model);
            }
            for c in s.convergence.iter().flatten() {
                prop_assert!(c.steps <= s.steps_total, "{c:?} vs {}", s.steps_total);
                prop_assert!(c.feedback <= s.feedback_total, "{c:?}");
                prop_assert!(c.episode < config.episodes, "{c:?}");
            }
        }
        prop_assert_eq!(steps, experiment.session_steps);
        Ok(())
    });
}

/// The states reachable from the start states: through non-terminal steps only (the
/// states a step can be taken from, since a terminal step's successor is never stepped
/// from), or through every step.
fn reachable_states(domain: &Domain, through_terminal: bool) -> usize {
    let mut seen = vec![false; domain.n_states];
    let mut queue: VecDeque<u32> = VecDeque::new();
    for &s in &domain.starts {
        if !std::mem::replace(&mut seen[s as usize], true) {
            queue.push_back(s);
        }
    }
    while let Some(s) = queue.pop_front() {
        for a in 0..domain.n_actions {
            let sa = s as usize * domain.n_actions + a;
            let next = domain.next[sa];
            let goes_on = domain.outcome[sa] == Outcome::Continue;
            if goes_on && !std::mem::replace(&mut seen[next as usize], true) {
                queue.push_back(next);
            } else if !goes_on && through_terminal {
                seen[next as usize] = true;
            }
        }
    }
    seen.iter().filter(|&&x| x).count()
}

#[test]
fn reachability_is_computed_from_the_tables() {
    // Sorting (SPEC §2.1): of the 240 indexed states, 160 hold one of the 8 objects, and
    // 128 of those can be reached: with the object on z2 or in a hand (any hand positions,
    // 96), or just placed on z1 or z3 by the hand over that zone (32), which only the
    // episode's last step leads to.
    let sorting = tics::domain::sorting::build();
    assert_eq!(reachable_states(&sorting, true), 128);
    assert_eq!(reachable_states(&sorting, false), 96);
    // SPEC §2.2: a maze starts anywhere but on the goal, which only a terminal step enters.
    for (maze, free) in [
        (maze::standard().unwrap(), 43),
        (maze::simplified().unwrap(), 39),
    ] {
        assert_eq!(reachable_states(&maze, true), free);
        assert_eq!(reachable_states(&maze, false), free - 1);
    }
}

#[test]
fn ideal_instructions_come_at_most_once_per_reachable_state() {
    // Why the bound holds: with e_i = 0 every signal perceived in a state is the right one,
    // i(π_T*(s)), so after the first instruction in `s` the contingency model shows it there
    // for good, and the transparency protocol never instructs in `s` again. With p_i = 1
    // every state is instructable, so the teacher instructs exactly once in each state the
    // learner steps from: at most the states reachable from the start states through
    // non-terminal steps (96 for sorting, 42 and 38 for the two mazes).
    // Under transparency, and a teacher of one action per state: the opaque and asking
    // protocols, and an alternating teacher, instruct again (tests/variants.rs).
    let ideal = configs().prop_filter_map("models with PU or RU", |config| {
        config.model.interpretation.map(|_| Config {
            instruction_rate: 1.0,
            instruction_error: 0.0,
            protocol: Protocol::Transparent,
            teacher_policy: TeacherPolicy::Preferred,
            ..config
        })
    });
    let instructed = Cell::new(0u64);
    check(ENGINE_CASES, ideal, |config| {
        let (domain, experiment) = batch(&config);
        let bound = reachable_states(&domain, false) as u64;
        for s in &experiment.sessions {
            prop_assert!(
                s.instructions_total <= bound,
                "session {}: {} instructions, {bound} reachable states",
                s.session,
                s.instructions_total
            );
            // The first step of a session is always instructed: no signal is shown yet.
            prop_assert!(s.instructions_total >= 1);
            instructed.set(instructed.get() + s.instructions_total);
        }
        Ok(())
    });
    assert!(instructed.get() > 0);
}

#[test]
fn full_feedback_is_one_feedback_per_step() {
    let full = configs().prop_filter_map("models with FB", |config| {
        config.model.fb.then_some(Config {
            feedback_rate: 1.0,
            ..config
        })
    });
    check(ENGINE_CASES, full, |config| {
        let (_, experiment) = batch(&config);
        for s in &experiment.sessions {
            prop_assert_eq!(s.feedback_total, s.steps_total, "session {}", s.session);
        }
        // Per episode too: the mean feedback over sessions is the mean steps, to the bit
        // (both are an integer sum over the same session count).
        for point in experiment.curves.curves() {
            prop_assert_eq!(point.mean_feedback, point.mean, "episode {}", point.episode);
        }
        Ok(())
    });
}

/// The convergence episode by the trailing-mean rule, recomputed from the records: the first
/// episode `k` whose trailing window of up to `window` episodes averages at most `threshold`
/// steps.
fn first_trailing(records: &[EpisodeRecord], window: usize, threshold: u32) -> Option<usize> {
    (0..records.len()).find(|&k| {
        let part = &records[(k + 1).saturating_sub(window)..=k];
        let sum: u64 = part.iter().map(|r| u64::from(r.steps)).sum();
        sum <= u64::from(threshold) * part.len() as u64
    })
}

/// The convergence episode by the SPEC §5 rule, recomputed from the records: the first
/// episode that starts `window` consecutive episodes all meeting `met`.
fn first_window(
    records: &[EpisodeRecord],
    window: usize,
    met: impl Fn(&EpisodeRecord) -> bool,
) -> Option<usize> {
    (0..records.len())
        .filter(|&k| k + window <= records.len())
        .find(|&k| records[k..k + window].iter().all(&met))
}

#[test]
fn convergence_is_the_start_of_the_first_full_window() {
    let converged = Cell::new(0u32);
    let late = Cell::new(0u32);
    check(ENGINE_CASES, configs(), |config| {
        let (domain, experiment) = batch(&config);
        let episodes = engine::run_job(
            Job::new(&config, &domain).recording_episodes(),
            &RunOptions::new(EngineKind::Reference),
        )
        .unwrap();
        let window = config.stable_episodes as usize;
        for result in &experiment.sessions {
            let rows = &episodes.episodes[result.session as usize];
            let records: Vec<EpisodeRecord> = (0..rows.len()).map(|k| rows.record(k)).collect();
            prop_assert_eq!(records.len(), config.episodes as usize);
            // The recorded episodes are the session that the engine ran.
            let sum = |f: fn(&EpisodeRecord) -> u64| records.iter().map(f).sum::<u64>();
            prop_assert_eq!(sum(|r| u64::from(r.steps)), result.steps_total);
            prop_assert_eq!(sum(|r| u64::from(r.feedback)), result.feedback_total);
            prop_assert_eq!(
                sum(|r| u64::from(r.instructions)),
                result.instructions_total
            );
            let cut = records.iter().filter(|r| r.outcome == Outcome::Cut).count();
            prop_assert_eq!(cut as u32, result.episodes_cut);
            for r in &records {
                prop_assert!(r.steps >= 1 && r.steps <= config.max_steps, "{r:?}");
                prop_assert!(r.outcome != Outcome::Continue, "{r:?}");
                if r.outcome == Outcome::Cut {
                    prop_assert_eq!(r.steps, config.max_steps);
                }
            }

            let measure = Measure::new(&config, &domain);
            for (criterion, convergence) in measure.criteria.iter().zip(&result.convergence) {
                let met = |r: &EpisodeRecord| {
                    r.outcome == criterion.outcome && r.steps <= criterion.max_steps
                };
                let trailing = config.convergence == ConvergenceRule::TrailingMean;
                let expected = if trailing {
                    first_trailing(&records, window, criterion.max_steps)
                } else {
                    first_window(&records, window, met)
                };
                let got = convergence.map(|c| c.episode as usize);
                prop_assert_eq!(got, expected, "{} (window {})", criterion.name, window);
                let (Some(c), Some(k)) = (convergence, expected) else {
                    continue;
                };
                converged.set(converged.get() + 1);
                if !trailing {
                    prop_assert!(records[k..k + window].iter().all(met));
                }
                if k > 0 && !trailing {
                    late.set(late.get() + 1);
                    prop_assert!(
                        !met(&records[k - 1]),
                        "{}: episode k*−1 meets it",
                        criterion.name
                    );
                }
                let before = &records[..k];
                let steps: u64 = before.iter().map(|r| u64::from(r.steps)).sum();
                let feedback: u64 = before.iter().map(|r| u64::from(r.feedback)).sum();
                prop_assert_eq!(c.steps, steps, "steps to convergence");
                prop_assert_eq!(c.feedback, feedback, "feedback to convergence");
                prop_assert!(c.steps <= result.steps_total);
            }
        }
        Ok(())
    });
    // Not vacuous: sessions converged, some of them after their first episode.
    assert!(converged.get() > 50, "{} converged", converged.get());
    assert!(late.get() > 10, "{} converged late", late.get());
}

// ---------------------------------------------------------------------------------------
// Parsers
// ---------------------------------------------------------------------------------------

/// Text in the map grammar's own characters, in any order.
fn map_characters() -> impl Strategy<Value = String> {
    prop::collection::vec(
        prop::sample::select(vec!['#', '.', 'G', ' ', '\n', '\r', '\t', 'x']),
        0..160,
    )
    .prop_map(|chars| chars.into_iter().collect())
}

/// Grid-shaped maps, most of them one edit away from valid: walls and free cells, usually
/// one goal, rows joined by `\n` or `\r\n`, and sometimes a stray character, a ragged row or
/// trailing blanks.
fn map_grids() -> impl Strategy<Value = String> {
    (
        1usize..=10,
        1usize..=10,
        (prop::collection::vec(0u8..10, 100), 7u8..=10),
        (0usize..100, prop::sample::select(vec![0, 1, 1, 1, 1, 2])),
        (any::<bool>(), any::<bool>(), 0usize..6),
        (
            0usize..600,
            prop::sample::select(vec!['x', ' ', '\r', 'G', '\n', '#', '.']),
        ),
    )
        .prop_map(
            |(rows, cols, (cells, open), (goal, goals), (crlf, trailing, blanks), (at, stray))| {
                // A cell is free with probability `open`/10, 70 % to all of them.
                let mut cells: Vec<char> = cells[..rows * cols]
                    .iter()
                    .map(|&c| if c < open { '.' } else { '#' })
                    .collect();
                for g in 0..goals {
                    let spot = (goal + 37 * g) % cells.len();
                    cells[spot] = 'G';
                }
                let mut text = String::new();
                for row in cells.chunks(cols) {
                    text.extend(row);
                    text.push_str(if crlf { "\r\n" } else { "\n" });
                }
                if !trailing {
                    text.pop();
                }
                text.push_str(&" \n".repeat(blanks));
                if at < text.len() {
                    text.insert(at, stray);
                }
                text
            },
        )
}

/// A map that parses is a domain both engines can step: tables in range, every start able
/// to reach the goal, and a short run of each engine finishes.
fn check_parsed_map(text: &str) -> Result<(), TestCaseError> {
    let Ok(domain) = maze::parse("fuzz.map", text) else {
        return Ok(());
    };
    let pairs = domain.n_states * domain.n_actions;
    prop_assert_eq!(domain.n_actions, 4);
    prop_assert_eq!(domain.next.len(), pairs);
    prop_assert!(domain.next.iter().all(|&s| (s as usize) < domain.n_states));
    prop_assert!(!domain.starts.is_empty());
    prop_assert!(domain
        .starts
        .iter()
        .all(|&s| domain.distance[s as usize] != u32::MAX));
    prop_assert!(domain.horizon() >= 1);
    let config = Config {
        domain: DomainKind::Maze,
        model: "RL+FB+RU".parse().unwrap(),
        sessions: 3,
        episodes: 3,
        max_steps: 20,
        stable_episodes: 1,
        ..Config::default()
    };
    let reference = run(&config, &domain, EngineKind::Reference, 1);
    let batch = run(&config, &domain, EngineKind::Batch, 1);
    prop_assert_eq!(reference.sessions, batch.sessions);
    Ok(())
}

#[test]
fn the_map_parser_never_panics_on_arbitrary_text() {
    check(PARSER_CASES, any::<String>(), |text| {
        check_parsed_map(&text)
    });
}

#[test]
fn the_map_parser_never_panics_on_its_own_characters() {
    check(PARSER_CASES, map_characters(), |text| {
        check_parsed_map(&text)
    });
}

#[test]
fn the_map_parser_never_panics_on_near_valid_grids() {
    let parsed = Cell::new(0u32);
    check(PARSER_CASES, map_grids(), |text| {
        parsed.set(parsed.get() + u32::from(maze::parse("fuzz.map", &text).is_ok()));
        check_parsed_map(&text)
    });
    // Not vacuous: some of the grids are maps, and were stepped.
    assert!(parsed.get() > 20, "{} parsed", parsed.get());
}

/// Values a sweep key might be given, well- and ill-typed.
const SWEEP_VALUES: &[&str] = &[
    "\"sorting\"",
    "\"maze\"",
    "\"maze-simplified\"",
    "[\"sorting\", \"maze\"]",
    "\"FB+PU\"",
    "\"RL\"",
    "[\"RL\", \"RL+FB+RU\"]",
    "\"PU+FB\"",
    "\"im-only\"",
    "\"arbitrate\"",
    "\"good.map\"",
    "\"bad.map\"",
    "\"missing.map\"",
    "\"\"",
    "0",
    "1",
    "2",
    "-1",
    "3",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "0x10",
    "0.5",
    "1.5",
    "-0.0",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "[1, 0.5]",
    "[0, 0.3, 1]",
    "[]",
    "[[1]]",
    "{ a = 1 }",
    "true",
    "1979-05-27",
    "\"x y\"",
    "\"..\"",
];

/// Keys of a sweep file: its own, the configuration's, and near misses.
const SWEEP_KEYS: &[&str] = &[
    "name",
    "seed",
    "domain",
    "map",
    "model",
    "decision",
    "sessions",
    "episodes",
    "max-steps",
    "instruction-rate",
    "instruction-error",
    "feedback-rate",
    "feedback-error",
    "gamma",
    "alpha",
    "beta",
    "epsilon",
    "epsilon-decay",
    "stable-episodes",
    "max_steps",
    "defaults",
    "experiment",
    "bogus",
    "\"quoted key\"",
    "a.b",
];

/// A line of a sweep file: a header, a `key = value`, or a fragment of TOML syntax.
fn sweep_lines() -> impl Strategy<Value = String> {
    let header = prop::sample::select(vec![
        "[defaults]",
        "[[experiment]]",
        "[experiment]",
        "[[defaults]]",
        "[other]",
        "[[experiment.sub]]",
    ])
    .prop_map(str::to_string);
    let pair = (
        prop::sample::select(SWEEP_KEYS.to_vec()),
        prop::sample::select(SWEEP_VALUES.to_vec()),
    )
        .prop_map(|(k, v)| format!("{k} = {v}"));
    let named = prop::sample::select(vec!["a", "b", "a b", "..", "ok.1"])
        .prop_map(|n| format!("name = \"{n}\""));
    let junk = prop::sample::select(vec![
        "",
        "# a comment",
        "=",
        "\"",
        "[",
        "]]",
        "name =",
        "= 1",
        "\u{feff}",
        "\t",
    ])
    .prop_map(str::to_string);
    prop_oneof![2 => header, 6 => pair, 2 => named, 1 => junk, 1 => ".{0,12}"]
}

/// Keys with values they accept (`map` only goes with `domain = "maze"`).
const SWEEP_GOOD_PAIRS: &[&str] = &[
    "domain = \"sorting\"",
    "domain = [\"sorting\", \"maze-simplified\"]",
    "domain = \"maze\"\nmap = \"good.map\"",
    "model = \"FB+PU\"",
    "model = [\"RL\", \"RL+FB+RU\"]",
    "decision = \"im-only\"",
    "sessions = 3",
    "episodes = 50",
    "max-steps = 100",
    "stable-episodes = 10",
    "instruction-rate = [1, 0.5]",
    "instruction-error = 0.2",
    "feedback-rate = 0.7",
    "feedback-error = [0, 0.1]",
    "gamma = 0.5",
    "alpha = 0.2",
    "beta = 0.3",
    "epsilon = 0",
    "epsilon-decay = 0.01",
];

/// Sweep files shaped like real ones: a head, `[defaults]` and `[[experiment]]` blocks of
/// mostly well-formed keys, and now and then a line from [`sweep_lines`].
fn structured_sweeps() -> impl Strategy<Value = String> {
    let pair = prop_oneof![
        6 => prop::sample::select(SWEEP_GOOD_PAIRS.to_vec()).prop_map(str::to_string),
        1 => sweep_lines(),
    ];
    let block = (
        prop::bool::weighted(0.7),
        prop::bool::weighted(0.9),
        prop::collection::vec(pair, 0..4),
    );
    prop::collection::vec(block, 1..4).prop_map(|blocks| {
        let mut text = "name = \"fuzz\"\nseed = 7\n".to_string();
        for (index, (experiment, named, pairs)) in blocks.into_iter().enumerate() {
            if experiment {
                text.push_str("[[experiment]]\n");
                if named {
                    text.push_str(&format!("name = \"e{index}\"\n"));
                }
            } else {
                text.push_str("[defaults]\n");
            }
            for pair in pairs {
                text.push_str(&pair);
                text.push('\n');
            }
        }
        text
    })
}

/// Sweep files assembled from [`sweep_lines`], half of them with a valid head, so that
/// parsing gets past `name` and `seed` to the experiments.
fn sweep_texts() -> impl Strategy<Value = String> {
    (any::<bool>(), prop::collection::vec(sweep_lines(), 0..20)).prop_map(|(head, lines)| {
        let mut text = if head {
            "name = \"fuzz\"\nseed = 1\n".to_string()
        } else {
            String::new()
        };
        text.push_str(&lines.join("\n"));
        text
    })
}

#[test]
fn the_sweep_parser_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("good.map"), maze::SIMPLIFIED).unwrap();
    std::fs::write(dir.path().join("bad.map"), "#G.#\n#..\n").unwrap();
    let parsed = Cell::new(0u32);
    let texts = prop_oneof![
        1 => any::<String>(),
        2 => sweep_texts(),
        2 => structured_sweeps(),
    ];
    check(PARSER_CASES * 2, texts, |text| {
        if let Ok(sweep) = tics::shell::sweep::parse("fuzz.toml", &text, dir.path()) {
            parsed.set(parsed.get() + 1);
            // What parses is runnable: every point validates and builds its domain.
            for point in &sweep.points {
                prop_assert!(point.config.validate().is_ok(), "{:?}", point.config);
                prop_assert!(tics::shell::maps::load_domain(&point.config).is_ok());
            }
        }
        Ok(())
    });
    // Not vacuous: some of the assembled files are sweeps.
    assert!(parsed.get() > 50, "{} parsed", parsed.get());
}
