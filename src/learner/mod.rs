//! The TICS learner's four components (SPEC §4), each a small pure kernel over the session's
//! tables; the arithmetic ones are generic over a [`crate::lane::Lane`] type, so the reference
//! engine (`f32`, one session) and the batch engine (a SIMD vector, one session per lane)
//! run the same rule.
//!
//! * [`task_model`] — the actor-critic that learns the task (SPEC §4.1);
//! * [`contingency`] — which signal was perceived in which state (SPEC §4.2);
//! * [`instruction`] — what each signal means, by PU or RU (SPEC §4.3);
//! * [`shaping`] — which model acts, and how the action is drawn (SPEC §4.4);
//! * [`q_robot`] — the study's robot learner, `learner = q-robot` (SPEC §8).
//!
//! Two learner variants of SPEC §9 extend these sections, each a parameter whose
//! default is SPEC's rule, bit for bit:
//!
//! * **`contingency = weighted`** (extends §4.2–§4.4): every signal seen in a state counts by
//!   its weight `w_i(s) = c(s,i) / Σ_j c(s,j)` — in PU's and RU's credit ([`instruction`]) and
//!   in the Instruction Model's proposal and confidence, the weighted mixture of the signals'
//!   policies ([`shaping`]); `i*(s)` stays what the teacher sees. Only TICS learners with PU
//!   or RU.
//! * **`feedback-update = coach`** (extends §4.1): feedback scaled by `∇ log π` over the row
//!   of `s_t`, as COACH does ([`task_model`]), mirrored onto the signal under PU. Only TICS
//!   learners with FB.

pub mod contingency;
pub mod instruction;
pub mod q_robot;
pub mod shaping;
pub mod task_model;

use crate::config::{Interpretation, LearnerKind, Model};

/// A learner whose components are chosen at compile time: the engines are generic over it, so
/// each model gets a step of its own, with no test of "does this model have RL? FB? PU or
/// RU?" left in it — the compiler folds every such test on [`Learner::MODEL`] away.
///
/// A new learner (another task model, another interpretation) is a new component in
/// [`Model`], its kernel in this folder, the step's use of it behind a test on `L::MODEL`,
/// and its type in the list that `learners!` turns into types and into `with_learner!`.
pub trait Learner: 'static {
    /// The components, as [`Model`] names them (SPEC §4.5).
    const MODEL: Model;
    /// The architecture the components are of.
    const KIND: LearnerKind;

    /// `q-robot`'s Q-value Task Model, greedy, with RU in Q form ([`q_robot`]).
    const Q: bool = matches!(Self::KIND, LearnerKind::QRobot);
    /// RU as SPEC §4.3 has it, a second actor-critic with its pending update.
    const RU_TD: bool = Self::RU && !Self::Q;

    /// Learns a state-value critic from the reward function (RL).
    const RL: bool = Self::MODEL.rl;
    /// Learns from the teacher's evaluative feedback (FB).
    const FB: bool = Self::MODEL.fb;
    /// Interprets instructions, so the teacher instructs it and the shaping component decides.
    const INSTRUCTED: bool = Self::MODEL.interpretation.is_some();
    /// Interprets them by policy-based updating (PU, SPEC §4.3).
    const PU: bool = matches!(Self::MODEL.interpretation, Some(Interpretation::Pu));
    /// Interprets them by reward-based updating (RU, SPEC §4.3).
    const RU: bool = matches!(Self::MODEL.interpretation, Some(Interpretation::Ru));
}

/// Declares one type per model and `with_learner!`, which picks the type for a runtime
/// [`Model`].
macro_rules! learners {
    ($($(#[$doc:meta])* $name:ident = $kind:ident, $rl:literal, $fb:literal, $interpretation:expr;)*) => {
        $(
            $(#[$doc])*
            pub enum $name {}

            impl Learner for $name {
                const MODEL: Model = Model {
                    rl: $rl,
                    fb: $fb,
                    interpretation: $interpretation,
                };
                const KIND: LearnerKind = LearnerKind::$kind;
            }
        )*

        /// Evaluates `$body` with `$L` the [`Learner`] type of `$model` (of learner `$architecture`,
        /// `tics` when not given): one monomorphised copy of `$body` per learner.
        macro_rules! with_learner {
            ($model:expr, $L:ident => $body:expr) => {
                $crate::learner::with_learner!(
                    $model,
                    $crate::config::LearnerKind::Tics,
                    $L => $body
                )
            };
            ($model:expr, $architecture:expr, $L:ident => $body:expr) => {{
                use $crate::learner::Learner as _;
                let model: $crate::config::Model = $model;
                let kind: $crate::config::LearnerKind = $architecture;
                $(
                    if model == <$crate::learner::$name>::MODEL
                        && kind == <$crate::learner::$name>::KIND
                    {
                        type $L = $crate::learner::$name;
                        $body
                    } else
                )* {
                    unreachable!("{model} is none of learner {kind}'s models")
                }
            }};
        }
    };
}

learners! {
    /// RL: the task model learns from the reward function only.
    Rl = Tics, true, false, None;
    /// FB: from the teacher's feedback only.
    Fb = Tics, false, true, None;
    /// RL+FB.
    RlFb = Tics, true, true, None;
    /// RL+PU: reward, and instructions interpreted by policy-based updating.
    RlPu = Tics, true, false, Some(Interpretation::Pu);
    /// FB+PU.
    FbPu = Tics, false, true, Some(Interpretation::Pu);
    /// RL+FB+PU.
    RlFbPu = Tics, true, true, Some(Interpretation::Pu);
    /// RL+RU: reward, and instructions interpreted by reward-based updating.
    RlRu = Tics, true, false, Some(Interpretation::Ru);
    /// FB+RU.
    FbRu = Tics, false, true, Some(Interpretation::Ru);
    /// RL+FB+RU.
    RlFbRu = Tics, true, true, Some(Interpretation::Ru);
    /// q-robot FB: Q-values learned from the feedback, greedy.
    QFb = QRobot, false, true, None;
    /// q-robot FB+RU: and an Instruction Model in Q form that shapes them.
    QFbRu = QRobot, false, true, Some(Interpretation::Ru);
}

pub(crate) use with_learner;

#[cfg(test)]
mod tests {
    use super::*;

    /// Every model has its learner type, in SPEC §4.5's order, and `with_learner!` picks it.
    #[test]
    fn each_model_has_its_learner() {
        for name in Model::ALL {
            let model: Model = name.parse().unwrap();
            let picked = with_learner!(model, L => (L::MODEL, L::RL, L::FB, L::PU, L::RU));
            assert_eq!(picked.0, model);
            assert_eq!((picked.1, picked.2), (model.rl, model.fb), "{name}");
            assert_eq!(picked.3, model.interpretation == Some(Interpretation::Pu));
            assert_eq!(picked.4, model.interpretation == Some(Interpretation::Ru));
        }
        for name in ["FB", "FB+RU"] {
            let model: Model = name.parse().unwrap();
            let picked = with_learner!(model, LearnerKind::QRobot, L => (L::MODEL, L::Q, L::RU_TD));
            assert_eq!(picked, (model, true, false), "{name}");
        }
        assert!(!with_learner!("FB+RU".parse().unwrap(), L => L::Q));
    }
}
