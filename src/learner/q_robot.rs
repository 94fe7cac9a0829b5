//! `learner = q-robot`: the learner of the study's robot experiment (SPEC §8), as
//! kernels over the session's tables.
//!
//! # The learner
//! Models `FB` and `FB+RU` only (others are refused). Over learner states `o` (what the
//! learner observes, [`crate::domain::Domain::learner_state`]) and signals `i`:
//!
//! * **Task Model**: `Q(o,a)`, kept in the table TICS keeps its preferences `p` in, 0 at a
//!   session's start. After action `a` in `o_t` with feedback `f ∈ {−1, +1}`:
//!   `Q(o_t,a) += α_q·(f − Q(o_t,a))` — Q-learning with the feedback as reward and `γ = 0`,
//!   the study's, so no successor enters. No feedback (`p_f < 1`), no update.
//! * **Instruction Model** (FB+RU): RU in Q form, `Q_I(i,a)` in the table of TICS's `p_I`.
//!   When `i*(o_t)` exists and feedback `f` is given: `Q_I(i*,a) += α_q·(f − Q_I(i*,a))`.
//!   There is no pending update (`γ = 0` needs no successor signal).
//! * **Shaping**: when `i*(o_t)` exists, after this step's contingency update and before
//!   acting, `Q(o_t,b) += η·(Q_I(i*,b) − Q(o_t,b))` for every action `b`.
//! * **Decision**: the Task Model acts, greedily: no ε. Ties between greedy actions are
//!   `ties = random` (uniform among them, one draw from the session's main stream, as TICS's
//!   greedy choice with ε = 0) or `first` (the first in action order, no draw).
//!
//! `α_q` is `q-rate` (default 0.3, the study's `α`). The study does not give the shaping
//! step `η`, `shaping-rate`; its default is 0.3, the same as `α_q`: one shaping step moves
//! `Q(o_t,·)` as far towards what the instruction means as one feedback moves it towards
//! the feedback, so a signal counts like one evaluation of each action. A larger `η` lets an
//! Instruction Model that is still wrong (early in the session, or under erroneous
//! instructions) override the Task Model's own evidence in a step or two; a smaller one spends
//! the teacher's instructions for little. The TICS parameters q-robot has no use for — `γ`,
//! `α`, `β`, `ε0`, `ε`'s decay and `decision` — are inert with it (SPEC §6's machinery:
//! warned, normalised away, null in the dataset), and protocol `ask` is refused (q-robot has
//! no decision confidence to ask by).
//!
//! # In the engines
//! The step's phases ([`crate::engine`]) are TICS's with these rules in them: shaping at the
//! end of phase 1, the decision from the Task Model's candidates only, and the learning — one
//! update per table, without a critic — in the lane's own pass of the batch engine, over `f32`
//! in both engines, with the kernel below.

use crate::lane::Lane;

/// `value + rate·(target − value)`: the Task and Instruction Models' update towards the
/// feedback (`target = f`, `rate = α_q`), and shaping's step towards the Instruction Model
/// (`target = Q_I(i*,b)`, `rate = η`).
#[inline(always)]
pub fn towards<L: Lane>(value: L, target: L, rate: L) -> L {
    value + rate * (target - value)
}

/// Shaping: moves the Task Model's row `q` (`Q(o_t,·)`) towards the Instruction Model's row
/// `q_signal` (`Q_I(i*(o_t),·)`) by `eta`.
#[inline(always)]
pub fn shape(q: &mut [f32], q_signal: &[f32], eta: f32) {
    for (value, &target) in q.iter_mut().zip(q_signal) {
        *value = towards(*value, target, eta);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_update_towards_the_feedback_by_hand() {
        // Q = 0.2, f = −1, α_q = 0.3: 0.2 + 0.3·(−1.2) = −0.16.
        assert!((towards(0.2f32, -1.0, 0.3) - -0.16).abs() < 1e-7);
        // Repeated feedback converges on it.
        let mut q = 0.0f32;
        for _ in 0..100 {
            q = towards(q, 1.0, 0.3);
        }
        assert!((q - 1.0).abs() < 1e-6, "{q}");
    }

    #[test]
    fn shaping_moves_every_action_towards_the_instruction_model() {
        let mut q = [0.0f32, 1.0, -0.5];
        shape(&mut q, &[1.0, 1.0, 0.5], 0.5);
        assert_eq!(q, [0.5, 1.0, 0.0]);
    }
}
