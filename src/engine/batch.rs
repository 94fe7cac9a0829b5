//! The batch engine: [`WIDTH`] sessions stepped in lockstep, one per SIMD lane.
//!
//! Each lane owns a [`Session`] (its tables and stream). A step decides for all lanes at once,
//! 8 lanes to a vector: the policy rows are gathered into one vector per action, the same
//! generic kernels as the reference engine's run on them, and each lane's greedy candidates
//! go back to its own pass. Lanes without a session are left out of every pass; when a lane's session
//! ends, it takes the next pending session from the queue at once, so lanes stay busy until
//! the queue runs dry.
//!
//! A lane's scalar work for a step is done in one visit: it acts, learns, finishes the step
//! and already observes its next state (phase 1 of the following step), in the reference
//! engine's order and with its kernels over `f32`. Only the decision — the gathers of the
//! policy rows, the greedy candidates and the confidences — runs over all lanes at once.
//!
//! Every step is generic over the [`Learner`]: each model gets its own copy, with no test of
//! its components left in it.

use super::episodes::{Recording, SessionEpisodes};
use super::plan::{at, at_mut};
use super::{reference, Plan, Progress, Queue, Session, WorkerOutput};
use crate::domain::MAX_ACTIONS;
use crate::lane::WIDTH;
use crate::learner::contingency::NO_SIGNAL;
use crate::learner::instruction::pu;
use crate::learner::q_robot::towards;
use crate::learner::shaping::{
    confidence, greedy_value, instruction_model_acts, instruction_model_acts_at_ties,
    instruction_model_acts_bounded,
};
use crate::learner::task_model::{actor_change, critic, td_error};
use crate::learner::Learner;
use crate::measure::{CurveAccumulator, SessionResult};
use std::time::Instant;

use wide::{f32x8, i32x8, u8x16};

/// A bit per lane.
type LaneSet = u32;

/// Once the queue is dry and this few sessions are left, a worker finishes them one at a
/// time: a lockstep step costs its vector work for all lanes however few are busy.
///
/// PERF: `tics run --domain maze --model RL+PU --instruction-rate 0.3`, whose few very long
/// sessions otherwise keep a worker stepping nearly empty vectors.
const TAIL_LANES: u32 = 3;

// The lanes decide in two halves of 8, one AVX2 register per action; `signalled` compares
// the lanes' signals as one vector of 16 bytes.
const _: () = assert!(WIDTH == 2 * HALF && MAX_ACTIONS <= 2 * BLOCK);

/// The lanes one decision vector carries.
const HALF: usize = 8;

/// Half the lanes, as the decision sees them.
///
/// PERF: with one register per action, a policy row of 8 actions fits the 16 AVX2 registers;
/// in vectors of all 16 lanes (two registers each), the decision spilled every row to the
/// stack (`benches/instructions.sh`, sorting FB+PU).
type Half = f32x8;

/// The actions an 8×8 transpose gathers.
const BLOCK: usize = 8;

/// Turns [`HALF`] rows of `N` values into one lane vector per action.
///
/// PERF: a row is a few short loads and each block of 8 actions one 8×8 transpose, in place
/// of `HALF × N` scalar moves; `N` is a constant, so the loads are not `memcpy` calls
/// (`benches/instructions.sh`).
///
/// # Safety
/// Each of `rows` points at `N` readable values.
#[inline(always)]
unsafe fn transpose_rows<const N: usize>(rows: &[*const f32; HALF]) -> [Half; N] {
    let mut out = [Half::splat(0.0); N];
    for block in (0..N).step_by(BLOCK) {
        let width = (N - block).min(BLOCK);
        #[cfg(target_feature = "avx")]
        if width == 4 {
            // SAFETY: the caller's; `block + 4 ≤ N`.
            out[block..block + 4].copy_from_slice(&unsafe {
                transpose_four(&rows.map(|row| row.wrapping_add(block)))
            });
            continue;
        }
        let load = |row: *const f32| {
            let mut values = [0.0f32; BLOCK];
            // SAFETY: the caller's; `block + width ≤ N`.
            values[..width]
                .copy_from_slice(unsafe { std::slice::from_raw_parts(row.add(block), width) });
            Half::new(values)
        };
        let columns = Half::transpose(std::array::from_fn(|l| load(rows[l])));
        out[block..block + width].copy_from_slice(&columns[..width]);
    }
    out
}

/// Four values of each of [`HALF`] rows as one lane vector per value: a register holds
/// rows `l` and `l + 4`, and one transpose of 4×4 within both halves of the registers gives
/// all four columns.
///
/// PERF: 16 instructions where the 8×8 transpose of rows padded with zeros takes some 28, in
/// a maze step's every decision (`benches/instructions.sh`, maze RL+PU and maze FB).
///
/// # Safety
/// Each of `rows` points at 4 readable values.
#[cfg(target_feature = "avx")]
#[inline(always)]
unsafe fn transpose_four(rows: &[*const f32; HALF]) -> [Half; 4] {
    use std::arch::x86_64::{
        _mm256_castpd_ps, _mm256_castps128_ps256, _mm256_castps_pd, _mm256_insertf128_ps,
        _mm256_unpackhi_pd, _mm256_unpackhi_ps, _mm256_unpacklo_pd, _mm256_unpacklo_ps,
        _mm_loadu_ps,
    };
    // SAFETY: the caller's; the target has AVX.
    unsafe {
        let pair = |l: usize| {
            let low = _mm256_castps128_ps256(_mm_loadu_ps(rows[l]));
            _mm256_insertf128_ps::<1>(low, _mm_loadu_ps(rows[l + 4]))
        };
        let (r0, r1, r2, r3) = (pair(0), pair(1), pair(2), pair(3));
        // Values 0 and 1 of rows 0 and 1, interleaved; then values 2 and 3; likewise for
        // rows 2 and 3.
        let (t0, t1) = (_mm256_unpacklo_ps(r0, r1), _mm256_unpackhi_ps(r0, r1));
        let (t2, t3) = (_mm256_unpacklo_ps(r2, r3), _mm256_unpackhi_ps(r2, r3));
        let low = |a, b| {
            Half::from(_mm256_castpd_ps(_mm256_unpacklo_pd(
                _mm256_castps_pd(a),
                _mm256_castps_pd(b),
            )))
        };
        let high = |a, b| {
            Half::from(_mm256_castpd_ps(_mm256_unpackhi_pd(
                _mm256_castps_pd(a),
                _mm256_castps_pd(b),
            )))
        };
        [low(t0, t2), high(t0, t2), low(t1, t3), high(t1, t3)]
    }
}

/// [`transpose_rows`] for `n ≤ N` values a row, read one by one (zeros beyond `n`): the
/// numbers of actions without a copy of their own.
///
/// # Safety
/// Each of `rows` points at `n` readable values.
#[inline(always)]
unsafe fn load_rows<const N: usize>(rows: &[*const f32; HALF], n: usize) -> [Half; N] {
    std::array::from_fn(|a| {
        Half::new(std::array::from_fn(|l| {
            if a < n {
                // SAFETY: the caller's.
                unsafe { *rows[l].add(a) }
            } else {
                0.0
            }
        }))
    })
}

/// The rows of [`HALF`] lanes as one lane vector per action: by [`transpose_rows`] for a
/// domain of exactly `N` actions (`EXACT`), else by [`load_rows`] for its `n`.
///
/// # Safety
/// Each of `rows` points at `n` readable values (`N` when `EXACT`).
#[inline(always)]
unsafe fn gather<const N: usize, const EXACT: bool>(
    rows: &[*const f32; HALF],
    n: usize,
) -> [Half; N] {
    // SAFETY: the caller's.
    unsafe {
        if EXACT {
            transpose_rows(rows)
        } else {
            load_rows(rows, n)
        }
    }
}

/// The lanes of `set`, bits `0..8`, as an all-ones/all-zeros mask vector.
#[inline(always)]
fn half_mask(set: LaneSet) -> Half {
    let bits = i32x8::new(std::array::from_fn(|l| 1 << l));
    let on = (i32x8::splat(set as i32) & bits).simd_eq(bits);
    wide::bytemuck::cast(on)
}

/// The greedy candidates of `prefs`, the actions holding `best`, as action bits per lane:
/// the set of [`crate::learner::shaping::candidates`], as integers.
///
/// PERF: by Horner's rule from the last action, a lane's bits doubled and less its mask (−1
/// where the action holds `best`): no constant per action, where the sum of each action's bit
/// as a float broadcast one per action, and those constants spilled the rows' registers
/// (`benches/instructions.sh`).
#[inline(always)]
fn candidate_bits(prefs: &[Half], best: Half) -> i32x8 {
    prefs.iter().rev().fold(i32x8::splat(0), |bits, &x| {
        bits + bits - wide::bytemuck::cast::<Half, i32x8>(x.simd_eq(best))
    })
}

/// The lanes whose candidates `ties` are tied: more than one bit set.
#[inline(always)]
fn tied(ties: i32x8) -> Half {
    let rest = ties & (ties - i32x8::splat(1));
    !wide::bytemuck::cast::<i32x8, Half>(rest.simd_eq(i32x8::splat(0)))
}

/// `if_true`'s lanes where `mask` is set, else `if_false`'s.
#[inline(always)]
fn select_bits(mask: Half, if_true: i32x8, if_false: i32x8) -> i32x8 {
    wide::bytemuck::cast::<Half, i32x8>(mask).select(if_true, if_false)
}

/// Up to this many actions, the decision tries [`instruction_model_acts_bounded`] in line,
/// where the two models disagree; wider rows leave it to [`arbitrate`].
///
/// PERF (`benches/instructions.sh`): in maze RL+PU (4 actions) the models disagree in most
/// halves, and the call, with its rows passed through memory, cost some 3 instructions a
/// step; with 8 actions the rows take all 16 registers, and the bounds in line cost sorting
/// FB+PU's common path about 1.5 a step, where it rarely disagrees.
const BOUNDS_IN_LINE: usize = 4;

/// A half of lanes where SPEC §4.4's arbitration is not yet decided in every lane: what it
/// reads there.
#[derive(Clone, Copy)]
struct Disagreement<const N: usize> {
    task: [Half; N],
    task_ties: i32x8,
    signal: [Half; N],
    signal_ties: i32x8,
    has_signal: Half,
    /// Whether the instruction model acts, in the lanes decided so far.
    acts: Half,
    /// The disagreeing lanes not yet decided.
    left: Half,
}

/// SPEC §4.4's arbitration in the lanes of each half that are left to decide: whether the
/// instruction model acts, per half (meaningful in its disagreeing lanes).
///
/// PERF (`benches/instructions.sh`): out of line, so that the common step, where the models
/// agree, keeps no values for it. A half whose every open lane has one policy tied at its
/// top, as a row is until it is learned, is decided by the tie rule, one exponential; then
/// (for rows wider than [`BOUNDS_IN_LINE`], which tried them already) bounds on both
/// confidences from one exponential per policy; only the lanes both leave open compute both
/// confidences, 2·|A| exponentials. (Moving the lanes left in both halves into one vector,
/// so that the confidences ran once, cost more in the moves than it saved: maze RL+PU 178 →
/// 198 instructions per step.)
#[inline(never)]
fn arbitrate<const N: usize, const EXACT: bool>(
    halves: &[Option<Disagreement<N>>; WIDTH / HALF],
    n: usize,
) -> [Half; WIDTH / HALF] {
    let n = if EXACT { N } else { n };
    let mut acts = [Half::splat(0.0); WIDTH / HALF];
    // Per half, the lanes that need both confidences.
    let mut left = [0u32; WIDTH / HALF];
    for (h, half) in halves.iter().enumerate() {
        let Some(d) = half else { continue };
        acts[h] = d.acts;
        let mut open = d.left;
        // Only when it may spare the half the rest: every open lane tied.
        let untied = open & !(tied(d.task_ties) | tied(d.signal_ties));
        if untied.to_bitmask() == 0 {
            let (known, at_ties) = instruction_model_acts_at_ties(&d.task[..n], &d.signal[..n]);
            acts[h] = (open & known).select(d.has_signal & at_ties, acts[h]);
            open &= !known;
        }
        if N > BOUNDS_IN_LINE && open.to_bitmask() != 0 {
            let (known, bounded) = instruction_model_acts_bounded(&d.task[..n], &d.signal[..n]);
            acts[h] = (open & known).select(d.has_signal & bounded, acts[h]);
            open &= !known;
        }
        left[h] = open.to_bitmask();
    }
    for (h, half) in halves.iter().enumerate() {
        if let Some(d) = half.as_ref().filter(|_| left[h] != 0) {
            let both = instruction_model_acts(
                false,
                d.has_signal,
                confidence(&d.task[..n]),
                confidence(&d.signal[..n]),
            );
            acts[h] = half_mask(left[h]).select(both, acts[h]);
        }
    }
    acts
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

    /// Phase 1 for lane `l`, whose session stands at the start of a step (`VARIANTS`: as in
    /// [`Session::observe_in`]).
    #[inline(always)]
    fn observe<L: Learner, const VARIANTS: bool>(&mut self, plan: &Plan, l: usize) {
        self.shown[l] = self.sessions[l].observe_in::<L, VARIANTS>(plan);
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
    /// `INSTRUCTED`: the model decides between its Task and Instruction Models.
    #[inline(always)]
    fn decide<const INSTRUCTED: bool>(&self, plan: &Plan, signalled: LaneSet) -> [i32; WIDTH] {
        // PERF: the shipped domains' numbers of actions get a copy of the phase each, with
        // arrays of their own width, so the loops over actions unroll and their bit values
        // fold; any other number takes the general copy (`benches/instructions.sh`).
        match plan.domain.n_actions {
            4 => self.decide_among::<4, true, INSTRUCTED>(plan, signalled),
            8 => self.decide_among::<8, true, INSTRUCTED>(plan, signalled),
            9 => self.decide_among::<9, true, INSTRUCTED>(plan, signalled),
            _ => self.decide_among::<MAX_ACTIONS, false, INSTRUCTED>(plan, signalled),
        }
    }

    /// The task model's rows `p(o_t,·)` of lanes `h·8..h·8+8`, `N` actions each (`n` when
    /// not `EXACT`). An idle lane reads the row of the last state its session was in: it
    /// exists, and the lane's result is never used.
    #[inline(always)]
    fn task_rows<const N: usize, const EXACT: bool>(&self, h: usize, n: usize) -> [Half; N] {
        let rows = std::array::from_fn(|l| {
            let s = &self.sessions[h * HALF + l];
            s.p.as_ptr().wrapping_add(s.learner as usize * n)
        });
        // SAFETY: row `o_t` of `p` is `n` values of the table (see `super::at`).
        unsafe { gather::<N, EXACT>(&rows, n) }
    }

    /// The instruction model's rows `p_I(i*(s_t),·)` of lanes `h·8..h·8+8`, from each lane's
    /// [`Lanes::signal_rows_read`].
    #[inline(always)]
    fn signal_rows<const N: usize, const EXACT: bool>(
        &self,
        h: usize,
        n: usize,
        read: u8x16,
    ) -> [Half; N] {
        let shown = read.to_array();
        let rows = std::array::from_fn(|l| {
            let s = &self.sessions[h * HALF + l];
            s.p_signal
                .as_ptr()
                .wrapping_add(shown[h * HALF + l] as usize * n)
        });
        // SAFETY: a shown signal is below `|I|`, so its row of `p_I` is `n` values of the
        // table, which has `|I|` rows whenever signals are shown (see `super::at`).
        unsafe { gather::<N, EXACT>(&rows, n) }
    }

    /// The row of `p_I` each lane's decision reads: `i*(s_t)`, or row 0 for a lane that
    /// shows no signal, whose values are not used. An idle lane shows what its session last
    /// showed, a signal of the plan or none.
    ///
    /// PERF: the rows are chosen for all lanes at once, without a branch per lane; from the
    /// shown bytes alone, where masking them by the signalled lanes' bits cost a dozen
    /// instructions a decision (`benches/instructions.sh`).
    #[inline(always)]
    fn signal_rows_read(&self) -> u8x16 {
        let shown = u8x16::new(self.shown);
        shown & !shown.simd_eq(u8x16::splat(NO_SIGNAL))
    }

    /// Phase 2 for lanes `h·8..h·8+8`: the task model's candidates, or those of the model
    /// that acts where only one is signalled or both agree; and, where they differ and the
    /// rule arbitrates, what the arbitration reads, into `disagreement` (which stays `None`
    /// otherwise).
    ///
    /// PERF: written in place, where an `Option` of the rows returned and moved into the
    /// halves' array was copied whole, `None` or not: some 70 instructions a lockstep of
    /// sorting FB+PU (`benches/instructions.sh`).
    #[inline(always)]
    fn decide_half<const N: usize, const EXACT: bool, const INSTRUCTED: bool>(
        &self,
        plan: &Plan,
        h: usize,
        n: usize,
        signalled: LaneSet,
        read: u8x16,
        disagreement: &mut Option<Disagreement<N>>,
    ) -> i32x8 {
        let task = self.task_rows::<N, EXACT>(h, n);
        let task_ties = candidate_bits(&task[..n], greedy_value(&task[..n]));
        let here = signalled >> (h * HALF) & 0xff;
        if !INSTRUCTED || here == 0 {
            return task_ties;
        }
        let signal = self.signal_rows::<N, EXACT>(h, n, read);
        let signal_ties = candidate_bits(&signal[..n], greedy_value(&signal[..n]));
        let has_signal = half_mask(here);
        // The choice of model only matters through its candidates: where both models have
        // the same ones, either gives the same action and the same draws.
        // PERF: so when they agree in every signalled lane, the confidences (2·|A|
        // exponentials per lane) are not computed (`tics bench`, sorting FB+PU).
        let disagree =
            has_signal & !wide::bytemuck::cast::<i32x8, Half>(signal_ties.simd_eq(task_ties));
        if disagree.to_bitmask() == 0 {
            task_ties
        } else if plan.im_only {
            select_bits(has_signal, signal_ties, task_ties)
        } else {
            let mut acts = Half::splat(0.0);
            let mut left = disagree;
            if N <= BOUNDS_IN_LINE {
                let (known, bounded) = instruction_model_acts_bounded(&task[..n], &signal[..n]);
                acts = has_signal & bounded;
                left = disagree & !known;
                if left.to_bitmask() == 0 {
                    return select_bits(acts, signal_ties, task_ties);
                }
            }
            *disagreement = Some(Disagreement {
                task,
                task_ties,
                signal,
                signal_ties,
                has_signal,
                acts,
                left,
            });
            task_ties
        }
    }

    /// [`Lanes::decide`] for a domain of `N` actions (`EXACT`), or of at most `N`.
    ///
    /// PERF: out of line and generic over the width only, so the eleven models' steps share
    /// a handful of copies (compile time).
    #[inline(never)]
    fn decide_among<const N: usize, const EXACT: bool, const INSTRUCTED: bool>(
        &self,
        plan: &Plan,
        signalled: LaneSet,
    ) -> [i32; WIDTH] {
        let n = if EXACT { N } else { plan.domain.n_actions };
        let read = self.signal_rows_read();
        // PERF: the halves spelled out rather than looped over, so that each lane's place in
        // `sessions` is a constant (`benches/instructions.sh`).
        let mut disagreements = [None, None];
        let [low_disagreement, high_disagreement] = &mut disagreements;
        let mut chosen = [
            self.decide_half::<N, EXACT, INSTRUCTED>(plan, 0, n, signalled, read, low_disagreement),
            self.decide_half::<N, EXACT, INSTRUCTED>(
                plan,
                1,
                n,
                signalled,
                read,
                high_disagreement,
            ),
        ];
        if disagreements.iter().any(Option::is_some) {
            let acts = arbitrate::<N, EXACT>(&disagreements, n);
            for (h, d) in disagreements.iter().enumerate() {
                if let Some(d) = d {
                    chosen[h] = select_bits(acts[h], d.signal_ties, d.task_ties);
                }
            }
        }
        let mut ties = [0i32; WIDTH];
        for (h, half) in chosen.iter().enumerate() {
            ties[h * HALF..(h + 1) * HALF].copy_from_slice(&half.to_array());
        }
        ties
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
    /// refilled from `queue`. `VARIANTS` is [`Plan::variants`]: without, the variants' tests
    /// fold away. `N` is the domain's number of actions, or 0 for the copy that reads it from
    /// the plan.
    ///
    /// PERF: the variants' tests and calls in the lane's pass cost the default's step some
    /// 10 % of its instructions (`benches/instructions.sh`, sorting FB+PU), so it has a copy
    /// of its own.
    fn step<L: Learner, R: Recording, const VARIANTS: bool, const N: usize>(
        &mut self,
        plan: &Plan,
        queue: &Queue,
        curves: &mut CurveAccumulator,
        mut done: impl FnMut(&mut Session),
    ) {
        debug_assert!(N == 0 || N == plan.domain.n_actions);
        let n = if N == 0 { plan.domain.n_actions } else { N };
        let signalled = if L::INSTRUCTED { self.signalled() } else { 0 };
        // q-robot's Task Model acts alone.
        let mut ties = if L::INSTRUCTED && !L::Q {
            self.decide::<true>(plan, signalled)
        } else {
            self.decide::<false>(plan, signalled)
        };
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

        // Phases 3 to 6, per lane: the action, the domain's response, the feedback, the
        // learning, the step's bookkeeping, and phase 1 of the lane's next step — the
        // reference engine's order, with the learning arithmetic over `f32`, so the same bits.
        // PERF: gathering the TD error's inputs into lanes and scattering its results back
        // cost more than the few scalar operations it saves (`benches/instructions.sh`, maze
        // RL+PU).
        let pu_lanes = if L::PU { signalled & !mixed } else { 0 };
        let pu_mixed = if L::PU { mixed } else { 0 };
        let mut finished: LaneSet = 0;
        for l in lanes(self.active) {
            let session = &mut self.sessions[l];
            let shown = self.shown[l];
            let action = session.act::<L>(plan, ties[l] as u32);
            let out = session.outcome::<L>(plan, n, action);
            if has(pu_mixed, l) {
                // The weights of `s_t` before this lane observes its next state, which may
                // be `s_t` again with one more count.
                session.fill_credit(shown);
            }
            // COACH changes the rest of the row here, from the row as it was, and leaves its
            // term for `a_t` to the actor change below: phase 5 writes only `p(s_t, a_t)`.
            let feedback_term = if L::FB && VARIANTS && plan.coach && out.feedback_given {
                let mirror = if L::PU { shown } else { NO_SIGNAL };
                session.coach(plan, action, out.feedback, mirror, has(pu_mixed, l))
            } else {
                out.feedback
            };
            let s = session.learner as usize;
            let sa = s * n + action as usize;
            let ia = shown as usize * n + action as usize;
            // SAFETY (all reads and writes): `s` and `out.next_learner` are learner states,
            // `action` an action of the plan's domain and a shown signal below `|I|` (see
            // `super::at`); `V` is read with RL only and `p_I` with PU or RU only, the models
            // that have them.
            unsafe {
                if L::Q {
                    if out.feedback_given {
                        let q = at_mut(&mut session.p, sa);
                        *q = towards(*q, out.feedback, plan.q_rate);
                        if L::RU && shown != NO_SIGNAL {
                            let q_signal = at_mut(&mut session.p_signal, ia);
                            *q_signal = towards(*q_signal, out.feedback, plan.q_rate);
                        }
                    }
                } else {
                    let delta = if L::RL {
                        let v_here = at(&session.v, s);
                        let v_next = at(&session.v, out.next_learner as usize);
                        let gamma = plan.params.gamma;
                        // PERF: a copy per outcome, so that the common one's `V(s_{t+1})·1`,
                        // which is `V(s_{t+1})` exactly, folds away with its constant
                        // (`benches/instructions.sh`, maze RL+PU).
                        let delta = if out.outcome.is_terminal() {
                            td_error(out.reward, v_next, v_here, 0.0, gamma)
                        } else {
                            td_error(out.reward, v_next, v_here, 1.0, gamma)
                        };
                        *at_mut(&mut session.v, s) = critic(v_here, delta, plan.params.alpha);
                        delta
                    } else {
                        0.0
                    };
                    let change = actor_change(delta, feedback_term, plan.params.beta);
                    *at_mut(&mut session.p, sa) += change;
                    if has(pu_lanes, l) {
                        let p_signal = at_mut(&mut session.p_signal, ia);
                        *p_signal = pu(*p_signal, change);
                    } else if has(pu_mixed, l) {
                        session.pu_credited(plan, action, change);
                    }
                }
            }
            match session.finish_step::<L, R>(plan, shown, &out, curves) {
                Progress::Finished(_) => finished |= 1 << l,
                _ => self.observe::<L, VARIANTS>(plan, l),
            }
        }
        // A finished lane takes the next session.
        for l in lanes(finished) {
            done(&mut self.sessions[l]);
            match queue.take() {
                Some(index) => {
                    self.sessions[l].begin(plan, index);
                    self.observe::<L, VARIANTS>(plan, l);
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
        lanes_.observe::<L, true>(plan, l);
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
        // PERF: the default plans of the benchmarked domains' numbers of actions step in a
        // copy that knows it, where the table indices `s·|A| + a` are shifts and the register
        // that held `|A|` is free for the lane's pass (`benches/instructions.sh`). Only runs
        // that count nothing have those copies: the branch on a constant is resolved when
        // `work` is instantiated, so counting and recording runs (rare, and slower for their
        // counts anyway) do not compile two more steps each.
        if R::COUNTS || plan.variants {
            match plan.variants {
                true => lanes_.step::<L, R, true, 0>(plan, queue, &mut curves, &mut done),
                false => lanes_.step::<L, R, false, 0>(plan, queue, &mut curves, &mut done),
            }
        } else {
            match plan.domain.n_actions {
                4 => lanes_.step::<L, R, false, 4>(plan, queue, &mut curves, &mut done),
                8 => lanes_.step::<L, R, false, 8>(plan, queue, &mut curves, &mut done),
                _ => lanes_.step::<L, R, false, 0>(plan, queue, &mut curves, &mut done),
            }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::domain::{Criterion, Domain, Outcome};
    use crate::engine::episodes::Off;
    use crate::engine::SessionRange;
    use crate::learner::with_learner;

    /// A line of 30 cells walked by `n` actions — action `a` moves `a − n/2` cells, the
    /// goal at the right end — with the maze's step reward.
    fn line(n: usize) -> Domain {
        const NAMES: [&str; MAX_ACTIONS] = [
            "a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7", "a8", "a9", "a10", "a11", "a12", "a13",
            "a14", "a15",
        ];
        let cells = 30i64;
        let mut next = Vec::new();
        let mut reward = Vec::new();
        let mut outcome = Vec::new();
        for s in 0..cells {
            for a in 0..n as i64 {
                let to = (s + a - n as i64 / 2).clamp(0, cells - 1);
                let goal = to == cells - 1;
                next.push(to as u32);
                reward.push(if goal { 1.0 } else { -0.01 });
                outcome.push(if goal {
                    Outcome::Goal
                } else {
                    Outcome::Continue
                });
            }
        }
        Domain::from_tables(
            format!("line-{n}"),
            &NAMES[..n],
            next,
            reward,
            outcome,
            vec![0, 3, 7],
            Outcome::Goal,
            |horizon| {
                vec![Criterion {
                    name: "goal".into(),
                    outcome: Outcome::Goal,
                    max_steps: horizon,
                    per_start: false,
                }]
            },
            "test".into(),
        )
    }

    /// Numbers of actions without a copy of their own take the general one, and the
    /// shipped ones theirs: every model's sessions are the reference engine's, bit for bit.
    #[test]
    fn every_width_decides_as_the_reference_engine() {
        for n in [2, 4, 5, 8, 9, 12, 16] {
            let domain = line(n);
            for model in crate::config::Model::ALL {
                let config = Config {
                    model: model.parse().unwrap(),
                    sessions: 40,
                    episodes: 40,
                    max_steps: 200,
                    stable_episodes: 5,
                    instruction_rate: 0.8,
                    feedback_rate: 0.9,
                    ..Config::default()
                };
                let plan = Plan::new(&config, &domain);
                let run = |batch: bool| {
                    let queue = Queue::new(SessionRange::all(config.sessions));
                    let output = with_learner!(plan.model, L => if batch {
                        work::<L, Off>(&plan, &queue, None)
                    } else {
                        reference::work::<L, Off>(&plan, &queue, None)
                    });
                    let mut sessions = output.unwrap().sessions;
                    sessions.sort_unstable_by_key(|s| s.session);
                    sessions
                };
                let (reference, batch) = (run(false), run(true));
                assert_eq!(reference, batch, "{n} actions, {model}");
                assert!(reference.iter().any(|s| s.steps_total > 40), "{n} {model}");
            }
        }
    }
}
