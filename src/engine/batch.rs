//! The batch engine: [`WIDTH`] sessions stepped in lockstep, one per SIMD lane.
//!
//! Each lane owns a [`Session`] (its tables and stream). A step runs the scalar phases lane by
//! lane and the arithmetic phases once for all lanes: preferences are gathered into one
//! vector per action, the same generic kernels as the reference engine's run on [`Wide`]
//! values, and results are scattered back. Lanes without a session are masked out of every
//! scatter; when a lane's session ends, it takes the next pending session from the queue at
//! once, so lanes stay busy until the queue runs dry.

use super::{Plan, Progress, Queue, Session, StepOutcome, WorkerOutput};
use crate::config::Interpretation;
use crate::contingency::NO_SIGNAL;
use crate::domain::{Outcome, MAX_ACTIONS};
use crate::instruction::pu;
use crate::lane::{Lane, Wide, WIDTH};
use crate::metrics::CurveAccumulator;
use crate::shaping::{candidates, confidence, greedy_value, instruction_model_acts};
use crate::task_model::{actor_change, critic, td_error};
use wide::f32x8;

/// A bit per lane.
type LaneSet = u32;

// The gather transposes 8×8 blocks: two per vector, one row per action.
const _: () = assert!(WIDTH == 16 && MAX_ACTIONS == 8);

fn lanes(set: LaneSet) -> impl Iterator<Item = usize> {
    let mut rest = set;
    std::iter::from_fn(move || {
        (rest != 0).then(|| {
            let lane = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            lane
        })
    })
}

const ZERO_ROW: [f32; MAX_ACTIONS] = [0.0; MAX_ACTIONS];

/// Turns `WIDTH` rows of `N` values into `MAX_ACTIONS` lane vectors (zeros beyond `N`).
///
/// PERF: a row is one short load and each half of the lanes one 8×8 transpose, in place of
/// `WIDTH × N` scalar moves; the row length is a constant so the loads are not `memcpy`
/// calls (`cargo bench`, group `sorting FB+PU`).
#[inline(always)]
fn transpose_rows<const N: usize>(rows: &[&[f32]; WIDTH]) -> [Wide; MAX_ACTIONS] {
    let load = |row: &[f32]| {
        let mut values = [0.0f32; MAX_ACTIONS];
        values[..N].copy_from_slice(&row[..N]);
        f32x8::new(values)
    };
    let low = f32x8::transpose(std::array::from_fn(|l| load(rows[l])));
    let high = f32x8::transpose(std::array::from_fn(|l| load(rows[l + WIDTH / 2])));
    std::array::from_fn(|a| wide::bytemuck::cast([low[a], high[a]]))
}

/// `WIDTH` sessions and the lane registers of the step in flight.
struct Lanes {
    sessions: Vec<Session>,
    active: LaneSet,
    shown: [u8; WIDTH],
    state: [u32; WIDTH],
    out: [StepOutcome; WIDTH],
}

impl Lanes {
    fn new(plan: &Plan) -> Self {
        let idle = StepOutcome {
            action: 0,
            next: 0,
            reward: 0.0,
            outcome: Outcome::Continue,
            feedback: 0.0,
            feedback_given: false,
        };
        Lanes {
            sessions: (0..WIDTH).map(|_| Session::new(plan)).collect(),
            active: 0,
            shown: [NO_SIGNAL; WIDTH],
            state: [0; WIDTH],
            out: [idle; WIDTH],
        }
    }

    /// Gathers one row of `n` values per lane (`None`: zeros) into one vector per action.
    #[inline(always)]
    fn gather_rows(
        &self,
        table: impl Fn(&Session) -> &[f32],
        rows: &[Option<usize>; WIDTH],
        n: usize,
    ) -> [Wide; MAX_ACTIONS] {
        let slices: [&[f32]; WIDTH] = std::array::from_fn(|l| match rows[l] {
            Some(r) if self.active >> l & 1 == 1 => &table(&self.sessions[l])[r * n..(r + 1) * n],
            _ => &ZERO_ROW[..n],
        });
        match n {
            MAX_ACTIONS => transpose_rows::<MAX_ACTIONS>(&slices),
            4 => transpose_rows::<4>(&slices),
            _ => std::array::from_fn(|a| {
                Wide::new(std::array::from_fn(|l| {
                    slices[l].get(a).copied().unwrap_or(0.0)
                }))
            }),
        }
    }

    /// One step of every active lane; returns the lanes whose session finished.
    fn step(&mut self, plan: &Plan, curves: &mut CurveAccumulator) -> LaneSet {
        let n = plan.domain.n_actions;
        let pu_model = plan.interpretation == Some(Interpretation::Pu);

        // Phase 1, per lane: teacher and contingency model.
        let mut signalled: LaneSet = 0;
        for l in lanes(self.active) {
            let session = &mut self.sessions[l];
            self.shown[l] = session.observe(plan);
            self.state[l] = session.state;
            signalled |= u32::from(self.shown[l] != NO_SIGNAL) << l;
        }

        // Phase 2, over lanes: which model acts, and its greedy candidates.
        let state_rows = self.state.map(|s| Some(s as usize));
        let task = self.gather_rows(|s| &s.p, &state_rows, n);
        let prefs = if signalled != 0 {
            let signal_rows: [Option<usize>; WIDTH] = std::array::from_fn(|l| {
                (signalled >> l & 1 == 1).then_some(self.shown[l] as usize)
            });
            let signal = self.gather_rows(|s| &s.p_signal, &signal_rows, n);
            let has_signal = Wide::new(std::array::from_fn(|l| (signalled >> l & 1) as f32))
                .gt(Wide::splat(0.5));
            let (kappa_task, kappa_im) = if plan.im_only {
                (Wide::splat(0.0), Wide::splat(0.0))
            } else {
                (confidence(&task[..n]), confidence(&signal[..n]))
            };
            let use_im = instruction_model_acts(plan.im_only, has_signal, kappa_task, kappa_im);
            std::array::from_fn(|a| Wide::select(use_im, signal[a], task[a]))
        } else {
            task
        };
        let ties = candidates(&prefs[..n], greedy_value(&prefs[..n])).to_array();

        // Phases 3 and 4, per lane: the action, the domain's response, the feedback; and
        // the gather of what phase 5 reads.
        let mut reward = [0.0f32; WIDTH];
        let mut continues = [0.0f32; WIDTH];
        let mut feedback = [0.0f32; WIDTH];
        let mut v_here = [0.0f32; WIDTH];
        let mut v_next = [0.0f32; WIDTH];
        let mut p_old = [0.0f32; WIDTH];
        let mut p_signal_old = [0.0f32; WIDTH];
        for l in lanes(self.active) {
            let session = &mut self.sessions[l];
            let action = session.act(plan, ties[l] as u32);
            let out = session.outcome(plan, action);
            let s = self.state[l] as usize;
            reward[l] = out.reward;
            continues[l] = if out.outcome.is_terminal() { 0.0 } else { 1.0 };
            feedback[l] = out.feedback;
            if plan.rl {
                v_here[l] = session.v[s];
                v_next[l] = session.v[out.next as usize];
            }
            p_old[l] = session.p[s * n + action as usize];
            if pu_model && signalled >> l & 1 == 1 {
                p_signal_old[l] = session.p_signal[self.shown[l] as usize * n + action as usize];
            }
            self.out[l] = out;
        }

        // Phase 5, over lanes: TD error, critic, actor change, PU.
        let (delta, v_new) = if plan.rl {
            let v_here = Wide::new(v_here);
            let delta = td_error(
                Wide::new(reward),
                Wide::new(v_next),
                v_here,
                Wide::new(continues),
                Wide::splat(plan.params.gamma),
            );
            (
                delta,
                critic(v_here, delta, Wide::splat(plan.params.alpha)).to_array(),
            )
        } else {
            (Wide::splat(0.0), [0.0; WIDTH])
        };
        let change = actor_change(delta, Wide::new(feedback), Wide::splat(plan.params.beta));
        let p_new = (Wide::new(p_old) + change).to_array();
        let p_signal_new = pu(Wide::new(p_signal_old), change).to_array();

        // Phase 6, per lane: scatter, RU and bookkeeping.
        let mut finished = 0;
        for l in lanes(self.active) {
            let session = &mut self.sessions[l];
            let out = self.out[l];
            let s = self.state[l] as usize;
            if plan.rl {
                session.v[s] = v_new[l];
            }
            session.p[s * n + out.action as usize] = p_new[l];
            if pu_model && signalled >> l & 1 == 1 {
                session.p_signal[self.shown[l] as usize * n + out.action as usize] =
                    p_signal_new[l];
            }
            if let Progress::Finished(_) = session.finish_step(plan, self.shown[l], &out, curves) {
                finished |= 1 << l;
            }
        }
        finished
    }
}

/// A worker: keeps its lanes filled from the queue until it runs dry.
pub(crate) fn work(
    plan: &Plan,
    queue: &Queue,
    progress: Option<&(dyn Fn(u64) + Sync)>,
) -> WorkerOutput {
    let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
    let mut lanes_ = Lanes::new(plan);
    let mut sessions = Vec::new();
    let mut lane_steps = 0u64;
    for l in 0..WIDTH {
        if let Some(index) = queue.take() {
            lanes_.sessions[l].begin(plan, index);
            lanes_.active |= 1 << l;
        }
    }
    while lanes_.active != 0 {
        let finished = lanes_.step(plan, &mut curves);
        lane_steps += WIDTH as u64;
        for l in lanes(finished) {
            let session = &mut lanes_.sessions[l];
            if let Some(report) = progress {
                report(session.steps());
            }
            sessions.push(session.result());
            match queue.take() {
                Some(index) => session.begin(plan, index),
                None => lanes_.active &= !(1 << l),
            }
        }
    }
    WorkerOutput {
        sessions,
        curves,
        lane_steps,
    }
}
