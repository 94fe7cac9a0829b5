//! The reference engine: one session at a time, in plain `f32` — the readable oracle the
//! batch engine is tested against, session for session and bit for bit.

use std::time::Instant;

use super::episodes::Recording;
use super::{Plan, Progress, Queue, Session, WorkerOutput};
use crate::learner::contingency::NO_SIGNAL;
use crate::learner::instruction::pu;
use crate::learner::q_robot::towards;
use crate::learner::shaping::{candidates, confidence, greedy_value, instruction_model_acts};
use crate::learner::task_model::{actor_change, critic, td_error};
use crate::learner::Learner;
use crate::measure::CurveAccumulator;

/// One step of one session (SPEC §4, phases as in [`crate::engine`]). A session that has
/// returned [`Progress::Finished`] must be begun again before it steps.
pub(crate) fn step<L: Learner, R: Recording>(
    plan: &Plan,
    session: &mut Session,
    curves: &mut CurveAccumulator,
) -> Progress {
    let shown = session.observe::<L>(plan);
    step_observed::<L, R>(plan, session, shown, curves)
}

/// Phases 2 to 6 of a step whose phase 1 showed `shown`.
pub(crate) fn step_observed<L: Learner, R: Recording>(
    plan: &Plan,
    session: &mut Session,
    shown: u8,
    curves: &mut CurveAccumulator,
) -> Progress {
    let n = plan.domain.n_actions;
    let o = session.learner as usize;
    let mixed = L::INSTRUCTED && session.mixed(plan, shown);
    let ties = if mixed {
        session.decide_mixed(plan)
    } else {
        unmixed::<L>(plan, session, shown).0
    };

    let action = session.act::<L>(plan, ties);
    let out = session.outcome::<L>(plan, n, action);
    let sa = o * n + action as usize;

    if L::Q {
        if out.feedback_given {
            let rate = plan.q_rate;
            session.p[sa] = towards(session.p[sa], out.feedback, rate);
            if L::RU && shown != NO_SIGNAL {
                let ia = shown as usize * n + action as usize;
                session.p_signal[ia] = towards(session.p_signal[ia], out.feedback, rate);
            }
        }
        return session.finish_step::<L, R>(plan, shown, &out, curves);
    }

    let delta = if L::RL {
        let continues = if out.outcome.is_terminal() { 0.0 } else { 1.0 };
        let delta = td_error(
            out.reward,
            session.v[out.next_learner as usize],
            session.v[o],
            continues,
            plan.params.gamma,
        );
        session.v[o] = critic(session.v[o], delta, plan.params.alpha);
        delta
    } else {
        0.0
    };
    if L::PU && mixed {
        session.fill_credit(shown);
    }
    let feedback = if L::FB && plan.coach && out.feedback_given {
        let mirror = if L::PU { shown } else { NO_SIGNAL };
        session.coach(plan, action, out.feedback, mirror, L::PU && mixed)
    } else {
        out.feedback
    };
    let change = actor_change(delta, feedback, plan.params.beta);
    session.p[sa] += change;
    if L::PU && mixed {
        session.pu_credited(plan, action, change);
    } else if L::PU && shown != NO_SIGNAL {
        let ia = shown as usize * n + action as usize;
        session.p_signal[ia] = pu(session.p_signal[ia], change);
    }

    session.finish_step::<L, R>(plan, shown, &out, curves)
}

/// Phase 2: the greedy candidates of the model that acts in `s_t` with `shown` as `i*(s_t)`,
/// as action bits, and whether that model is the Instruction Model (SPEC §4.4). It reads the
/// session and changes nothing, so a caller may ask before the step what the step will do
/// (the snapshots' arbitration share, [`super::snapshot`]).
#[inline(always)]
pub(crate) fn decide<L: Learner>(plan: &Plan, session: &Session, shown: u8) -> (u32, bool) {
    if L::INSTRUCTED && session.mixed(plan, shown) {
        session.decide_mixed_by(plan)
    } else {
        unmixed::<L>(plan, session, shown)
    }
}

/// [`decide`] where `s_t` is not [`Session::mixed`]: the task model, or the shown signal's
/// policy when it is the more confident (or `im-only`).
#[inline(always)]
fn unmixed<L: Learner>(plan: &Plan, session: &Session, shown: u8) -> (u32, bool) {
    let n = plan.domain.n_actions;
    let o = session.learner as usize;
    let task = &session.p[o * n..(o + 1) * n];
    let (prefs, from_im) = if L::Q || shown == NO_SIGNAL {
        (task, false)
    } else {
        let signal = &session.p_signal[shown as usize * n..][..n];
        let (kappa_task, kappa_im) = if plan.im_only {
            (0.0, 0.0)
        } else {
            (confidence(task), confidence(signal))
        };
        if instruction_model_acts(plan.im_only, true, kappa_task, kappa_im) {
            (signal, true)
        } else {
            (task, false)
        }
    };
    (candidates(prefs, greedy_value(prefs)) as u32, from_im)
}

/// A worker: takes sessions from the queue and runs each to its end; `None` when it found
/// no session to run.
pub(crate) fn work<L: Learner, R: Recording>(
    plan: &Plan,
    queue: &Queue,
    progress: Option<&(dyn Fn(u64) + Sync)>,
) -> Option<WorkerOutput> {
    let first = queue.take()?;
    let started = Instant::now();
    let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
    let mut session = Session::new(plan);
    let mut sessions = Vec::new();
    let mut episodes = Vec::new();
    let mut lane_steps = 0;
    for index in std::iter::once(first).chain(std::iter::from_fn(|| queue.take())) {
        session.begin(plan, index);
        while !matches!(
            step::<L, R>(plan, &mut session, &mut curves),
            Progress::Finished(_)
        ) {}
        lane_steps += session.steps();
        if let Some(report) = progress {
            report(session.steps());
        }
        sessions.push(session.result(plan));
        if R::ON {
            episodes.push(session.take_episodes());
        }
    }
    Some(WorkerOutput {
        sessions,
        episodes,
        curves,
        lane_steps,
        started,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, Contingency, DomainKind, Model, Protocol};
    use crate::engine::episodes::Off;
    use crate::engine::{batch, Queue, SessionRange};
    use crate::learner::contingency::credit;
    use crate::learner::with_learner;
    use crate::measure::SessionResult;

    /// Every session of `plan`, by the engine `batch` or not, in session order.
    fn sessions(plan: &Plan, sessions: u32, batch: bool) -> Vec<SessionResult> {
        let queue = Queue::new(SessionRange::all(sessions));
        let output = with_learner!(plan.model, L => if batch {
            batch::work::<L, Off>(plan, &queue, None)
        } else {
            work::<L, Off>(plan, &queue, None)
        });
        let mut results = output.expect("sessions to run").sessions;
        results.sort_unstable_by_key(|s| s.session);
        results
    }

    /// With one signal per state — error-free instructions, one signal per action, the
    /// preferred teacher — every weight is exactly 1 and the weighted rules are the counts'.
    /// On the same random stream (the variant's own key differs), the sessions are the same
    /// bits in both engines, even when the opaque teacher counts a signal many times.
    #[test]
    fn weighted_with_one_signal_per_state_is_counts_bit_for_bit() {
        for domain in [DomainKind::Sorting, DomainKind::Maze] {
            for model in ["FB+PU", "RL+PU", "FB+RU", "RL+FB+RU"] {
                for protocol in [Protocol::Transparent, Protocol::Opaque] {
                    let counts = Config {
                        domain,
                        model: model.parse().unwrap(),
                        protocol,
                        episodes: 60,
                        max_steps: 80,
                        stable_episodes: 5,
                        instruction_rate: 0.7,
                        feedback_error: 0.1,
                        ..Config::default()
                    };
                    let weighted = Config {
                        contingency: Contingency::Weighted,
                        ..counts.clone()
                    };
                    let d = counts.build_domain(None).unwrap();
                    let plan = Plan::new(&counts, &d);
                    let mut same_stream = Plan::new(&weighted, &d);
                    assert!(same_stream.weighted);
                    assert_ne!(same_stream.stream_key, plan.stream_key);
                    same_stream.stream_key = plan.stream_key;
                    let want = sessions(&plan, 20, false);
                    assert!(want.iter().any(|s| s.instructions_total > 0));
                    for batch in [false, true] {
                        assert_eq!(
                            sessions(&same_stream, 20, batch),
                            want,
                            "{domain} {model} {protocol} batch={batch}"
                        );
                    }
                }
            }
        }
    }

    /// COACH by hand, step by step, on FB+PU with sparse feedback: a step without feedback
    /// changes nothing; one with feedback `f` changes the whole row of `s_t` by
    /// `β·f·(1[b=a_t] − π(s_t,b))`, `π` the row before — `β·f·(1 − π(a_t))` on `a_t`, a sum
    /// of 0 — and the shown signal's row by the same amounts.
    #[test]
    fn coach_changes_the_row_by_the_policy_gradient_and_nothing_without_feedback() {
        use crate::config::FeedbackUpdate;
        let config = Config {
            model: "FB+PU".parse::<Model>().unwrap(),
            feedback_update: FeedbackUpdate::Coach,
            feedback_rate: 0.5,
            episodes: 100,
            stable_episodes: 1,
            ..Config::default()
        };
        let domain = config.build_domain(None).unwrap();
        let plan = Plan::new(&config, &domain);
        assert!(plan.coach);
        let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
        let mut session = Session::new(&plan);
        session.begin(&plan, 2);
        let n = domain.n_actions;
        let (mut silent, mut coached) = (0, 0);
        for _ in 0..400 {
            let shown = session.observe::<crate::learner::FbPu>(&plan);
            let s = session.state as usize;
            let (p, p_signal) = (session.p.clone(), session.p_signal.clone());
            let feedback_before = session.episode_feedback;
            let progress =
                step_observed::<crate::learner::FbPu, Off>(&plan, &mut session, shown, &mut curves);
            let given = match progress {
                Progress::Running => session.episode_feedback > feedback_before,
                // The episode's counter restarted: read the feedback from the change.
                _ => session.p != p,
            };
            if !given {
                assert_eq!((&session.p, &session.p_signal), (&p, &p_signal));
                silent += 1;
                continue;
            }
            let row = &p[s * n..(s + 1) * n];
            let z: f64 = row.iter().map(|&x| f64::from(x).exp()).sum();
            let new = &session.p[s * n..(s + 1) * n];
            let moved: Vec<f64> = new
                .iter()
                .zip(row)
                .map(|(&a, &b)| f64::from(a - b))
                .collect();
            // `a_t` moves most, by β·Σ_{b≠a_t} π(b), in the direction of `f`.
            let a = (0..n)
                .max_by(|&x, &y| moved[x].abs().total_cmp(&moved[y].abs()))
                .unwrap();
            let f = moved[a].signum();
            for b in 0..n {
                let pi = f64::from(row[b]).exp() / z;
                let want = 0.1 * f * (if b == a { 1.0 } else { 0.0 } - pi);
                assert!(
                    (moved[b] - want).abs() < 1e-5,
                    "{b}: {} vs {want}",
                    moved[b]
                );
            }
            assert!(moved.iter().sum::<f64>().abs() < 1e-5, "{moved:?}");
            assert!(p
                .iter()
                .enumerate()
                .all(|(j, &x)| j / n == s || session.p[j] == x));
            if shown != NO_SIGNAL {
                let i = shown as usize;
                for b in 0..n {
                    let mirrored = f64::from(session.p_signal[i * n + b] - p_signal[i * n + b]);
                    assert!((mirrored - moved[b]).abs() < 1e-5, "{b}");
                }
            }
            coached += 1;
        }
        assert!(silent > 20 && coached > 20, "{silent} {coached}");
    }

    /// Weighted PU by hand, step by step: in a state that has seen several signals, every
    /// signal `i` it has seen moves by `w_i·Δ` on the action taken, `Δ` the task model's
    /// change, and nothing else of `p_I` moves; elsewhere PU is the shown signal's.
    #[test]
    fn weighted_pu_credits_each_signal_in_proportion_to_its_counts() {
        let config = Config {
            model: "RL+FB+PU".parse::<Model>().unwrap(),
            contingency: Contingency::Weighted,
            protocol: Protocol::Opaque,
            instruction_error: 0.4,
            episodes: 100,
            stable_episodes: 1,
            ..Config::default()
        };
        let domain = config.build_domain(None).unwrap();
        let plan = Plan::new(&config, &domain);
        let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
        let mut session = Session::new(&plan);
        session.begin(&plan, 1);
        let (n, k) = (domain.n_actions, session.teacher.n_signals());
        let (mut weighted_steps, mut plain_steps) = (0, 0);
        let mut weights = Vec::new();
        for _ in 0..400 {
            let shown = with_learner!(plan.model, L => session.observe::<L>(&plan));
            let s = session.state as usize;
            let (p, p_signal) = (session.p.clone(), session.p_signal.clone());
            let row = &session.counts[s * k..(s + 1) * k];
            credit(row, shown, session.totals[s], &mut weights);
            with_learner!(plan.model, L => step_observed::<L, Off>(&plan, &mut session, shown, &mut curves));
            let changed: Vec<usize> = (0..p.len()).filter(|&j| p[j] != session.p[j]).collect();
            let &[sa] = changed.as_slice() else {
                continue;
            };
            let (action, change) = (sa % n, session.p[sa] - p[sa]);
            let mut expected = p_signal.clone();
            for &(i, w) in &weights {
                expected[i as usize * n + action] += w * change;
            }
            for (j, (&got, &want)) in session.p_signal.iter().zip(&expected).enumerate() {
                let scale = 1.0f32.max(want.abs()).max(p_signal[j].abs());
                assert!(
                    (got - want).abs() <= 8.0 * f32::EPSILON * scale,
                    "p_I[{j}]: {got} vs {want} ({weights:?})"
                );
            }
            if weights.len() > 1 {
                weighted_steps += 1;
            } else {
                plain_steps += 1;
            }
        }
        assert!(
            weighted_steps > 50 && plain_steps > 0,
            "{weighted_steps} {plain_steps}"
        );
    }

    /// q-robot on one step, by hand: shaping in phase 1, the greedy action, and the update
    /// of both models towards the feedback.
    #[test]
    fn q_robot_shapes_acts_greedily_and_updates_towards_the_feedback() {
        use crate::config::{DomainKind, LearnerKind, Ties};
        use crate::domain::robot::TAKE_PICTURE;
        for model in ["FB", "FB+RU"] {
            let config = Config {
                domain: DomainKind::RobotSorting,
                learner: LearnerKind::QRobot,
                model: model.parse().unwrap(),
                ties: Ties::First,
                ..Config::default()
            };
            config.validate().unwrap();
            let domain = config.build_domain(None).unwrap();
            let plan = Plan::new(&config, &domain);
            let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
            let mut session = Session::new(&plan);
            session.begin(&plan, 0);
            let n = domain.n_actions;
            let o = session.learner as usize;
            let ru = model == "FB+RU";
            // The Task Model prefers LeftMoveLeft; the Instruction Model, for the picture's
            // signal, the picture.
            session.p[o * n..(o + 1) * n].fill(0.2);
            session.p[o * n] = 0.25;
            let signal = session.teacher.signal_of[TAKE_PICTURE] as usize;
            if ru {
                session.p_signal[signal * n] = 0.5;
                session.p_signal[signal * n + TAKE_PICTURE] = 0.7;
            }
            let shown = with_learner!(plan.model, plan.learner, L => session.observe::<L>(&plan));
            let (eta, rate) = (0.3f32, 0.3f32);
            let shape = |q: f32, target: f32| q + eta * (target - q);
            if ru {
                // The first step is instructed, the CM shows the picture's signal, and the
                // Task Model's row moved towards the signal's.
                assert_eq!(shown as usize, signal);
                assert_eq!(session.p[o * n], shape(0.25, 0.5));
                assert_eq!(session.p[o * n + TAKE_PICTURE], shape(0.2, 0.7));
                assert_eq!(session.p[o * n + 1], shape(0.2, 0.0));
            } else {
                assert_eq!(shown, NO_SIGNAL);
                assert_eq!(session.p[o * n], 0.25);
            }
            let before = session.p[o * n..(o + 1) * n].to_vec();
            let progress = with_learner!(plan.model, plan.learner, L => step_observed::<L, Off>(&plan, &mut session, shown, &mut curves));
            assert!(matches!(progress, Progress::Running));
            // Greedy: shaping made the picture the best action (0.2 + 0.3·0.5 = 0.35 against
            // 0.25 + 0.3·0.25 = 0.325), which the teacher approves of, f = +1; without it
            // LeftMoveLeft acts, f = −1.
            let (acted, f) = if ru { (TAKE_PICTURE, 1.0) } else { (0, -1.0) };
            assert_eq!(
                before[acted],
                before.iter().copied().fold(f32::MIN, f32::max)
            );
            let after = &session.p[o * n..(o + 1) * n];
            assert_eq!(after[acted], before[acted] + rate * (f - before[acted]));
            for b in (0..n).filter(|&b| b != acted) {
                assert_eq!(after[b], before[b], "{model}: only the acted pair learns");
            }
            if ru {
                let q_signal = &session.p_signal[signal * n..(signal + 1) * n];
                assert_eq!(q_signal[acted], 0.7 + rate * (f - 0.7));
                assert_eq!(q_signal[0], 0.5, "only the acted action learns");
            }
            assert_eq!(session.episode_feedback, 1);
        }
    }

    #[test]
    fn pu_mirrors_every_task_update_onto_the_shown_signal() {
        let config = Config {
            model: "RL+FB+PU".parse::<Model>().unwrap(),
            episodes: 200,
            stable_episodes: 1,
            feedback_error: 0.2,
            ..Config::default()
        };
        let domain = config.build_domain(None).unwrap();
        let plan = Plan::new(&config, &domain);
        let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
        let mut session = Session::new(&plan);
        session.begin(&plan, 3);
        let n = domain.n_actions;
        let mut mirrored = 0;
        for _ in 0..300 {
            let (p, p_signal) = (session.p.clone(), session.p_signal.clone());
            let s = session.learner as usize;
            with_learner!(plan.model, L => step::<L, Off>(&plan, &mut session, &mut curves));
            let changed: Vec<usize> = (0..p.len()).filter(|&k| p[k] != session.p[k]).collect();
            let signal_changed: Vec<usize> = (0..p_signal.len())
                .filter(|&k| p_signal[k] != session.p_signal[k])
                .collect();
            match (changed.as_slice(), signal_changed.as_slice()) {
                ([k], [j]) => {
                    assert_eq!(k / n, s, "the task update is at s_t");
                    assert_eq!(
                        j / n,
                        session.shown[s] as usize,
                        "the PU update is at i*(s_t)"
                    );
                    assert_eq!(k % n, j % n, "same action");
                    // The same Δ added to two different values: equal up to their rounding.
                    let (task, signal) =
                        (session.p[*k] - p[*k], session.p_signal[*j] - p_signal[*j]);
                    let scale = 1.0f32.max(p[*k].abs()).max(p_signal[*j].abs());
                    assert!(
                        (task - signal).abs() <= 4.0 * f32::EPSILON * scale,
                        "{task} vs {signal}"
                    );
                    mirrored += 1;
                }
                (_, []) => {}
                other => panic!("unexpected updates {other:?}"),
            }
        }
        assert!(mirrored > 100, "{mirrored}");
    }

    /// A session's behaviour counts equal what stepping it shows: the states it acts in,
    /// those of them marked undesired (here: the object held), the feedback of −1 (for FB
    /// alone, a preference that went down) and the preferences off 0 at the end.
    #[test]
    fn behaviour_counts_what_the_steps_show() {
        use crate::config::Switch;
        use crate::domain::sorting::{Location, State};
        use crate::engine::episodes::Counted;
        use crate::measure::Behaviour;
        use std::collections::HashSet;
        let config = Config {
            model: "FB".parse::<Model>().unwrap(),
            episodes: 60,
            feedback_error: 0.3,
            ..Config::default()
        };
        let mut domain = config.build_domain(None).unwrap();
        domain.undesired = (0..domain.n_states as u32)
            .map(|s| {
                matches!(
                    State::from_index(s).location,
                    Location::InLeft | Location::InRight
                )
            })
            .collect();
        let plan = Plan::new(&config, &domain);
        let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
        let mut session = Session::new(&plan);
        session.begin(&plan, 5);
        let (mut visited, mut undesired_steps, mut negative) = (HashSet::new(), 0u64, 0u64);
        loop {
            let s = session.state as usize;
            visited.insert(s);
            undesired_steps += u64::from(domain.undesired[s]);
            let before = session.p.clone();
            let progress = step::<crate::learner::Fb, Counted>(&plan, &mut session, &mut curves);
            negative += u64::from(session.p.iter().zip(&before).any(|(now, was)| now < was));
            if matches!(progress, Progress::Finished(_)) {
                break;
            }
        }
        let result = session.result(&plan);
        let b = result.behaviour;
        assert_eq!(b.states_visited, Some(visited.len() as u32));
        let held = visited.iter().filter(|&&s| domain.undesired[s]).count();
        assert_eq!(b.undesired_states_visited, Some(held as u32));
        assert_eq!(b.undesired_steps, Some(undesired_steps));
        assert!(undesired_steps > 0 && undesired_steps < result.steps_total);
        assert_eq!(b.negative_feedback_total, Some(negative));
        assert!(negative > 0 && negative < result.feedback_total);
        let learned = session.p.iter().filter(|&&x| x != 0.0).count();
        assert_eq!(b.values_learned, Some(learned as u32));
        // The same domain without undesired states has no figure for them, nor any other
        // unless asked for.
        domain.undesired.clear();
        let plan = Plan::new(&config, &domain);
        assert_eq!(session.result(&plan).behaviour, Behaviour::default());
        let asked = Config {
            behaviour: Switch::On,
            ..config
        };
        let b = session.result(&Plan::new(&asked, &domain)).behaviour;
        assert_eq!(b.states_visited, Some(visited.len() as u32));
        assert_eq!(
            (b.undesired_states_visited, b.undesired_steps),
            (None, None)
        );
    }
}
