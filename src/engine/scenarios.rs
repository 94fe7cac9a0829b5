//! Engine-level scenarios: the step's rules checked inside a real session, step by step,
//! where the components' own tests only check their arithmetic.
//!
//! * RU's pending update order (SPEC §4.3),
//! * the Shaping Component's choice as the engine makes it (SPEC §4.4),
//! * the transparency protocol's instruction counts (SPEC §3),
//! * the variants' instructions: asking by the decision confidence, several signals per
//!   action, the alternating teacher (`crate::teacher`).
//!
//! Each drives a [`Session`] through the engine's own phases — `Session::observe` (phase 1)
//! then `reference::step_observed` (phases 2 to 6) — and compares the tables before and
//! after each phase with what the SPEC says must change. The batch engine runs the same
//! phases and is held to the reference bit for bit by `tests/engines.rs` and
//! `tests/properties.rs`.

use std::collections::HashMap;

use super::episodes::Off;
use super::reference::step_observed;
use super::{Plan, Progress, Session};
use crate::config::{Config, Decision, Model};
use crate::domain::{Domain, Outcome};
use crate::learner::contingency::NO_SIGNAL;
use crate::learner::instruction::Pending;
use crate::learner::with_learner;
use crate::measure::CurveAccumulator;
use crate::rng::{below, Stream};

fn config(model: &str) -> Config {
    Config {
        model: model.parse::<Model>().expect("one of the nine models"),
        sessions: 1,
        stable_episodes: 1,
        ..Config::default()
    }
}

/// The one entry of `after` that differs from `before`, if exactly one does.
fn changed(before: &[f32], after: &[f32]) -> Vec<usize> {
    (0..before.len())
        .filter(|&k| before[k].to_bits() != after[k].to_bits())
        .collect()
}

/// `a` and `b` equal up to the rounding of a few `f32` operations on values near `scale`.
fn close(a: f32, b: f32, scale: f32) -> bool {
    (a - b).abs() <= 8.0 * f32::EPSILON * scale.abs().max(1.0)
}

/// The action phase 3 took in `s`, read from the task model's update: with feedback on
/// every pair (`p_f = 1`), `p(s_t, a_t)` and no other entry changes.
fn action_taken(before: &[f32], after: &[f32], s: usize, n: usize) -> u8 {
    let moved = changed(before, after);
    assert_eq!(
        moved.len(),
        1,
        "one task-model entry changes per step: {moved:?}"
    );
    assert_eq!(moved[0] / n, s, "the task-model update is at s_t");
    (moved[0] % n) as u8
}

// ---------------------------------------------------------------------------------------
// RU's pending update (SPEC §4.3)
// ---------------------------------------------------------------------------------------

/// What RU's update for step `(i, a, r_I)` with successor signal `j` (`None`: terminal)
/// must make of `V_I(i)` and `p_I(i, a)`, from the tables as they were before it.
fn ru_expected(
    v: &[f32],
    p: &[f32],
    n: usize,
    step: Pending,
    j: Option<u8>,
    plan: &Plan,
) -> (f32, f32) {
    let i = step.signal as usize;
    let v_j = j.map_or(0.0, |j| v[j as usize]);
    let delta = step.reward + plan.params.gamma * v_j - v[i];
    (
        v[i] + plan.params.alpha * delta,
        p[i * n + step.action as usize] + plan.params.beta * delta,
    )
}

/// Checks that `V_I` and `p_I` went from `(v0, p0)` to `(v1, p1)` by exactly RU's update
/// for `step` with successor `j`, or not at all when `update` is `None`.
#[allow(clippy::too_many_arguments)]
fn assert_ru(
    what: &str,
    plan: &Plan,
    n: usize,
    (v0, p0): (&[f32], &[f32]),
    (v1, p1): (&[f32], &[f32]),
    update: Option<(Pending, Option<u8>)>,
) {
    let (dv, dp) = (changed(v0, v1), changed(p0, p1));
    let Some((step, j)) = update else {
        assert!(
            dv.is_empty() && dp.is_empty(),
            "{what}: no RU update, yet {dv:?} {dp:?} changed"
        );
        return;
    };
    let (v, p) = ru_expected(v0, p0, n, step, j, plan);
    let (i, ia) = (
        step.signal as usize,
        step.signal as usize * n + step.action as usize,
    );
    // An update whose δ is 0 changes nothing; otherwise it changes only V_I(i), p_I(i, a).
    assert!(
        dv.iter().all(|&k| k == i),
        "{what}: V_I changed at {dv:?}, not at i = {i}"
    );
    assert!(
        dp.iter().all(|&k| k == ia),
        "{what}: p_I changed at {dp:?}, not at (i, a) = {ia}"
    );
    assert!(
        close(v1[i], v, v0[i]),
        "{what}: V_I(i) = {}, expected {v}; {step:?} j={j:?} v0={v0:?}",
        v1[i]
    );
    assert!(
        close(p1[ia], p, p0[ia]),
        "{what}: p_I(i, a) = {}, expected {p}",
        p1[ia]
    );
}

/// Runs one RU session step by step and checks every phase's effect on `V_I` and `p_I`;
/// returns how often each case of the rule came up.
fn ru_session(model: &str, domain: &Domain, index: u32) -> HashMap<&'static str, u32> {
    let config = Config {
        // Sparse and erroneous instructions, so that signals go missing and a state's shown
        // signal changes when it is instructed; short episodes, so that some are cut.
        instruction_rate: 0.5,
        instruction_error: 0.3,
        episodes: 60,
        max_steps: 25,
        ..config(model)
    };
    let plan = Plan::new(&config, domain);
    let n = domain.n_actions;
    let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
    let mut session = Session::new(&plan);
    session.begin(&plan, index);
    let mut seen: HashMap<&'static str, u32> = HashMap::new();
    let mut count = |case| *seen.entry(case).or_default() += 1;
    loop {
        // Phase 1 of step t+1: the teacher, the contingency model, then step t's pending
        // update with j = i*(s_{t+1}) as it reads after this step's contingency update.
        let s = session.state as usize;
        let (v0, p0) = (session.v_signal.clone(), session.p_signal.clone());
        let shown_before = session.shown[s];
        let pending = session.pending;
        let shown = with_learner!(plan.model, L => session.observe::<L>(&plan));
        assert_eq!(session.pending, None, "phase 1 resolves the pending update");
        let update = match pending {
            None => None,
            Some(_) if shown == NO_SIGNAL => {
                count("successor without signal: dropped");
                None
            }
            Some(step) => {
                count(if shown == shown_before {
                    "resolved"
                } else {
                    "resolved with the signal this step's instruction made"
                });
                Some((step, Some(shown)))
            }
        };
        let (v1, p1) = (session.v_signal.clone(), session.p_signal.clone());
        assert_ru("phase 1", &plan, n, (&v0, &p0), (&v1, &p1), update);

        // Phases 2 to 6 of step t+1: a terminal step updates at once with V_I(j) = 0, a cut
        // one with the signal its last state shows; any other step leaves its update pending.
        let (p_task, shown_all) = (session.p.clone(), session.shown.clone());
        let progress = with_learner!(plan.model, L => step_observed::<L, Off>(&plan, &mut session, shown, &mut curves));
        let action = action_taken(&p_task, &session.p, s, n);
        let sa = s * n + action as usize;
        let feedback = if action == domain.teacher[s] {
            1.0
        } else {
            -1.0
        };
        let reward = if plan.model.rl {
            domain.reward[sa]
        } else {
            0.0
        } + feedback;
        let step = Pending {
            signal: shown,
            action,
            reward,
        };
        let signalled = shown != NO_SIGNAL;
        let (v2, p2) = (session.v_signal.clone(), session.p_signal.clone());
        let update = match progress {
            Progress::Running => {
                assert_eq!(session.state, domain.next[sa]);
                if signalled {
                    assert_eq!(session.pending, Some(step), "step t's update waits");
                    count("pending");
                } else {
                    assert_eq!(session.pending, None, "no signal at s_t: no update");
                    count("no signal at s_t");
                }
                None
            }
            Progress::EpisodeEnded(record) | Progress::Finished(record) => {
                assert_eq!(session.pending, None);
                if !signalled {
                    None
                } else if record.outcome != Outcome::Cut {
                    count("terminal");
                    Some((step, None))
                } else {
                    let j = shown_all[domain.next[sa] as usize];
                    count(if j == NO_SIGNAL {
                        "cut, successor without signal"
                    } else {
                        "cut"
                    });
                    (j != NO_SIGNAL).then_some((step, Some(j)))
                }
            }
        };
        let what = format!("phases 2 to 6 of {progress:?}, s={s} a={action}");
        assert_ru(&what, &plan, n, (&v1, &p1), (&v2, &p2), update);
        if matches!(progress, Progress::Finished(_)) {
            return seen;
        }
    }
}

#[test]
fn ru_updates_each_step_once_the_next_signal_is_known() {
    for (model, domain) in [
        ("FB+RU", crate::domain::sorting::build()),
        ("RL+FB+RU", crate::domain::sorting::build()),
        ("RL+FB+RU", crate::domain::maze::standard().unwrap()),
    ] {
        let mut seen: HashMap<&str, u32> = HashMap::new();
        for index in 0..4 {
            for (case, k) in ru_session(model, &domain, index) {
                *seen.entry(case).or_default() += k;
            }
        }
        // Every case of the rule came up, so each was checked.
        for case in [
            "resolved",
            "resolved with the signal this step's instruction made",
            "successor without signal: dropped",
            "pending",
            "no signal at s_t",
        ] {
            assert!(
                seen.get(case) > Some(&0),
                "{model} on {}: no `{case}` in {seen:?}",
                domain.name
            );
        }
        let ends = ["terminal", "cut"];
        assert!(
            ends.iter().all(|case| seen.get(case) > Some(&0)),
            "{model} on {}: {seen:?}",
            domain.name
        );
    }
}

// ---------------------------------------------------------------------------------------
// Arbitration (SPEC §4.4)
// ---------------------------------------------------------------------------------------

/// `κ = top1(π) − top2(π)` with `π = softmax(prefs)`, in `f64`, by the textbook formula.
fn kappa(prefs: &[f32]) -> f64 {
    let z: f64 = prefs.iter().map(|&p| f64::from(p).exp()).sum();
    let mut pi: Vec<f64> = prefs.iter().map(|&p| f64::from(p).exp() / z).collect();
    pi.sort_by(|a, b| b.total_cmp(a));
    pi[0] - pi[1]
}

fn argmax(prefs: &[f32]) -> u8 {
    let best = prefs.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    prefs.iter().position(|&p| p == best).unwrap() as u8
}

/// Preferences in `[-3, 3)` with a single largest one.
fn random_row(stream: &mut Stream, n: usize) -> Vec<f32> {
    loop {
        let row: Vec<f32> = (0..n)
            .map(|_| below(stream.draw(), 6000) as f32 / 1000.0 - 3.0)
            .collect();
        let best = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        if row.iter().filter(|&&p| p == best).count() == 1 {
            return row;
        }
    }
}

/// Sets random task and instruction rows and takes one step of a session with ε = 0 from
/// state `s`; returns (the action taken, the task model's row, the shown signal's row or
/// `None` when no signal is shown).
fn step_from(
    plan: &Plan,
    session: &mut Session,
    s: u32,
    stream: &mut Stream,
) -> (u8, Vec<f32>, Option<Vec<f32>>) {
    let n = plan.domain.n_actions;
    session.state = s;
    session.learner = plan.domain.learner_state[s as usize];
    let task = random_row(stream, n);
    session.p[s as usize * n..][..n].copy_from_slice(&task);
    for i in 0..n {
        let row = random_row(stream, n);
        session.p_signal[i * n..][..n].copy_from_slice(&row);
    }
    let shown = with_learner!(plan.model, L => session.observe::<L>(plan));
    let signal = (shown != NO_SIGNAL).then(|| session.p_signal[shown as usize * n..][..n].to_vec());
    let before = session.p.clone();
    let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
    with_learner!(plan.model, L => step_observed::<L, Off>(plan, session, shown, &mut curves));
    (
        action_taken(&before, &session.p, s as usize, n),
        task,
        signal,
    )
}

#[test]
fn the_more_confident_model_acts() {
    let domain = crate::domain::sorting::build();
    let greedy = Config {
        epsilon: 0.0,
        episodes: 1000,
        ..config("FB+PU")
    };
    let mut stream = Stream::for_session(2026, 0);
    let mut by = [0u32; 2];
    for decision in [Decision::Arbitrate, Decision::ImOnly] {
        for rate in [1.0, 0.0] {
            let config = Config {
                decision,
                instruction_rate: rate,
                ..greedy.clone()
            };
            let plan = Plan::new(&config, &domain);
            let mut session = Session::new(&plan);
            session.begin(&plan, 0);
            for trial in 0..400 {
                let s = domain.starts[trial % domain.starts.len()];
                let (action, task, signal) = step_from(&plan, &mut session, s, &mut stream);
                let what = format!(
                    "{decision} p_i={rate}, trial {trial}: task {task:?}, signal {signal:?}"
                );
                let Some(signal) = signal else {
                    assert_eq!(rate, 0.0, "{what}: p_i = 1 always shows a signal");
                    assert_eq!(
                        action,
                        argmax(&task),
                        "{what}: no signal, the task model acts"
                    );
                    by[0] += 1;
                    continue;
                };
                if decision == Decision::ImOnly {
                    assert_eq!(action, argmax(&signal), "{what}: im-only, the IM acts");
                    by[1] += 1;
                    continue;
                }
                let (k_task, k_im) = (kappa(&task), kappa(&signal));
                if (k_task - k_im).abs() < 1e-4 {
                    continue; // too close to call in f32
                }
                let im_acts = k_task < k_im;
                let want = if im_acts {
                    argmax(&signal)
                } else {
                    argmax(&task)
                };
                assert_eq!(action, want, "{what}: κ_task {k_task}, κ_IM {k_im}");
                by[usize::from(im_acts)] += 1;
            }
        }
    }
    // Both models were seen acting, many times each.
    assert!(by[0] > 300 && by[1] > 300, "{by:?}");
}

// ---------------------------------------------------------------------------------------
// The transparency protocol (SPEC §3)
// ---------------------------------------------------------------------------------------

/// Runs one session step by step; checks that the teacher instructs exactly where the
/// protocol lets it (an instructable state whose contingency model shows nothing or the
/// wrong signal), and returns the instructions given per state stepped from.
fn instructions_per_state(config: &Config, domain: &Domain, index: u32) -> HashMap<u32, u32> {
    let plan = Plan::new(config, domain);
    let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
    let mut session = Session::new(&plan);
    session.begin(&plan, index);
    let n = domain.n_actions;
    let mut given: HashMap<u32, u32> = HashMap::new();
    let mut total = 0u64;
    loop {
        let s = session.state;
        let right = session.teacher.signal_of[domain.teacher[s as usize] as usize];
        let shown = session.shown[s as usize];
        let perceived: u32 = session.counts[s as usize * n..][..n].iter().sum();
        let shown_now = with_learner!(plan.model, L => session.observe::<L>(&plan));
        let instructed = session.counts[s as usize * n..][..n].iter().sum::<u32>() - perceived;
        let allowed = session.teacher.instructable[s as usize] && shown != right;
        assert_eq!(
            instructed,
            u32::from(allowed),
            "state {s}: shown {shown}, right {right}, instructable {}",
            session.teacher.instructable[s as usize]
        );
        if config.instruction_error == 0.0 && instructed == 1 {
            assert_eq!(
                shown_now, right,
                "an error-free instruction shows the right signal"
            );
        }
        *given.entry(s).or_default() += instructed;
        total += u64::from(instructed);
        if let Progress::Finished(_) = with_learner!(plan.model, L => step_observed::<L, Off>(&plan, &mut session, shown_now, &mut curves))
        {
            assert_eq!(
                session.result(&plan).instructions_total,
                total,
                "the session counts them all"
            );
            return given;
        }
    }
}

#[test]
fn the_teacher_instructs_only_where_the_contingency_model_is_wrong() {
    let domain = crate::domain::maze::standard().unwrap();
    let base = Config {
        episodes: 40,
        max_steps: 60,
        ..config("FB+PU")
    };
    let with = |p_i, e_i| Config {
        instruction_rate: p_i,
        instruction_error: e_i,
        ..base.clone()
    };
    for index in 0..3 {
        // p_i = 1, e_i = 0: once in every state stepped from, never again.
        let ideal = instructions_per_state(&with(1.0, 0.0), &domain, index);
        assert!(ideal.values().all(|&k| k == 1), "{ideal:?}");
        assert!(ideal.len() > 20, "{} states stepped from", ideal.len());
        // e_i > 0: a wrong signal is shown until the right one outnumbers it, and the
        // teacher instructs again meanwhile.
        let noisy = instructions_per_state(&with(1.0, 0.5), &domain, index);
        assert!(noisy.values().any(|&k| k > 1), "{noisy:?}");
        // p_i = 0: never.
        let never = instructions_per_state(&with(0.0, 0.0), &domain, index);
        assert!(never.values().all(|&k| k == 0), "{never:?}");
        // Sparse: once in each instructable state stepped from (the check inside keeps
        // the teacher to that subset), and never in the others.
        let sparse = instructions_per_state(&with(0.5, 0.0), &domain, index);
        let instructed = sparse.values().filter(|&&k| k == 1).count();
        assert!(sparse.values().all(|&k| k <= 1), "{sparse:?}");
        assert!(instructed > 0 && instructed < sparse.len(), "{sparse:?}");
    }
}

// ---------------------------------------------------------------------------------------
// The teacher and learner variants (SPEC §9, `crate::teacher`)
// ---------------------------------------------------------------------------------------

/// What the teacher gave at each step of one session, stepped through the engine's phases:
/// per step, the state and the signal perceived (if any), with the decision confidence the
/// learner had before it.
struct Given {
    state: u32,
    signal: Option<u8>,
    confidence: f32,
}

fn given_per_step(config: &Config, domain: &Domain, index: u32) -> (Vec<Given>, Session) {
    use crate::learner::shaping::{confidence, decision_confidence};
    let plan = Plan::new(config, domain);
    let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
    let mut session = Session::new(&plan);
    session.begin(&plan, index);
    let n = domain.n_actions;
    let k = session.teacher.n_signals();
    let mut steps = Vec::new();
    loop {
        let s = session.state as usize;
        let before = session.counts[s * k..][..k].to_vec();
        let shown = session.shown[s];
        let kappa_task = confidence(&session.p[s * n..][..n]);
        let kappa = if shown == NO_SIGNAL {
            kappa_task
        } else {
            let kappa_im = confidence(&session.p_signal[shown as usize * n..][..n]);
            decision_confidence(plan.im_only, true, kappa_task, kappa_im)
        };
        let shown_now = with_learner!(plan.model, L => session.observe::<L>(&plan));
        let signal = (0..k)
            .find(|&i| session.counts[s * k + i] != before[i])
            .map(|i| i as u8);
        steps.push(Given {
            state: s as u32,
            signal,
            confidence: kappa,
        });
        if let Progress::Finished(_) = with_learner!(plan.model, L => step_observed::<L, Off>(&plan, &mut session, shown_now, &mut curves))
        {
            return (steps, session);
        }
    }
}

#[test]
fn an_asking_learner_is_answered_exactly_when_its_decision_confidence_is_low() {
    let domain = crate::domain::maze::standard().unwrap();
    for (model, decision) in [
        ("RL+PU", Decision::Arbitrate),
        ("FB+PU", Decision::ImOnly),
        ("RL+FB+RU", Decision::Arbitrate),
    ] {
        let config = Config {
            protocol: crate::config::Protocol::Ask,
            ask_below: 0.25,
            decision,
            episodes: 30,
            max_steps: 80,
            ..config(model)
        };
        let (steps, _) = given_per_step(&config, &domain, 1);
        for (t, step) in steps.iter().enumerate() {
            assert_eq!(
                step.signal.is_some(),
                step.confidence < 0.25,
                "{model} step {t}: κ = {}",
                step.confidence
            );
        }
        let asked = steps.iter().filter(|s| s.signal.is_some()).count();
        assert!(
            asked > 0 && asked < steps.len(),
            "{model}: {asked} of {}",
            steps.len()
        );
    }
}

#[test]
fn several_signals_each_mean_their_action_and_a_favourite_is_one_per_state() {
    use crate::config::{Protocol, SignalChoice};
    let domain = crate::domain::sorting::build();
    for choice in [SignalChoice::Uniform, SignalChoice::Favourite] {
        // Opaque, so that the teacher instructs at every step and its choices show.
        let config = Config {
            protocol: Protocol::Opaque,
            signals_per_action: 3,
            signal_choice: choice,
            episodes: 40,
            ..config("FB+PU")
        };
        let (steps, session) = given_per_step(&config, &domain, 2);
        let mut per_state: HashMap<u32, std::collections::HashSet<u8>> = HashMap::new();
        for step in &steps {
            let signal = step.signal.expect("opaque, p_i = 1: every step");
            assert_eq!(
                session.teacher.action_of[signal as usize], domain.teacher[step.state as usize],
                "a signal of the preferred action"
            );
            per_state.entry(step.state).or_default().insert(signal);
        }
        let most = per_state
            .values()
            .map(|signals| signals.len())
            .max()
            .unwrap();
        match choice {
            SignalChoice::Favourite => assert_eq!(most, 1, "one signal per state"),
            SignalChoice::Uniform => assert_eq!(most, 3, "all three in some state"),
        }
    }
}

#[test]
fn an_alternating_teacher_instructs_only_optimal_actions_and_several_of_them() {
    use crate::config::{Protocol, TeacherPolicy};
    let domain = crate::domain::maze::standard().unwrap();
    let config = Config {
        protocol: Protocol::Opaque,
        teacher_policy: TeacherPolicy::AnyOptimal,
        episodes: 40,
        max_steps: 60,
        ..config("FB+PU")
    };
    let (steps, session) = given_per_step(&config, &domain, 0);
    let mut per_state: HashMap<u32, std::collections::HashSet<u8>> = HashMap::new();
    for step in &steps {
        let action = session.teacher.action_of[step.signal.expect("every step") as usize];
        assert_eq!(
            domain.optimal[step.state as usize] >> action & 1,
            1,
            "state {}: action {action} is not optimal",
            step.state
        );
        per_state.entry(step.state).or_default().insert(action);
    }
    // Where two actions are optimal, both are taught.
    let both = per_state
        .iter()
        .filter(|(&s, actions)| domain.optimal[s as usize].count_ones() > 1 && actions.len() > 1)
        .count();
    assert!(both > 3, "{per_state:?}");
    assert!(per_state.values().all(|actions| actions.len() <= 2));
}
