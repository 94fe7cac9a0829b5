//! One session's state and the per-lane phases of a step that both engines share: observe
//! (phase 1), act (3), outcome (4) and finish (6). The arithmetic phases, decide (2) and learn
//! (5), are each engine's own, over `f32` or over SIMD lanes.

use super::episodes::{Recording, SessionEpisodes};
use super::plan::{at, at_mut, Plan};
use crate::config::Protocol;
use crate::domain::Outcome;
use crate::domain::MAX_ACTIONS;
use crate::learner::contingency::{self, perceive, NO_SIGNAL};
use crate::learner::instruction::{self, Pending};
use crate::learner::q_robot;
use crate::learner::shaping::{
    candidates, choose_action, confidence, decision_confidence, epsilon_at, gap, greedy_value,
    instruction_model_acts, mixture,
};
use crate::learner::{task_model, Learner};
use crate::measure::{Behaviour, CurveAccumulator, EpisodeRecord, SessionRecorder, SessionResult};
use crate::rng::{below, Stream};
use crate::teacher::{feedback, Rates, Teacher};

/// What the environment and the teacher made of an action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    pub action: u8,
    pub next: u32,
    /// The learner state `next` shows.
    pub next_learner: u32,
    pub reward: f32,
    pub outcome: Outcome,
    /// The feedback, `0` when none was given.
    pub feedback: f32,
    pub feedback_given: bool,
}

/// Where a session stands after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Progress {
    Running,
    /// The step ended an episode; the session goes on.
    EpisodeEnded(EpisodeRecord),
    /// The step ended the session's last episode.
    Finished(EpisodeRecord),
}

/// One session: its tables, its teacher, its stream and its place in the session.
///
/// Tables are row-major over learner states `o` ([`crate::domain::Domain::learner_state`]):
/// `v[o]`, `p[o·A + a]`, `counts[o·I + i]`, `shown[o]` (`i*(o)`), and `v_signal[i]`,
/// `p_signal[i·A + a]`, with `I = |I|` the teacher's signals; under `contingency = weighted`
/// also `totals[o] = Σ_i c(o,i)`. A `Session` is allocated once per lane and reset for each
/// session it runs.
#[derive(Clone, Debug)]
pub struct Session {
    pub(crate) index: u32,
    pub(crate) stream: Stream,
    /// The second stream, for the variants' draws ([`Stream::variants`]).
    pub(crate) variants: Stream,
    pub(crate) teacher: Teacher,
    pub(crate) v: Vec<f32>,
    pub(crate) p: Vec<f32>,
    pub(crate) counts: Vec<u32>,
    pub(crate) shown: Vec<u8>,
    pub(crate) v_signal: Vec<f32>,
    pub(crate) p_signal: Vec<f32>,
    pub(crate) pending: Option<Pending>,
    /// Under `contingency = weighted`: each state's count of perceived signals.
    pub(crate) totals: Vec<u32>,
    /// Under `contingency = weighted`: the signals of `s_t` and their weights, for the
    /// step's PU update or RU's pending one.
    pub(crate) credit: Vec<(u8, f32)>,
    /// The current state `s_t`.
    pub(crate) state: u32,
    /// The learner state `s_t` shows, kept beside it so that no read of the learner's tables
    /// looks it up.
    pub(crate) learner: u32,
    /// The start state of each episode, when the domain presents its starts in an order drawn
    /// per session ([`crate::domain::Domain::presentations`]); empty otherwise.
    pub(crate) order: Vec<u32>,
    pub(crate) episode: u32,
    pub(crate) episode_steps: u32,
    pub(crate) session_steps: u64,
    pub(crate) episode_feedback: u32,
    pub(crate) episode_instructions: u32,
    /// Feedback of −1 perceived in the session so far.
    pub(crate) negative_feedback: u64,
    /// Steps taken in each learner state so far (when counted): the states visited, and the
    /// steps in undesired ones, follow at the session's end.
    pub(crate) visits: Vec<u32>,
    /// The current episode's return, summed only while recording.
    pub(crate) episode_return: f64,
    pub(crate) recorder: SessionRecorder,
    /// The session's recorded episodes so far (nothing unless the plan records them).
    pub(crate) episodes: SessionEpisodes,
}

impl Session {
    pub(crate) fn new(plan: &Plan) -> Session {
        let d = plan.domain;
        let signalled = plan.model.interprets();
        let table = |n: usize, used: bool| vec![0.0f32; if used { n } else { 0 }];
        let n = d.n_learner_states;
        let teacher = Teacher::new(d, plan.rates);
        let n_signals = teacher.n_signals();
        let stream = Stream::for_session(plan.stream_key, 0);
        Session {
            index: 0,
            variants: stream.variants(),
            stream,
            teacher,
            v: table(n, plan.model.rl),
            p: table(n * d.n_actions, true),
            counts: vec![0; if signalled { n * n_signals } else { 0 }],
            shown: vec![NO_SIGNAL; n],
            v_signal: table(
                n_signals,
                plan.model.interpretation == Some(crate::config::Interpretation::Ru)
                    && plan.learner == crate::config::LearnerKind::Tics,
            ),
            p_signal: table(n_signals * d.n_actions, signalled),
            pending: None,
            totals: vec![0; if plan.weighted { n } else { 0 }],
            credit: Vec::with_capacity(if plan.weighted { n_signals } else { 0 }),
            state: 0,
            learner: 0,
            order: Vec::with_capacity(d.presentations as usize * d.starts.len()),
            episode: 0,
            episode_steps: 0,
            session_steps: 0,
            episode_feedback: 0,
            episode_instructions: 0,
            negative_feedback: 0,
            visits: vec![0; d.n_learner_states],
            episode_return: 0.0,
            recorder: SessionRecorder::new(&plan.measure),
            episodes: SessionEpisodes::default(),
        }
    }

    /// Starts session `index` from scratch: zero tables, its own stream, a new teacher draw.
    pub(crate) fn begin(&mut self, plan: &Plan, index: u32) {
        self.index = index;
        self.stream = Stream::for_session(plan.stream_key, index);
        // A session that never draws from the variants stream takes a copy of the main
        // stream instead of the jump (see `Plan::variant_draws`): the same for every
        // session index and thread, so nothing depends on which lane ran it before.
        self.variants = if plan.variant_draws {
            self.stream.variants()
        } else {
            self.stream.clone()
        };
        self.teacher
            .begin_session(&plan.rates, &mut self.stream, &mut self.variants);
        self.draw_order(plan);
        self.v.fill(0.0);
        self.p.fill(0.0);
        self.counts.fill(0);
        self.shown.fill(NO_SIGNAL);
        self.totals.fill(0);
        self.v_signal.fill(0.0);
        self.p_signal.fill(0.0);
        self.episode = 0;
        self.session_steps = 0;
        if plan.behaviour {
            self.negative_feedback = 0;
            self.visits.fill(0);
        }
        self.recorder = SessionRecorder::new(&plan.measure);
        self.episode_return = 0.0;
        if plan.record_episodes {
            self.episodes = SessionEpisodes::with_capacity(index, plan.episodes);
        }
        self.begin_episode(plan);
    }

    /// The session's order of presentations: each start `presentations` times, shuffled
    /// uniformly (Fisher–Yates) from the variants stream, after the teacher's draws; nothing
    /// is drawn for a domain that draws its starts.
    fn draw_order(&mut self, plan: &Plan) {
        let d = plan.domain;
        self.order.clear();
        for _ in 0..d.presentations {
            self.order.extend_from_slice(&d.starts);
        }
        for i in (1..self.order.len()).rev() {
            let j = below(self.variants.draw(), i as u32 + 1) as usize;
            self.order.swap(i, j);
        }
    }

    #[inline(always)]
    pub(crate) fn begin_episode(&mut self, plan: &Plan) {
        let starts = &plan.domain.starts;
        self.state = if self.order.is_empty() {
            let pick = if starts.len() > 1 {
                below(self.stream.draw(), starts.len() as u32) as usize
            } else {
                0
            };
            // SAFETY: `below` gives an index below its bound.
            unsafe { at(starts, pick) }
        } else {
            self.order[self.episode as usize]
        };
        // SAFETY: a start is a state (see `at`).
        self.learner = unsafe { at(&plan.domain.learner_state, self.state as usize) };
        self.recorder.begin_episode(self.state);
        self.pending = None;
        self.episode_steps = 0;
        self.episode_feedback = 0;
        self.episode_instructions = 0;
    }

    /// Phase 1: the teacher and the contingency model; returns `i*(s_t)`, or
    /// [`NO_SIGNAL`]. Under protocol `ask` it reads the task and signal preferences at
    /// `s_t`, so in the batch engine it runs after phase 5 has written them.
    #[inline(always)]
    pub(crate) fn observe<L: Learner>(&mut self, plan: &Plan) -> u8 {
        self.observe_in::<L, true>(plan)
    }

    /// [`Session::observe`] in a step that knows whether the plan has a variant of SPEC §9
    /// ([`Plan::variants`]): without one (`VARIANTS` false), the teacher's protocol is
    /// transparency and its policy the preferred action, as constants.
    ///
    /// PERF: so that the tests of protocol `ask`, of the protocol and of `any-optimal`, and
    /// the read of the state's optimal actions, fold away in the default's step
    /// (`benches/instructions.sh`).
    #[inline(always)]
    pub(crate) fn observe_in<L: Learner, const VARIANTS: bool>(&mut self, plan: &Plan) -> u8 {
        if !L::INSTRUCTED {
            return NO_SIGNAL;
        }
        debug_assert!(VARIANTS || !plan.variants);
        let rates = if VARIANTS {
            plan.rates
        } else {
            Rates {
                protocol: Protocol::Transparent,
                any_optimal: false,
                ..plan.rates
            }
        };
        let k = self.teacher.n_signals();
        let s = self.state as usize;
        let o = self.learner as usize;
        // SAFETY: `s` is a state and `o` a learner state of the plan's domain (see `at`).
        let (preferred, optimal, shown) = unsafe {
            (
                at(&plan.preferred, s),
                at(&plan.domain.optimal, s),
                at(&self.shown, o),
            )
        };
        let asked = !(VARIANTS && plan.asks)
            || self.decision_confidence(plan, shown) < plan.rates.ask_below;
        let said = if asked {
            self.teacher.instruct(
                &rates,
                self.learner,
                // SAFETY: a teacher that instructs has an entry for each learner state.
                unsafe { at(&self.teacher.instructable, o) },
                preferred,
                optimal,
                shown,
                &mut self.stream,
                &mut self.variants,
            )
        } else {
            None
        };
        if let Some(signal) = said {
            perceive(
                &mut self.counts[o * k..(o + 1) * k],
                &mut self.shown[o],
                signal,
            );
            if VARIANTS && plan.weighted {
                self.totals[o] += 1;
            }
            self.episode_instructions += 1;
        }
        // SAFETY: as above.
        let shown = unsafe { at(&self.shown, o) };
        if L::Q && shown != NO_SIGNAL {
            let (i, a) = (shown as usize, plan.domain.n_actions);
            q_robot::shape(
                &mut self.p[o * a..(o + 1) * a],
                &self.p_signal[i * a..(i + 1) * a],
                plan.shaping_rate,
            );
        }
        if L::RU_TD {
            if let Some(step) = self.pending.take() {
                if shown != NO_SIGNAL {
                    self.ru_pending(plan, step, self.learner);
                }
            }
        }
        shown
    }

    /// RU's held update for the step before, whose successor `next` shows a signal.
    #[inline(always)]
    fn ru_pending(&mut self, plan: &Plan, step: Pending, next: u32) {
        if plan.weighted {
            return self.ru_pending_weighted(plan, step, next);
        }
        instruction::ru(
            &mut self.v_signal,
            &mut self.p_signal,
            plan.domain.n_actions,
            step,
            Some(self.shown[next as usize]),
            plan.params,
        );
    }

    /// [`Session::ru_pending`] under `contingency = weighted`.
    // PERF: out of line, so that the default's step stays as small as it was
    // (`benches/instructions.sh`); the same for the other variants' helpers below.
    #[inline(never)]
    fn ru_pending_weighted(&mut self, plan: &Plan, step: Pending, next: u32) {
        let n = plan.domain.n_actions;
        let shown = self.shown[next as usize];
        let k = self.teacher.n_signals();
        let t = next as usize;
        let value = instruction::weighted_value(
            &self.v_signal,
            &self.counts[t * k..(t + 1) * k],
            shown,
            self.totals[t],
        );
        instruction::ru_weighted(
            &mut self.v_signal,
            &mut self.p_signal,
            n,
            &self.credit,
            step,
            Some(value),
            plan.params,
        );
    }

    /// Under `contingency = weighted`, whether `s_t`, which shows `shown`, has seen other
    /// signals too, so that the Instruction Model reads it through the weighted mixture.
    #[inline(always)]
    pub(crate) fn mixed(&self, plan: &Plan, shown: u8) -> bool {
        if !plan.weighted {
            return false;
        }
        let k = self.teacher.n_signals();
        let s = self.learner as usize;
        contingency::mixed(&self.counts[s * k..(s + 1) * k], shown, self.totals[s])
    }

    /// Sets [`Session::credit`] to the signals of `s_t` and their weights.
    #[inline(never)]
    pub(crate) fn fill_credit(&mut self, shown: u8) {
        let k = self.teacher.n_signals();
        let s = self.learner as usize;
        contingency::credit(
            &self.counts[s * k..(s + 1) * k],
            shown,
            self.totals[s],
            &mut self.credit,
        );
    }

    /// The Instruction Model's policy at a [`Session::mixed`] `s_t`, the weighted mixture of
    /// its signals' policies: its confidence `κ_IM` and its greedy candidates as action bits.
    #[inline(never)]
    fn mixture_policy(&self, plan: &Plan) -> (f32, u32) {
        let n = plan.domain.n_actions;
        let k = self.teacher.n_signals();
        let s = self.learner as usize;
        let total = self.totals[s] as f32;
        let mut mix = [0.0f32; MAX_ACTIONS];
        for (i, &count) in self.counts[s * k..(s + 1) * k].iter().enumerate() {
            if count > 0 {
                let prefs = &self.p_signal[i * n..(i + 1) * n];
                mixture(&mut mix[..n], prefs, count as f32 / total);
            }
        }
        let mix = &mix[..n];
        (gap(mix), candidates(mix, greedy_value(mix)) as u32)
    }

    /// Phase 2 at a [`Session::mixed`] `s_t`: the greedy candidates of the model that acts,
    /// the mixture standing for the Instruction Model (SPEC §4.4 with the mixture's `κ_IM`).
    #[inline(never)]
    pub(crate) fn decide_mixed(&self, plan: &Plan) -> u32 {
        self.decide_mixed_by(plan).0
    }

    /// [`Session::decide_mixed`], and whether the Instruction Model's mixture acts.
    #[inline(always)]
    pub(crate) fn decide_mixed_by(&self, plan: &Plan) -> (u32, bool) {
        let n = plan.domain.n_actions;
        let s = self.learner as usize;
        let task = &self.p[s * n..(s + 1) * n];
        let (kappa_im, im_ties) = self.mixture_policy(plan);
        let kappa_task = if plan.im_only { 0.0 } else { confidence(task) };
        if instruction_model_acts(plan.im_only, true, kappa_task, kappa_im) {
            (im_ties, true)
        } else {
            (candidates(task, greedy_value(task)) as u32, false)
        }
    }

    /// The decision confidence in `s_t` with `shown` as `i*(s_t)` (SPEC §4.4's `κ` of the
    /// policy that would act), computed as the shaping component computes it.
    #[inline(always)]
    fn decision_confidence(&self, plan: &Plan, shown: u8) -> f32 {
        let n = plan.domain.n_actions;
        let o = self.learner as usize;
        let kappa_task = confidence(&self.p[o * n..(o + 1) * n]);
        if shown == NO_SIGNAL {
            return kappa_task;
        }
        let i = shown as usize;
        let kappa_im = if self.mixed(plan, shown) {
            self.mixture_policy(plan).0
        } else {
            confidence(&self.p_signal[i * n..(i + 1) * n])
        };
        decision_confidence(plan.im_only, true, kappa_task, kappa_im)
    }

    /// Under `feedback-update = coach`, a step with feedback `feedback`: COACH's change to
    /// the actions of `s_t` other than `action`, `β·(f·(−π(s_t,b)))` from the row before this
    /// step's update, and PU's mirror of it — onto `p_I(shown, b)`, or by
    /// [`Session::credit`]'s weights when `mixed`; none when `shown` is [`NO_SIGNAL`] (or the
    /// model has no PU). Returns `action`'s term, which takes the place of `f` in the actor
    /// change of `p(s_t, action)`; these writes leave that entry alone.
    #[inline(never)]
    pub(crate) fn coach(
        &mut self,
        plan: &Plan,
        action: u8,
        feedback: f32,
        shown: u8,
        mixed: bool,
    ) -> f32 {
        let n = plan.domain.n_actions;
        let s = self.learner as usize;
        let mut signal = [0.0f32; MAX_ACTIONS];
        task_model::coach(
            &self.p[s * n..(s + 1) * n],
            action as usize,
            feedback,
            &mut signal[..n],
        );
        for b in (0..n).filter(|&b| b != action as usize) {
            let change = plan.params.beta * signal[b];
            self.p[s * n + b] += change;
            if mixed {
                instruction::pu_weighted(&mut self.p_signal, n, &self.credit, b as u8, change);
            } else if shown != NO_SIGNAL {
                let ib = shown as usize * n + b;
                self.p_signal[ib] = instruction::pu(self.p_signal[ib], change);
            }
        }
        signal[action as usize]
    }

    /// Weighted PU of the step ([`instruction::pu_weighted`] with [`Session::credit`]).
    #[inline(never)]
    pub(crate) fn pu_credited(&mut self, plan: &Plan, action: u8, change: f32) {
        let n = plan.domain.n_actions;
        instruction::pu_weighted(&mut self.p_signal, n, &self.credit, action, change);
    }

    /// Phase 3: the ε-greedy action among the greedy candidates `ties` (for q-robot, greedy:
    /// a uniform candidate, or the first under `ties = first`).
    #[inline(always)]
    pub(crate) fn act<L: Learner>(&mut self, plan: &Plan, ties: u32) -> u8 {
        if L::Q && plan.ties_first && ties != 0 {
            return ties.trailing_zeros() as u8;
        }
        if L::Q || self.session_steps >= plan.explore_steps {
            // No exploration left: only ties are random.
            return choose_action(ties, plan.domain.n_actions as u32, 0.0, &mut self.stream);
        }
        let epsilon = epsilon_at(plan.epsilon, plan.epsilon_decay, self.session_steps);
        choose_action(
            ties,
            plan.domain.n_actions as u32,
            epsilon,
            &mut self.stream,
        )
    }

    /// Phase 4: the domain's response to `action` and the teacher's feedback; `n` is the
    /// domain's number of actions.
    ///
    /// PERF: `n` from the caller, who holds it, where reading it from the domain cost the
    /// step two loads (`benches/instructions.sh`).
    #[inline(always)]
    pub(crate) fn outcome<L: Learner>(&mut self, plan: &Plan, n: usize, action: u8) -> StepOutcome {
        debug_assert_eq!(n, plan.domain.n_actions);
        let s = self.state as usize;
        let sa = s * n + action as usize;
        // SAFETY: `s` is a state and `action` an action of the plan's domain (see `at`).
        let (transition, approved) = unsafe { (at(&plan.transitions, sa), at(&plan.approved, s)) };
        let feedback = if L::FB {
            // SAFETY: the teacher of a model with FB evaluates, so it has a learner state's
            // evaluated actions for each.
            let evaluated = unsafe { at(&self.teacher.evaluated, self.learner as usize) };
            feedback(&plan.rates, evaluated, action, approved, &mut self.stream)
        } else {
            None
        };
        // Counted here rather than with the step's other counts, which the compiler would
        // pair into a vector addition that costs more than the two (`benches/instructions.sh`).
        self.episode_feedback += u32::from(feedback.is_some());
        StepOutcome {
            action,
            next: transition.next,
            next_learner: transition.next_learner,
            reward: transition.reward,
            outcome: transition.outcome,
            feedback: feedback.unwrap_or(0.0),
            feedback_given: feedback.is_some(),
        }
    }

    /// Phase 6: RU's update for this step, the step's bookkeeping, and the episode's and
    /// session's ends. `shown` is `i*(s_t)` of phase 1. With `R` [`On`](super::episodes::On)
    /// it also sums the return and keeps the episode's row.
    #[inline(always)]
    pub(crate) fn finish_step<L: Learner, R: Recording>(
        &mut self,
        plan: &Plan,
        shown: u8,
        step: &StepOutcome,
        curves: &mut CurveAccumulator,
    ) -> Progress {
        let terminal = step.outcome.is_terminal();
        if L::RU_TD && shown != NO_SIGNAL {
            let rl_reward = if L::RL { step.reward } else { 0.0 };
            let pending = Pending {
                signal: shown,
                action: step.action,
                reward: rl_reward + step.feedback,
            };
            if plan.weighted {
                self.fill_credit(shown);
            }
            if terminal && plan.weighted {
                instruction::ru_weighted(
                    &mut self.v_signal,
                    &mut self.p_signal,
                    plan.domain.n_actions,
                    &self.credit,
                    pending,
                    None,
                    plan.params,
                );
            } else if terminal {
                instruction::ru(
                    &mut self.v_signal,
                    &mut self.p_signal,
                    plan.domain.n_actions,
                    pending,
                    None,
                    plan.params,
                );
            } else {
                self.pending = Some(pending);
            }
        }
        self.episode_steps += 1;
        self.session_steps += 1;
        // What the session did on its way ([`crate::measure::behaviour`]): one count per
        // step, and one more for a learner that is given feedback.
        // PERF: in the copies that count only; the counts cost up to a tenth of a maze FB
        // step, and a test of the plan per step 3 % of it (`benches/instructions.sh`).
        if R::COUNTS {
            // SAFETY: `self.learner` is a learner state of the plan's domain, and `visits` has
            // one entry per learner state.
            unsafe { *at_mut(&mut self.visits, self.learner as usize) += 1 };
            if L::FB {
                self.negative_feedback += u64::from(step.feedback < 0.0);
            }
        }
        if R::ON {
            // In step order, in both engines alike, so the sums are the same bits.
            self.episode_return += f64::from(step.reward);
        }
        self.state = step.next;
        self.learner = step.next_learner;
        if !terminal && self.episode_steps < plan.max_steps {
            return Progress::Running;
        }
        if L::RU_TD {
            if let Some(pending) = self.pending.take() {
                // A cut episode: the successor's signal is read as the model shows it.
                if self.shown[self.learner as usize] != NO_SIGNAL {
                    self.ru_pending(plan, pending, self.learner);
                }
            }
        }
        let record = EpisodeRecord {
            steps: self.episode_steps,
            outcome: if terminal { step.outcome } else { Outcome::Cut },
            feedback: self.episode_feedback,
            instructions: self.episode_instructions,
            return_: R::ON.then_some(self.episode_return),
        };
        if R::ON {
            self.episodes.push(&record, self.episode_return);
            self.episode_return = 0.0;
        }
        self.recorder.push(&record, &plan.measure);
        curves.push(self.episode, &record);
        self.episode += 1;
        if self.episode == plan.episodes {
            return Progress::Finished(record);
        }
        self.begin_episode(plan);
        Progress::EpisodeEnded(record)
    }

    /// The finished session's results.
    pub(crate) fn result(&self, plan: &Plan) -> SessionResult {
        // PERF: a fold without early exit, so the check vectorises.
        let finite = [&self.v, &self.p, &self.v_signal, &self.p_signal]
            .iter()
            .all(|table| table.iter().fold(true, |ok, x| ok & x.is_finite()));
        self.recorder
            .finish(self.index, !finite, self.behaviour(plan))
    }

    /// The session's [`Behaviour`] counts so far.
    fn behaviour(&self, plan: &Plan) -> Behaviour {
        if !plan.behaviour {
            return Behaviour::default();
        }
        let visited = |n: &u32| u32::from(*n > 0);
        let undesired = (!plan.undesired.is_empty()).then(|| {
            let counts = self.visits.iter().zip(&plan.undesired);
            counts
                .filter(|&(_, &bad)| bad)
                .fold((0, 0), |(states, steps), (&n, _)| {
                    (states + visited(&n), steps + u64::from(n))
                })
        });
        Behaviour {
            negative_feedback_total: Some(self.negative_feedback),
            states_visited: Some(self.visits.iter().map(visited).sum()),
            undesired_states_visited: undesired.map(|(states, _)| states),
            undesired_steps: undesired.map(|(_, steps)| steps),
            values_learned: Some(self.p.iter().map(|&x| u32::from(x != 0.0)).sum()),
        }
    }

    /// The finished session's recorded episodes, leaving none behind.
    pub(crate) fn take_episodes(&mut self) -> SessionEpisodes {
        std::mem::take(&mut self.episodes)
    }

    /// Steps taken in this session so far.
    pub(crate) fn steps(&self) -> u64 {
        self.session_steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, Contingency, Decision, Model};

    /// A state of sorting that has seen signal 0 three times and signal 1 twice: `i*` is 0,
    /// which mildly prefers action 0; signal 1 strongly prefers action 1. The mixture
    /// (weights 0.6 and 0.4) proposes action 1, where the shown signal alone would propose 0.
    #[test]
    fn a_state_with_several_signals_decides_by_the_weighted_mixture() {
        let config = Config {
            model: "FB+PU".parse::<Model>().unwrap(),
            contingency: Contingency::Weighted,
            decision: Decision::ImOnly,
            ..Config::default()
        };
        let domain = config.build_domain(None).unwrap();
        let plan = Plan::new(&config, &domain);
        let mut session = Session::new(&plan);
        session.begin(&plan, 0);
        let (n, k) = (domain.n_actions, session.teacher.n_signals());
        let s = session.state as usize;
        session.counts[s * k] = 3;
        session.counts[s * k + 1] = 2;
        session.totals[s] = 5;
        session.shown[s] = 0;
        session.p_signal[0] = 0.1;
        session.p_signal[n + 1] = 5.0;
        assert!(session.mixed(&plan, 0));
        // π_0 = softmax(0.1, 0, …), π_1 = softmax(0, 5, 0, …), by hand in f64.
        let z0 = 0.1f64.exp() + 7.0;
        let z1 = 5.0f64.exp() + 7.0;
        let mix0 = 0.6 * 0.1f64.exp() / z0 + 0.4 / z1;
        let mix1 = 0.6 / z0 + 0.4 * 5.0f64.exp() / z1;
        assert!(mix1 > mix0);
        assert_eq!(
            session.decide_mixed(&plan),
            1 << 1,
            "im-only: the mixture's action"
        );
        let (kappa, ties) = session.mixture_policy(&plan);
        assert_eq!(ties, 1 << 1);
        assert!((f64::from(kappa) - (mix1 - mix0)).abs() < 1e-6, "{kappa}");
        // Protocol `ask` reads the same κ_IM.
        assert_eq!(session.decision_confidence(&plan, 0), kappa);
        // Under arbitrate, a task model more confident than the mixture acts.
        let arbitrate = Plan {
            im_only: false,
            ..plan.clone()
        };
        session.p[s * n + 4] = 3.0;
        assert!(confidence(&session.p[s * n..(s + 1) * n]) > kappa);
        assert_eq!(session.decide_mixed(&arbitrate), 1 << 4);
        session.p[s * n + 4] = 0.0;
        assert_eq!(session.decide_mixed(&arbitrate), 1 << 1);
    }
}
