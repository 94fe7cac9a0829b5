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

/// A bit per lane.
type LaneSet = u32;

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

    /// Gathers `table[row(l)·n + a]` of every active lane into one vector per action.
    fn gather_rows(
        &self,
        table: impl Fn(&Session) -> &[f32],
        row: impl Fn(usize) -> Option<usize>,
        n: usize,
    ) -> [Wide; MAX_ACTIONS] {
        let mut cols = [[0.0f32; WIDTH]; MAX_ACTIONS];
        for l in lanes(self.active) {
            if let Some(r) = row(l) {
                let values = &table(&self.sessions[l])[r * n..(r + 1) * n];
                for (a, &x) in values.iter().enumerate() {
                    cols[a][l] = x;
                }
            }
        }
        cols.map(Wide::new)
    }

    /// One step of every active lane; returns the lanes whose session finished.
    fn step(&mut self, plan: &Plan, curves: &mut CurveAccumulator) -> LaneSet {
        let n = plan.domain.n_actions;

        // Phase 1, per lane: teacher and contingency model.
        for l in lanes(self.active) {
            self.shown[l] = self.sessions[l].observe(plan);
            self.state[l] = self.sessions[l].state;
        }

        // Phase 2, over lanes: which model acts, and its greedy candidates.
        let state = self.state;
        let task = self.gather_rows(|s| &s.p, |l| Some(state[l] as usize), n);
        let prefs = if plan.interpretation.is_some() {
            let shown = self.shown;
            let signal = self.gather_rows(
                |s| &s.p_signal,
                |l| (shown[l] != NO_SIGNAL).then_some(shown[l] as usize),
                n,
            );
            let has_signal = Wide::new(shown.map(|i| if i != NO_SIGNAL { 1.0 } else { 0.0 }))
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
        let mut ties = [0u32; WIDTH];
        candidates(&prefs[..n], greedy_value(&prefs[..n]), &mut ties);

        // Phases 3 and 4, per lane: the action, the domain's response, the feedback.
        for l in lanes(self.active) {
            let session = &mut self.sessions[l];
            let action = session.act(plan, ties[l]);
            self.out[l] = session.outcome(plan, action);
        }

        // Phase 5, over lanes: TD error, critic, actor change, PU.
        let out = &self.out;
        let column = |f: &dyn Fn(usize) -> f32| Wide::new(std::array::from_fn(f));
        let delta = if plan.rl {
            let sessions = &self.sessions;
            let reward = column(&|l| out[l].reward);
            let v_next = column(&|l| {
                sessions[l]
                    .v
                    .get(out[l].next as usize)
                    .copied()
                    .unwrap_or(0.0)
            });
            let v_here = column(&|l| sessions[l].v.get(state[l] as usize).copied().unwrap_or(0.0));
            let continues = column(&|l| {
                if out[l].outcome.is_terminal() {
                    0.0
                } else {
                    1.0
                }
            });
            let delta = td_error(
                reward,
                v_next,
                v_here,
                continues,
                Wide::splat(plan.params.gamma),
            );
            let v_new = critic(v_here, delta, Wide::splat(plan.params.alpha)).to_array();
            for l in lanes(self.active) {
                self.sessions[l].v[state[l] as usize] = v_new[l];
            }
            delta
        } else {
            Wide::splat(0.0)
        };
        let feedback = column(&|l| out[l].feedback);
        let change = actor_change(delta, feedback, Wide::splat(plan.params.beta));
        let sessions = &self.sessions;
        let pair = |l: usize| state[l] as usize * n + out[l].action as usize;
        let p_new =
            (column(&|l| sessions[l].p.get(pair(l)).copied().unwrap_or(0.0)) + change).to_array();
        for l in lanes(self.active) {
            let sa = pair(l);
            self.sessions[l].p[sa] = p_new[l];
        }
        if plan.interpretation == Some(Interpretation::Pu) {
            let shown = self.shown;
            let signalled = lanes(self.active)
                .filter(|&l| shown[l] != NO_SIGNAL)
                .fold(0, |set, l| set | 1 << l);
            let sessions = &self.sessions;
            let slot = |l: usize| shown[l] as usize * n + out[l].action as usize;
            let old = column(&|l| {
                if signalled >> l & 1 == 1 {
                    sessions[l].p_signal[slot(l)]
                } else {
                    0.0
                }
            });
            let new = pu(old, change).to_array();
            for l in lanes(signalled) {
                let ia = slot(l);
                self.sessions[l].p_signal[ia] = new[l];
            }
        }

        // Phase 6, per lane: RU and bookkeeping.
        let mut finished = 0;
        for l in lanes(self.active) {
            if let Progress::Finished(_) =
                self.sessions[l].finish_step(plan, self.shown[l], &self.out[l], curves)
            {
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
