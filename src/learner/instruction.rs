//! The Instruction Model (SPEC §4.3): what each signal means, `p_I(i,a)`.
//!
//! * PU (policy-based updating): whenever a signal `i*(s_t)` is shown, `p_I(i*, a_t) += Δ`,
//!   the very change the task model made to `p(s_t, a_t)`.
//! * RU (reward-based updating): signals are the states of a second actor-critic trained on
//!   `r_I` (reward with RL, plus feedback with FB) over consecutive signalled steps. The
//!   update for step `t` waits for `i*(s_{t+1})`, which is known only after the contingency
//!   update of step `t+1`; it is held as a [`Pending`] update. A terminal step needs no
//!   successor; a step whose successor shows no signal is dropped. When an episode is cut at
//!   `max_steps`, the last step's successor is the state it stopped in, read as it is (the
//!   teacher does not act there). The TD arithmetic is the task model's.

use crate::lane::Lane;
use crate::learner::task_model::{critic, td_error, Params};

/// PU: the instruction model's new preference.
#[inline(always)]
pub fn pu<L: Lane>(p_signal: L, change: L) -> L {
    p_signal + change
}

/// An RU update waiting for the next step's signal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pending {
    pub signal: u8,
    pub action: u8,
    pub reward: f32,
}

/// RU: updates `V_I` and `p_I` (row-major, `n_actions` per signal) for the step that showed
/// `signal` and did `action`, with `next` the successor's signal (`None` when terminal).
pub fn ru(
    v: &mut [f32],
    p: &mut [f32],
    n_actions: usize,
    step: Pending,
    next: Option<u8>,
    params: Params,
) {
    let i = step.signal as usize;
    let (v_next, continues) = match next {
        Some(j) => (v[j as usize], 1.0),
        None => (0.0, 0.0),
    };
    let delta = td_error(step.reward, v_next, v[i], continues, params.gamma);
    v[i] = critic(v[i], delta, params.alpha);
    let pa = i * n_actions + step.action as usize;
    p[pa] += params.beta * delta;
}

#[cfg(test)]
mod tests {
    use super::*;

    const PARAMS: Params = Params {
        gamma: 0.9,
        alpha: 0.1,
        beta: 0.1,
    };

    #[test]
    fn pu_mirrors_the_task_change() {
        assert_eq!(pu(0.25f32, 0.1), 0.25 + 0.1);
    }

    #[test]
    fn ru_step_between_two_signalled_states() {
        let mut v = vec![0.5, 0.2, 0.0];
        let mut p = vec![0.0; 3 * 2];
        let step = Pending {
            signal: 1,
            action: 1,
            reward: -0.1,
        };
        ru(&mut v, &mut p, 2, step, Some(0), PARAMS);
        // δ = −0.1 + 0.9·0.5 − 0.2 = 0.15
        assert!((v[1] - 0.215).abs() < 1e-6);
        assert!((p[3] - 0.015).abs() < 1e-6);
        assert_eq!((v[0], p[2]), (0.5, 0.0));
    }

    #[test]
    fn ru_terminal_step_needs_no_successor() {
        let mut v = vec![0.0, 0.4];
        let mut p = vec![0.0; 4];
        ru(
            &mut v,
            &mut p,
            2,
            Pending {
                signal: 1,
                action: 0,
                reward: 2.0,
            },
            None,
            PARAMS,
        );
        // δ = 2 − 0.4 = 1.6
        assert!((v[1] - 0.56).abs() < 1e-6);
        assert!((p[2] - 0.16).abs() < 1e-6);
    }
}
