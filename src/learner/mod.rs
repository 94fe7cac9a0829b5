//! The TICS learner's four components (SPEC §4), each a small pure kernel over the session's
//! tables; the arithmetic ones are generic over a [`crate::lane::Lane`] type, so the reference
//! engine (`f32`, one session) and the batch engine (a SIMD vector, one session per lane)
//! run the same rule.
//!
//! * [`task_model`] — the actor-critic that learns the task (SPEC §4.1);
//! * [`contingency`] — which signal was perceived in which state (SPEC §4.2);
//! * [`instruction`] — what each signal means, by PU or RU (SPEC §4.3);
//! * [`shaping`] — which model acts, and how the action is drawn (SPEC §4.4).

pub mod contingency;
pub mod instruction;
pub mod shaping;
pub mod task_model;
