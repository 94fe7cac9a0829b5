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
//!
//! # Weighted interpretation (`contingency = weighted`, SPEC §9.2; extends §4.3)
//!
//! Every signal `i` seen in `s_t` is credited with its weight `w_i = c(s_t,i) / Σ_j c(s_t,j)`
//! ([`crate::learner::contingency::credit`], the counts as they stand after step `t`'s
//! contingency update):
//!
//! * PU: `p_I(i, a_t) += w_i·Δ` for every such `i` ([`pu_weighted`]).
//! * RU: with `V̄_I(s_{t+1}) = Σ_j w_j(s_{t+1})·V_I(j)` the weighted mean over the successor's
//!   signals ([`weighted_value`]), for every signal `i` of `s_t`:
//!   `δ_i = r_I + γ·V̄_I(s_{t+1})·(1−terminal) − V_I(i)`, `V_I(i) += α·(w_i·δ_i)`,
//!   `p_I(i, a_t) += β·(w_i·δ_i)` ([`ru_weighted`]). `V̄_I` is read before any `V_I(i)` of the
//!   step changes. The update waits for step `t+1` as RU's does, holding `s_t`'s weights as
//!   they were at step `t`, and is dropped when either state has no signal.
//!
//! Where a state's counts are all `i*(s)`'s, its weight is exactly 1 and `V̄_I` is `V_I(i*)`
//! itself, so every product above is exact: the weighted rules give the counts' bits.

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

/// Weighted PU: `p_I(i, action) += w_i·change` for every `(i, w_i)` of `credit`.
#[inline(always)]
pub fn pu_weighted(p: &mut [f32], n_actions: usize, credit: &[(u8, f32)], action: u8, change: f32) {
    for &(i, w) in credit {
        let ia = i as usize * n_actions + action as usize;
        p[ia] = pu(p[ia], w * change);
    }
}

/// `V̄_I(s) = Σ_j w_j·V_I(j)` over the signals of a state with counts row `counts`, shown
/// signal `shown` (not [`NO_SIGNAL`](crate::learner::contingency::NO_SIGNAL)) and counts
/// `total`: `V_I(i*)` itself when the state has no other signal.
pub fn weighted_value(v: &[f32], counts: &[u32], shown: u8, total: u32) -> f32 {
    if !crate::learner::contingency::mixed(counts, shown, total) {
        return v[shown as usize];
    }
    let total = total as f32;
    counts
        .iter()
        .zip(v)
        .filter(|(&count, _)| count > 0)
        .fold(0.0, |sum, (&count, &value)| {
            sum + count as f32 / total * value
        })
}

/// Weighted RU: updates `V_I` and `p_I` for every signal of `credit` (the weights of `s_t`)
/// after `step`, with `next` the successor's `V̄_I` (`None` when terminal).
pub fn ru_weighted(
    v: &mut [f32],
    p: &mut [f32],
    n_actions: usize,
    credit: &[(u8, f32)],
    step: Pending,
    next: Option<f32>,
    params: Params,
) {
    let (v_next, continues) = match next {
        Some(value) => (value, 1.0),
        None => (0.0, 0.0),
    };
    for &(i, w) in credit {
        let i = i as usize;
        let credited = w * td_error(step.reward, v_next, v[i], continues, params.gamma);
        v[i] = critic(v[i], credited, params.alpha);
        p[i * n_actions + step.action as usize] += params.beta * credited;
    }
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
    fn weighted_pu_credits_each_signal_by_its_weight() {
        let mut p = vec![0.0f32; 3 * 2];
        pu_weighted(&mut p, 2, &[(0, 0.75), (2, 0.25)], 1, 0.2);
        assert_eq!(p, [0.0, 0.75 * 0.2, 0.0, 0.0, 0.0, 0.25 * 0.2]);
    }

    #[test]
    fn weighted_ru_by_hand_and_one_signal_is_plain_ru() {
        // s_t has signals 0 (w 0.75) and 1 (w 0.25); s_{t+1} has 1 (3 counts) and 2 (1).
        let mut v = vec![0.4f32, 0.2, 0.6];
        let mut p = vec![0.0f32; 3 * 2];
        let next = weighted_value(&v, &[0, 3, 1], 1, 4);
        assert!((next - (0.75 * 0.2 + 0.25 * 0.6)).abs() < 1e-7);
        let step = Pending {
            signal: 0,
            action: 1,
            reward: -0.1,
        };
        ru_weighted(
            &mut v,
            &mut p,
            2,
            &[(0, 0.75), (1, 0.25)],
            step,
            Some(next),
            PARAMS,
        );
        // δ_0 = −0.1 + 0.9·0.3 − 0.4 = −0.23; δ_1 = −0.1 + 0.27 − 0.2 = −0.03.
        assert!((v[0] - (0.4 + 0.1 * 0.75 * -0.23)).abs() < 1e-6);
        assert!((v[1] - (0.2 + 0.1 * 0.25 * -0.03)).abs() < 1e-6);
        assert!((p[1] - 0.1 * 0.75 * -0.23).abs() < 1e-7);
        assert!((p[3] - 0.1 * 0.25 * -0.03).abs() < 1e-7);
        assert_eq!((v[2], p[0], p[2]), (0.6, 0.0, 0.0));
        // One signal on both sides: the weight 1 and V_I(j) itself, so RU's bits.
        let (mut v1, mut p1) = (vec![0.5f32, 0.2, 0.0], vec![0.0f32; 6]);
        let (mut v2, mut p2) = (v1.clone(), p1.clone());
        let step = Pending {
            signal: 1,
            action: 1,
            reward: -0.1,
        };
        ru(&mut v1, &mut p1, 2, step, Some(0), PARAMS);
        let next = weighted_value(&v2, &[4, 0, 0], 0, 4);
        ru_weighted(&mut v2, &mut p2, 2, &[(1, 1.0)], step, Some(next), PARAMS);
        assert_eq!((v1, p1), (v2, p2));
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
