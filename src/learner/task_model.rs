//! The Task Model (SPEC §4.1): an actor-critic over the domain's states.
//!
//! Critic `V(s)`, actor preferences `p(s,a)`. After action `a` in `s` with outcome
//! `(r, s', terminal)`: with RL `δ = r + γ·V(s')·(1−terminal) − V(s)`, `V(s) += α·δ`; the
//! actor change is `Δ = β·δ` (RL) `+ β·f` (FB, when feedback `f` was given), and
//! `p(s,a) += Δ`. An absent source contributes `0`, which keeps the sum exact.
//!
//! # COACH-style feedback (`feedback-update = coach`, SPEC §9.2; extends §4.1)
//!
//! The feedback's actor change is scaled as in COACH, by `∇_p log π(s_t,a_t)`: with
//! `π = softmax(p(s_t,·))` before the step's update, every action `b` of `s_t` gets
//! `β·(f·(1[b=a_t] − π(s_t,b)))` ([`coach`] gives `f·(1[b=a_t] − π(s_t,b))`). The RL term is
//! unchanged, so `p(s_t,a_t) += β·δ + β·(f·(1 − π(s_t,a_t)))` — [`actor_change`] with that
//! feedback term — and `p(s_t,b) += β·(f·(−π(s_t,b)))` for `b ≠ a_t`. The row's change from
//! feedback sums to 0 over the actions (up to rounding): a preferred action's gain is the
//! others' loss, and the more probable `a_t` already was, the less it moves. A step without
//! feedback changes nothing beyond the RL term. Under PU the Instruction Model mirrors the
//! same row change onto `p_I(i*(s_t),·)` — under `contingency = weighted`, `w_i` times it onto
//! every signal `i` of `s_t`. RU's reward stays `r + f`. Only models with FB have it.

use crate::lane::Lane;

/// The learner's hyper-parameters in the precision the tables are kept in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub gamma: f32,
    pub alpha: f32,
    pub beta: f32,
}

/// The TD error; `continues` is 1 for a non-terminal step, 0 for a terminal one.
#[inline(always)]
pub fn td_error<L: Lane>(reward: L, v_next: L, v_here: L, continues: L, gamma: L) -> L {
    reward + gamma * (v_next * continues) - v_here
}

/// The critic's new value.
#[inline(always)]
pub fn critic<L: Lane>(v_here: L, delta: L, alpha: L) -> L {
    v_here + alpha * delta
}

/// The actor change `Δ = β·δ + β·f`; pass `0` for a source that is absent.
#[inline(always)]
pub fn actor_change<L: Lane>(delta: L, feedback: L, beta: L) -> L {
    beta * delta + beta * feedback
}

/// COACH's feedback term for each action `b` of `s_t`, `f·(1[b=action] − π(s_t,b))`, into
/// `out`, with `π` the softmax of `prefs`, the row before the update.
#[inline(always)]
pub fn coach<L: Lane>(prefs: &[L], action: usize, feedback: L, out: &mut [L]) {
    crate::learner::shaping::policy(prefs, out);
    for (b, o) in out.iter_mut().enumerate() {
        let indicator = L::splat(if b == action { 1.0 } else { 0.0 });
        *o = feedback * (indicator - *o);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_td_step_by_hand() {
        // r = −0.1, V(s') = 0.5, V(s) = 0.2, γ = 0.9: δ = −0.1 + 0.45 − 0.2 = 0.15.
        let delta = td_error(-0.1f32, 0.5, 0.2, 1.0, 0.9);
        assert!((delta - 0.15).abs() < 1e-6);
        assert!((critic(0.2f32, delta, 0.1) - 0.215).abs() < 1e-6);
        assert!((actor_change(delta, 0.0f32, 0.1) - 0.015).abs() < 1e-6);
        // A terminal step does not bootstrap.
        assert_eq!(td_error(1.0f32, 123.0, 0.25, 0.0, 0.9), 0.75);
    }

    #[test]
    fn coach_by_hand_sums_to_zero_and_moves_the_action_by_one_minus_its_probability() {
        let prefs = [0.5f32, -0.2, 0.0, 1.0];
        let z: f32 = prefs.iter().map(|p| p.exp()).sum();
        let mut out = [0.0f32; 4];
        coach(&prefs, 2, -1.0, &mut out);
        for (b, &got) in out.iter().enumerate() {
            let pi = prefs[b].exp() / z;
            let want = -(if b == 2 { 1.0 } else { 0.0 } - pi);
            assert!((got - want).abs() < 1e-6, "{b}: {got} vs {want}");
        }
        assert!(out.iter().sum::<f32>().abs() < 1e-6, "{out:?}");
        // p(s,a_t) moves by β·f·(1 − π(a_t)) on top of the RL term: 0.1·(−1)·(1 − e⁰/z).
        let change = actor_change(0.0f32, out[2], 0.1);
        assert!((change - 0.1 * -(1.0 - 1.0 / z)).abs() < 1e-7);
        // A near-certain action learns next to nothing more from approval.
        coach(&[0.0f32, 200.0], 1, 1.0, &mut out[..2]);
        assert!(out[..2].iter().all(|x| x.abs() < 1e-30), "{out:?}");
    }

    #[test]
    fn feedback_alone_and_both_sources() {
        // FB alone: Δ = β·f exactly.
        assert_eq!(actor_change(0.0f32, -1.0, 0.1), -0.1);
        assert_eq!(actor_change(0.0f32, 1.0, 0.1), 0.1);
        // RL+FB: both terms add, δ = 1 − 0 = 1 on a first terminal success with f = +1.
        let delta = td_error(1.0f32, 0.0, 0.0, 0.0, 0.9);
        assert!((actor_change(delta, 1.0f32, 0.1) - 0.2).abs() < 1e-7);
    }
}
