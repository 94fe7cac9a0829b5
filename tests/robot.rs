//! The robot experiment (SPEC §8): the domain `robot-sorting` and the learner `q-robot`.
//! The by-hand check of q-robot's update and shaping on one step is a unit test of the
//! reference engine (`src/engine/reference.rs`), which sees the session's tables.

use std::collections::HashSet;

use tics::config::{Config, DomainKind, LearnerKind, Representation};
use tics::domain::robot::{self, Place, State, OBJECTS, TAKE_PICTURE};
use tics::domain::{Domain, Outcome};
use tics::engine::{self, presentation_order, EngineKind, RunOptions};

fn robot_config(representation: Representation, learner: LearnerKind, model: &str) -> Config {
    Config {
        domain: DomainKind::RobotSorting,
        representation,
        learner,
        model: model.parse().unwrap(),
        sessions: 200,
        seed: 3,
        ..Config::default()
    }
}

#[test]
fn the_teacher_pictures_first_and_sorts_every_object_in_five_steps() {
    for representation in Representation::ALL.iter().copied() {
        let domain = robot::build(representation);
        assert_eq!(domain.starts.len(), 6);
        for &start in &domain.starts {
            let object = State::from_index(start);
            let mut s = start as usize;
            let mut steps = 0;
            loop {
                let a = domain.teacher[s] as usize;
                let pictured = State::from_index(s as u32).pictured;
                // Unpictured, the picture is the one optimal action.
                if !pictured {
                    assert_eq!(a, TAKE_PICTURE);
                    assert_eq!(domain.optimal[s], 1 << TAKE_PICTURE);
                }
                let sa = s * domain.n_actions + a;
                steps += 1;
                assert!(steps <= 5, "{object:?} takes more than 5 steps");
                if domain.outcome[sa] != Outcome::Continue {
                    assert_eq!(domain.outcome[sa], Outcome::Success, "{object:?}");
                    assert_eq!(State::from_index(domain.next[sa]).place, Place::Gone);
                    break;
                }
                s = domain.next[sa] as usize;
            }
            assert_eq!(steps, 5, "{object:?}");
            assert_eq!(domain.distance[start as usize], 5);
        }
        assert_eq!(domain.horizon(), 5);
    }
}

/// The learner state's view part, decoded: `(type, colour, size)`, `None` for Unknown.
fn view_of(
    learner: u32,
    representation: Representation,
) -> (Option<bool>, Option<u8>, Option<bool>) {
    match representation {
        Representation::Small => {
            let kind = learner % 3;
            ((kind < 2).then_some(kind == 1), None, None)
        }
        Representation::Large => {
            let view = learner % 36;
            let (kind, colour, size) = (view / 12, (view / 3) % 4, view % 3);
            (
                (kind < 2).then_some(kind == 1),
                (colour < 3).then_some(colour as u8),
                (size < 2).then_some(size == 1),
            )
        }
    }
}

#[test]
fn the_picture_reveals_exactly_the_objects_descriptor() {
    for (representation, n) in [(Representation::Small, 72), (Representation::Large, 864)] {
        let domain = robot::build(representation);
        assert_eq!(domain.n_learner_states, n);
        assert!(domain.learner_state.iter().all(|&o| (o as usize) < n));
        // Before the picture every object looks the same.
        let hidden: HashSet<u32> = domain
            .starts
            .iter()
            .map(|&s| domain.learner_state[s as usize])
            .collect();
        assert_eq!(hidden.len(), 1, "{representation}");
        let mut seen = HashSet::new();
        for &start in &domain.starts {
            let before = domain.learner_state[start as usize];
            assert_eq!(view_of(before, representation), (None, None, None));
            let pictured = domain.next[start as usize * domain.n_actions + TAKE_PICTURE];
            let after = domain.learner_state[pictured as usize];
            let (pattern, colour, small) = OBJECTS[State::from_index(start).object as usize];
            let want = match representation {
                Representation::Small => (Some(pattern), None, None),
                Representation::Large => (Some(pattern), Some(colour), Some(small)),
            };
            assert_eq!(view_of(after, representation), want);
            // Only the view changed: the hands and the location are the learner's as before.
            assert_eq!(after / (n as u32 / 24), before / (n as u32 / 24));
            seen.insert(after);
        }
        // The small view tells the two types apart, the large one all six objects.
        let distinct = match representation {
            Representation::Small => 2,
            Representation::Large => 6,
        };
        assert_eq!(seen.len(), distinct);
        // Every learner state of the small view is some environment state's.
        if representation == Representation::Small {
            let shown: HashSet<u32> = domain.learner_state.iter().copied().collect();
            assert_eq!(shown.len(), 72);
        }
    }
}

#[test]
fn each_object_is_presented_two_or_three_times_in_an_order_drawn_per_session() {
    for (representation, times) in [(Representation::Small, 2), (Representation::Large, 3)] {
        let config = robot_config(representation, LearnerKind::Tics, "FB+PU");
        let domain = config.build_domain(None).unwrap();
        assert_eq!(config.normalized().episodes, 6 * times);
        let mut orders = HashSet::new();
        for session in 0..50 {
            let order = presentation_order(&config, &domain, session);
            assert_eq!(order.len(), 6 * times as usize);
            for &start in &domain.starts {
                let count = order.iter().filter(|&&s| s == start).count();
                assert_eq!(count, times as usize, "session {session}");
            }
            assert_eq!(order, presentation_order(&config, &domain, session));
            orders.insert(order);
        }
        // 12!/2^6 ≈ 7.5·10^6 orders (18!/6^6 far more): 50 draws are almost surely distinct.
        assert!(orders.len() >= 49, "{}", orders.len());
    }
    let sorting = Config::default();
    assert!(presentation_order(&sorting, &sorting.build_domain(None).unwrap(), 0).is_empty());
}

#[test]
fn the_domain_fixes_the_episodes_and_refuses_others() {
    let small = robot_config(Representation::Small, LearnerKind::Tics, "FB");
    assert!(small.validate().is_ok());
    let options = RunOptions::new(EngineKind::Batch);
    let experiment = engine::run(&small, &small.build_domain(None).unwrap(), &options).unwrap();
    assert_eq!(experiment.curves.curves().len(), 12);
    assert!(experiment
        .sessions
        .iter()
        .all(|s| s.steps_total >= 12 && s.steps_total <= 12 * 1000));
    let explicit = Config {
        episodes: 18,
        ..robot_config(Representation::Large, LearnerKind::Tics, "FB")
    };
    assert!(explicit.validate().is_ok());
    let wrong = Config {
        episodes: 100,
        ..small.clone()
    };
    let message = wrong.validate().unwrap_err().to_string();
    assert!(
        message.contains("episodes") && message.contains("12"),
        "{message}"
    );
}

#[test]
fn q_robot_takes_fb_and_fb_ru_only() {
    for model in ["FB", "FB+RU"] {
        assert!(
            robot_config(Representation::Small, LearnerKind::QRobot, model)
                .validate()
                .is_ok()
        );
    }
    for model in ["RL", "FB+PU", "RL+FB+RU"] {
        let message = robot_config(Representation::Small, LearnerKind::QRobot, model)
            .validate()
            .unwrap_err()
            .to_string();
        assert!(message.contains("FB and FB+RU"), "{message}");
    }
}

/// Mean and standard error of the sessions' total steps.
fn steps_spread(config: &Config, domain: &Domain) -> (f64, f64) {
    let options = RunOptions::new(EngineKind::Batch);
    let experiment = engine::run(config, domain, &options).unwrap();
    let steps: Vec<f64> = experiment
        .sessions
        .iter()
        .map(|s| s.steps_total as f64)
        .collect();
    let n = steps.len() as f64;
    let mean = steps.iter().sum::<f64>() / n;
    let variance = steps.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (variance / n).sqrt())
}

#[test]
fn instructions_save_the_q_robot_steps_under_an_ideal_teacher() {
    for representation in Representation::ALL.iter().copied() {
        let fb = robot_config(representation, LearnerKind::QRobot, "FB");
        let domain = fb.build_domain(None).unwrap();
        let (fb_mean, fb_se) = steps_spread(&fb, &domain);
        let ru = robot_config(representation, LearnerKind::QRobot, "FB+RU");
        let (ru_mean, ru_se) = steps_spread(&ru, &domain);
        // Over 200 sessions each mean is within a few standard errors of its expectation; a
        // gap of 4 standard errors of the difference is not chance (p < 1e-4, normal
        // approximation, which the sum over a session's 12 or 18 episodes makes good).
        let gap = 4.0 * (fb_se * fb_se + ru_se * ru_se).sqrt();
        assert!(
            ru_mean + gap < fb_mean,
            "{representation}: FB+RU {ru_mean:.1} ± {ru_se:.1}, FB {fb_mean:.1} ± {fb_se:.1}"
        );
    }
}
