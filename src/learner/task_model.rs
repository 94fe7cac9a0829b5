//! The Task Model (SPEC §4.1): an actor-critic over the domain's states.
//!
//! Critic `V(s)`, actor preferences `p(s,a)`. After action `a` in `s` with outcome
//! `(r, s', terminal)`: with RL `δ = r + γ·V(s')·(1−terminal) − V(s)`, `V(s) += α·δ`; the
//! actor change is `Δ = β·δ` (RL) `+ β·f` (FB, when feedback `f` was given), and
//! `p(s,a) += Δ`. An absent source contributes `0`, which keeps the sum exact.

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
    fn feedback_alone_and_both_sources() {
        // FB alone: Δ = β·f exactly.
        assert_eq!(actor_change(0.0f32, -1.0, 0.1), -0.1);
        assert_eq!(actor_change(0.0f32, 1.0, 0.1), 0.1);
        // RL+FB: both terms add, δ = 1 − 0 = 1 on a first terminal success with f = +1.
        let delta = td_error(1.0f32, 0.0, 0.0, 0.0, 0.9);
        assert!((actor_change(delta, 1.0f32, 0.1) - 0.2).abs() < 1e-7);
    }
}
