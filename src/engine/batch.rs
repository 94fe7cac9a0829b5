//! The batch engine: [`WIDTH`] sessions stepped in lockstep, one per SIMD lane.
//!
//! Each lane owns a [`Session`] (its tables and stream). A step runs the scalar phases lane by
//! lane and the arithmetic phases once for all lanes: preferences are gathered into one
//! vector per action, the same generic kernels as the reference engine's run on [`Wide`]
//! values, and results are scattered back. Lanes without a session are masked out of every
//! scatter; when a lane's session ends, it takes the next pending session from the queue at
//! once, so lanes stay busy until the queue runs dry.
//!
//! A lane's scalar work for a step is done in one visit: it acts, reads what learning needs,
//! finishes the step and already observes its next state (phase 1 of the following step).
//! Then the learning arithmetic — the TD error and what follows from it — runs over all lanes
//! and a short pass writes it back; a learner without a critic, whose learning is one
//! addition, learns in its lane's visit instead.
//!
//! Every step is generic over the [`Learner`]: each model gets its own copy, with no test of
//! its components left in it.

use super::episodes::{Recording, SessionEpisodes};
use super::plan::{at, at_mut};
use super::{reference, Plan, Progress, Queue, Session, WorkerOutput};
use crate::domain::MAX_ACTIONS;
use crate::lane::{Wide, WIDTH};
use crate::learner::contingency::NO_SIGNAL;
use crate::learner::instruction::pu;
use crate::learner::q_robot::towards;
use crate::learner::shaping::{candidates, confidence, greedy_value, instruction_model_acts};
use crate::learner::task_model::{actor_change, critic, td_error};
use crate::learner::Learner;
use crate::measure::{CurveAccumulator, SessionResult};
use std::time::Instant;

use wide::{f32x8, i32x16, u8x16};

/// A bit per lane.
type LaneSet = u32;

/// Once the queue is dry and this few sessions are left, a worker finishes them one at a
/// time: a lockstep step costs its vector work for all lanes however few are busy.
///
/// PERF: `tics run --domain maze --model RL+PU --instruction-rate 0.3`, whose few very long
/// sessions otherwise keep a worker stepping nearly empty vectors.
const TAIL_LANES: u32 = 3;

// The gather transposes 8×8 blocks: two per vector, one row per action, for up to 8 actions
// (a ninth, the robot's, is gathered lane by lane); `signalled` compares the lanes' signals as
// one vector of 16 bytes.
const _: () = assert!(WIDTH == 16 && MAX_ACTIONS == 9);

/// The actions an 8×8 transpose gathers.
const BLOCK: usize = 8;

/// Turns `WIDTH` rows of `N ≤ 8` values into `MAX_ACTIONS` lane vectors (zeros beyond `N`).
///
/// PERF: a row is one short load and each half of the lanes one 8×8 transpose, in place of
/// `WIDTH × N` scalar moves; the row length is a constant so the loads are not `memcpy`
/// calls (`cargo bench`, group `sorting FB+PU`).
///
/// # Safety
/// Each of `rows` points at `N` readable values.
#[inline(always)]
unsafe fn transpose_rows<const N: usize>(rows: &[*const f32; WIDTH]) -> [Wide; MAX_ACTIONS] {
    let load = |row: *const f32| {
        let mut values = [0.0f32; BLOCK];
        // SAFETY: the caller's.
        values[..N].copy_from_slice(unsafe { &*row.cast::<[f32; N]>() });
        f32x8::new(values)
    };
    let low = f32x8::transpose(std::array::from_fn(|l| load(rows[l])));
    let high = f32x8::transpose(std::array::from_fn(|l| load(rows[l + WIDTH / 2])));
    std::array::from_fn(|a| {
        if a < BLOCK {
            wide::bytemuck::cast([low[a], high[a]])
        } else {
            Wide::splat(0.0)
        }
    })
}

/// One row of `n` values per lane, as one vector per action (see [`transpose_rows`]).
///
/// # Safety
/// Each of `rows` points at `n ≤ MAX_ACTIONS` readable values.
#[inline(always)]
unsafe fn gather_rows(rows: &[*const f32; WIDTH], n: usize) -> [Wide; MAX_ACTIONS] {
    // SAFETY: the caller's, for every branch.
    unsafe {
        match n {
            BLOCK => transpose_rows::<BLOCK>(rows),
            4 => transpose_rows::<4>(rows),
            _ => std::array::from_fn(|a| {
                Wide::new(std::array::from_fn(|l| {
                    if a < n {
                        *rows[l].add(a)
                    } else {
                        0.0
                    }
                }))
            }),
        }
    }
}

/// The lanes of `set` as an all-ones/all-zeros mask vector.
#[inline(always)]
fn mask_of(set: LaneSet) -> Wide {
    let bits = i32x16::new(std::array::from_fn(|l| 1 << l));
    let on = (i32x16::splat(set as i32) & bits).simd_eq(bits);
    wide::bytemuck::cast(on)
}

/// The lanes of `set` as all-ones/all-zeros bytes.
#[inline(always)]
fn mask_bytes(set: LaneSet) -> u8x16 {
    let bits = u8x16::new(std::array::from_fn(|l| 1 << (l % 8)));
    let halves = u8x16::new(std::array::from_fn(|l| (set >> (l / 8 * 8)) as u8));
    (halves & bits).simd_eq(bits)
}

/// `WIDTH` sessions and the lane registers of the step in flight.
struct Lanes {
    sessions: [Session; WIDTH],
    active: LaneSet,
    /// `i*(s_t)` of each active lane, or [`NO_SIGNAL`].
    shown: [u8; WIDTH],
}

/// Whether lane `l` is in `set`.
#[inline(always)]
fn has(set: LaneSet, l: usize) -> bool {
    set >> l & 1 == 1
}

/// The lanes of `set`, in increasing order.
///
/// PERF: a step visits only the lanes it needs, a few instructions each, where a loop over
/// all `WIDTH` lanes tests every one (`benches/instructions.sh`).
#[inline(always)]
fn lanes(set: LaneSet) -> impl Iterator<Item = usize> {
    let mut rest = set;
    std::iter::from_fn(move || {
        (rest != 0).then(|| {
            // A set bit's index is below `WIDTH`; the remainder says so to the compiler,
            // which then drops the bounds checks of the lane arrays.
            let l = rest.trailing_zeros() as usize % WIDTH;
            rest &= rest - 1;
            l
        })
    })
}

impl Lanes {
    fn new(plan: &Plan) -> Self {
        Lanes {
            sessions: std::array::from_fn(|_| Session::new(plan)),
            active: 0,
            shown: [NO_SIGNAL; WIDTH],
        }
    }

    /// Phase 1 for lane `l`, whose session stands at the start of a step.
    #[inline(always)]
    fn observe<L: Learner>(&mut self, plan: &Plan, l: usize) {
        self.shown[l] = self.sessions[l].observe::<L>(plan);
    }

    /// The active lanes whose state shows a signal.
    ///
    /// PERF: one byte comparison and one mask move for all lanes (`benches/instructions.sh`).
    #[inline(always)]
    fn signalled(&self) -> LaneSet {
        let silent = u8x16::new(self.shown).simd_eq(u8x16::splat(NO_SIGNAL));
        !silent.to_bitmask() & self.active
    }

    /// Phase 2, over lanes: the greedy candidates of the model that acts, as action bits.
    #[inline(always)]
    fn decide<L: Learner>(&self, plan: &Plan, signalled: LaneSet) -> [i32; WIDTH] {
        // PERF: the shipped domains' numbers of actions get a copy of the phase each, with
        // `n` a constant, so the loops over actions unroll and their bit values fold
        // (`benches/instructions.sh`); any other number takes the general copy.
        match plan.domain.n_actions {
            BLOCK => self.decide_among::<L>(plan, signalled, BLOCK),
            4 => self.decide_among::<L>(plan, signalled, 4),
            n => self.decide_among::<L>(plan, signalled, n),
        }
    }

    /// [`Lanes::decide`] for a domain of `n` actions.
    #[inline(always)]
    fn decide_among<L: Learner>(&self, plan: &Plan, signalled: LaneSet, n: usize) -> [i32; WIDTH] {
        // An idle lane reads the row of the last state its session was in: it exists, and the
        // lane's result is never used.
        let task_rows = std::array::from_fn(|l| {
            let s = &self.sessions[l];
            s.p.as_ptr().wrapping_add(s.learner as usize * n)
        });
        // SAFETY: row `o_t` of `p` is `n` values of the table (see `super::at`).
        let task = unsafe { gather_rows(&task_rows, n) };
        let task_ties = candidates(&task[..n], greedy_value(&task[..n]));
        // q-robot's Task Model acts alone.
        if L::Q || !L::INSTRUCTED || signalled == 0 {
            return task_ties.round_int().to_array();
        }
        // A lane without a signal reads row 0, and its values are not selected.
        // PERF: the rows are chosen for all lanes at once, without a branch per lane.
        let keep = mask_bytes(signalled);
        let rows = (u8x16::new(self.shown) & keep).to_array();
        let signal_rows = std::array::from_fn(|l| {
            self.sessions[l]
                .p_signal
                .as_ptr()
                .wrapping_add(rows[l] as usize * n)
        });
        // SAFETY: a shown signal is below `|I|`, so its row of `p_I` is `n` values of the
        // table, which has `|I|` rows whenever signals are shown (see `super::at`).
        let signal = unsafe { gather_rows(&signal_rows, n) };
        let signal_ties = candidates(&signal[..n], greedy_value(&signal[..n]));
        let has_signal = mask_of(signalled);
        // The choice of model only matters through its candidates: where both models have
        // the same ones, either gives the same action and the same draws.
        // PERF: so when they agree in every signalled lane, the confidences (2·|A|
        // exponentials per lane) are not computed (`tics bench`, sorting FB+PU).
        let disagree = has_signal & !signal_ties.simd_eq(task_ties);
        if disagree.to_bitmask() == 0 {
            return task_ties.round_int().to_array();
        }
        let (kappa_task, kappa_im) = if plan.im_only {
            (Wide::splat(0.0), Wide::splat(0.0))
        } else {
            (confidence(&task[..n]), confidence(&signal[..n]))
        };
        let use_im = instruction_model_acts(plan.im_only, has_signal, kappa_task, kappa_im);
        use_im.select(signal_ties, task_ties).round_int().to_array()
    }

    /// Runs the sessions still in lanes to their ends one at a time, as the reference engine
    /// does (the same phases, so the same bits); returns the steps taken.
    fn finish_alone<L: Learner, R: Recording>(
        &mut self,
        plan: &Plan,
        curves: &mut CurveAccumulator,
        mut done: impl FnMut(&mut Session),
    ) -> u64 {
        let mut steps = 0;
        for l in lanes(self.active) {
            let session = &mut self.sessions[l];
            let before = session.steps();
            let mut shown = self.shown[l];
            while !matches!(
                reference::step_observed::<L, R>(plan, session, shown, curves),
                Progress::Finished(_)
            ) {
                shown = session.observe::<L>(plan);
            }
            steps += session.steps() - before;
            done(session);
        }
        self.active = 0;
        steps
    }

    /// One step of every active lane. Finished sessions are handed to `done`, and their lanes
    /// refilled from `queue`. `VARIANTS` is whether the plan has a learner variant
    /// (`contingency = weighted`, `feedback-update = coach`): without, its tests fold away.
    ///
    /// PERF: the variants' tests and calls in the lane's pass cost the default's step some
    /// 10 % of its instructions (`benches/instructions.sh`, sorting FB+PU), so it has a copy
    /// of its own.
    fn step<L: Learner, R: Recording, const VARIANTS: bool>(
        &mut self,
        plan: &Plan,
        queue: &Queue,
        curves: &mut CurveAccumulator,
        mut done: impl FnMut(&mut Session),
    ) {
        let n = plan.domain.n_actions;
        let signalled = if L::INSTRUCTED { self.signalled() } else { 0 };
        let mut ties = self.decide::<L>(plan, signalled);
        // Under `contingency = weighted`, the lanes whose state has seen several signals
        // decide in their own pass, by the kernels over `f32`: the mixture's signals and
        // weights differ from lane to lane.
        let mut mixed: LaneSet = 0;
        if L::INSTRUCTED && VARIANTS && plan.weighted {
            for l in lanes(signalled) {
                let session = &self.sessions[l];
                if session.mixed(plan, self.shown[l]) {
                    mixed |= 1 << l;
                    ties[l] = session.decide_mixed(plan) as i32;
                }
            }
        }

        // Phases 3, 4 and 6, per lane: the action, the domain's response, the feedback, what
        // phase 5 reads and where it writes; the step's bookkeeping; and phase 1 of the
        // lane's next step. None of these reads or writes what phase 5 writes (`V`, `p`, and
        // `p_I` under PU), so running them first changes nothing.
        //
        // A learner without a critic has no TD error (δ = 0): its phase 5 is one addition per
        // lane (q-robot's, one step towards the feedback per table), done in the lane's pass
        // with the same kernels over `f32` — the same arithmetic, so the same bits.
        // PERF: gathering and scattering for it cost more than the addition
        // (`benches/instructions.sh`, sorting FB+PU).
        let mut reward = [0.0f32; WIDTH];
        let mut continues = [0.0f32; WIDTH];
        let mut feedback = [0.0f32; WIDTH];
        let mut v_here = [0.0f32; WIDTH];
        let mut v_next = [0.0f32; WIDTH];
        let mut p_old = [0.0f32; WIDTH];
        let mut p_signal_old = [0.0f32; WIDTH];
        let mut here = [0usize; WIDTH];
        let mut pair = [0usize; WIDTH];
        let mut signal_pair = [0usize; WIDTH];
        let pu_lanes = if L::PU { signalled & !mixed } else { 0 };
        let pu_mixed = if L::PU { mixed } else { 0 };
        let mut finished: LaneSet = 0;
        // A learner that asks reads in phase 1 the preferences phase 5 writes (its decision
        // confidence at `s_{t+1}`, which may be `s_t`), so with a critic its lanes observe
        // after phase 5's scatter.
        let defer = plan.asks && L::RL;
        let mut deferred: LaneSet = 0;
        for l in lanes(self.active) {
            let session = &mut self.sessions[l];
            let action = session.act::<L>(plan, ties[l] as u32);
            let out = session.outcome::<L>(plan, action);
            if has(pu_mixed, l) {
                // The weights of `s_t` before this lane observes its next state, which may
                // be `s_t` again with one more count.
                session.fill_credit(self.shown[l]);
            }
            // COACH changes the rest of the row here, from the row as it was, and leaves its
            // term for `a_t` to the actor change below: phase 5 writes only `p(s_t, a_t)`.
            let feedback_term = if L::FB && VARIANTS && plan.coach && out.feedback_given {
                let mirror = if L::PU { self.shown[l] } else { NO_SIGNAL };
                session.coach(plan, action, out.feedback, mirror, has(pu_mixed, l))
            } else {
                out.feedback
            };
            let s = session.learner as usize;
            let sa = s * n + action as usize;
            let ia = self.shown[l] as usize * n + action as usize;
            // SAFETY (all reads and writes): `s` and `out.next_learner` are learner states,
            // `action` an action of the plan's domain and a shown signal below `|I|` (see
            // `super::at`); `V` is read with RL only and `p_I` with PU or RU only, the models
            // that have them.
            unsafe {
                if L::Q {
                    if out.feedback_given {
                        let q = at_mut(&mut session.p, sa);
                        *q = towards(*q, out.feedback, plan.q_rate);
                        if L::RU && self.shown[l] != NO_SIGNAL {
                            let q_signal = at_mut(&mut session.p_signal, ia);
                            *q_signal = towards(*q_signal, out.feedback, plan.q_rate);
                        }
                    }
                } else if L::RL {
                    here[l] = s;
                    pair[l] = sa;
                    signal_pair[l] = ia;
                    reward[l] = out.reward;
                    continues[l] = if out.outcome.is_terminal() { 0.0 } else { 1.0 };
                    feedback[l] = feedback_term;
                    v_here[l] = at(&session.v, s);
                    v_next[l] = at(&session.v, out.next_learner as usize);
                    p_old[l] = at(&session.p, sa);
                    if has(pu_lanes, l) {
                        p_signal_old[l] = at(&session.p_signal, ia);
                    }
                } else {
                    let change = actor_change(0.0, feedback_term, plan.params.beta);
                    *at_mut(&mut session.p, sa) += change;
                    if has(pu_lanes, l) {
                        let p_signal = at_mut(&mut session.p_signal, ia);
                        *p_signal = pu(*p_signal, change);
                    }
                }
            }
            if has(pu_mixed, l) && !L::RL {
                let change = actor_change(0.0, feedback_term, plan.params.beta);
                session.pu_credited(plan, action, change);
            }
            match session.finish_step::<L, R>(plan, self.shown[l], &out, curves) {
                Progress::Finished(_) => finished |= 1 << l,
                _ if defer => deferred |= 1 << l,
                _ => self.observe::<L>(plan, l),
            }
        }

        if L::RL {
            // Phase 5, over lanes: TD error, critic, actor change, PU.
            let v_here = Wide::new(v_here);
            let delta = td_error(
                Wide::new(reward),
                Wide::new(v_next),
                v_here,
                Wide::new(continues),
                Wide::splat(plan.params.gamma),
            );
            let v_new = critic(v_here, delta, Wide::splat(plan.params.alpha)).to_array();
            let change = actor_change(delta, Wide::new(feedback), Wide::splat(plan.params.beta));
            let p_new = (Wide::new(p_old) + change).to_array();
            let p_signal_new = pu(Wide::new(p_signal_old), change).to_array();
            let change = change.to_array();
            // Phase 5's scatter.
            for l in lanes(self.active) {
                let session = &mut self.sessions[l];
                // SAFETY (all writes): the entries read above.
                unsafe {
                    *at_mut(&mut session.v, here[l]) = v_new[l];
                    *at_mut(&mut session.p, pair[l]) = p_new[l];
                    if has(pu_lanes, l) {
                        *at_mut(&mut session.p_signal, signal_pair[l]) = p_signal_new[l];
                    }
                }
                if has(pu_mixed, l) {
                    let action = (pair[l] - here[l] * n) as u8;
                    session.pu_credited(plan, action, change[l]);
                }
            }
        }
        for l in lanes(deferred) {
            self.observe::<L>(plan, l);
        }
        // A finished lane takes the next session.
        for l in lanes(finished) {
            done(&mut self.sessions[l]);
            match queue.take() {
                Some(index) => {
                    self.sessions[l].begin(plan, index);
                    self.observe::<L>(plan, l);
                }
                None => self.active &= !(1 << l),
            }
        }
    }
}

/// A worker: keeps its lanes filled from the queue until it runs dry; `None` when it found
/// no session to run.
pub(crate) fn work<L: Learner, R: Recording>(
    plan: &Plan,
    queue: &Queue,
    progress: Option<&(dyn Fn(u64) + Sync)>,
) -> Option<WorkerOutput> {
    let first = queue.take()?;
    let started = Instant::now();
    let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
    let mut lanes_ = Lanes::new(plan);
    let mut sessions: Vec<SessionResult> = Vec::new();
    let mut episodes: Vec<SessionEpisodes> = Vec::new();
    let mut lane_steps = 0u64;
    let pending = std::iter::once(first).chain(std::iter::from_fn(|| queue.take()));
    for (l, index) in pending.take(WIDTH).enumerate() {
        lanes_.sessions[l].begin(plan, index);
        lanes_.active |= 1 << l;
        lanes_.observe::<L>(plan, l);
    }
    let mut done = |session: &mut Session| {
        if let Some(report) = progress {
            report(session.steps());
        }
        sessions.push(session.result(plan));
        if R::ON {
            episodes.push(session.take_episodes());
        }
    };
    while lanes_.active != 0 {
        if lanes_.active.count_ones() <= TAIL_LANES {
            lane_steps += lanes_.finish_alone::<L, R>(plan, &mut curves, &mut done);
            break;
        }
        if plan.weighted || plan.coach {
            lanes_.step::<L, R, true>(plan, queue, &mut curves, &mut done);
        } else {
            lanes_.step::<L, R, false>(plan, queue, &mut curves, &mut done);
        }
        lane_steps += WIDTH as u64;
    }
    Some(WorkerOutput {
        sessions,
        episodes,
        curves,
        lane_steps,
        started,
    })
}
