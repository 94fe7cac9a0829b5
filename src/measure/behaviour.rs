//! What a session did on its way, beyond when it converged: the measures of the study's robot
//! experiment (SPEC §8, extending SPEC §5), kept per session for every domain.
//!
//! | measure | column | what is counted over the session |
//! |---|---|---|
//! | steps | `steps_total` | steps |
//! | feedback | `feedback_total` | feedback given |
//! | negative feedback | `negative_feedback_total` | feedback perceived as −1 (after an erroneous flip) |
//! | instructions | `instructions_total` | instructions given |
//! | states visited | `states_visited` | distinct learner states it acted in |
//! | undesired states visited | `undesired_states_visited` | distinct undesired states it acted in |
//! | steps in undesired states | `undesired_steps` | steps taken in an undesired state |
//! | values learned | `values_learned` | task-model entries (`p(s,a)`, a Q-value for `q-robot`) not 0 at the end |
//!
//! A learner state is what the learner's tables are indexed by. The undesired ones are the
//! domain's ([`crate::domain::Domain::undesired`]); a domain that names none has null
//! undesired measures, not zeros, so that no table can read "never in an undesired state"
//! where the question does not apply.
//!
//! Counting costs a few instructions per step, up to a tenth of the cheapest step (maze FB),
//! so the five counts are kept only under parameter `behaviour = on` (always on the robot
//! domain) and are null otherwise; the steps, feedback and instructions are always there.
//!
//! "Values learned" is the study's "Q-values learned": an entry counts once a step has moved
//! it off its initial 0. An update that happens to land back on exactly 0 is not counted,
//! which in `f32` arithmetic of rewards like ±1, −0.1 and rates like 0.1 is rare enough not to
//! matter for a count.

use super::convergence::SessionResult;
use super::summary::percentile;

/// The counts a session keeps beside its convergence.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Behaviour {
    /// `None` unless the session counted its behaviour (parameter `behaviour`).
    pub negative_feedback_total: Option<u64>,
    /// `None` unless the session counted its behaviour.
    pub states_visited: Option<u32>,
    /// `None` when the domain names no undesired state, or unless counted.
    pub undesired_states_visited: Option<u32>,
    /// `None` when the domain names no undesired state, or unless counted.
    pub undesired_steps: Option<u64>,
    /// `None` unless counted.
    pub values_learned: Option<u32>,
}

/// One of the study's measures.
#[derive(Clone, Copy, Debug)]
pub struct BehaviourMeasure {
    /// The row label, as the study's table names it.
    pub label: &'static str,
    /// The dataset column it is kept in.
    pub column: &'static str,
    of: fn(&SessionResult) -> Option<u64>,
}

impl BehaviourMeasure {
    /// The session's value; `None` where the domain does not define it.
    pub fn of(&self, session: &SessionResult) -> Option<u64> {
        (self.of)(session)
    }
}

/// The study's table's rows, in its order.
pub const MEASURES: [BehaviourMeasure; 8] = [
    BehaviourMeasure {
        label: "steps",
        column: "steps_total",
        of: |s| Some(s.steps_total),
    },
    BehaviourMeasure {
        label: "feedback",
        column: "feedback_total",
        of: |s| Some(s.feedback_total),
    },
    BehaviourMeasure {
        label: "negative feedback",
        column: "negative_feedback_total",
        of: |s| s.behaviour.negative_feedback_total,
    },
    BehaviourMeasure {
        label: "instructions",
        column: "instructions_total",
        of: |s| Some(s.instructions_total),
    },
    BehaviourMeasure {
        label: "states visited",
        column: "states_visited",
        of: |s| s.behaviour.states_visited.map(u64::from),
    },
    BehaviourMeasure {
        label: "undesired states visited",
        column: "undesired_states_visited",
        of: |s| s.behaviour.undesired_states_visited.map(u64::from),
    },
    BehaviourMeasure {
        label: "steps in undesired states",
        column: "undesired_steps",
        of: |s| s.behaviour.undesired_steps,
    },
    BehaviourMeasure {
        label: "values learned",
        column: "values_learned",
        of: |s| s.behaviour.values_learned.map(u64::from),
    },
];

/// An experiment's sessions' values of every measure, sorted once read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BehaviourSample {
    /// One list per entry of [`MEASURES`]; empty where the domain does not define it.
    values: [Vec<u64>; MEASURES.len()],
    sorted: bool,
}

impl BehaviourSample {
    /// Adds one session's values, one per entry of [`MEASURES`].
    pub fn push(&mut self, values: [Option<u64>; MEASURES.len()]) {
        for (list, value) in self.values.iter_mut().zip(values) {
            list.extend(value);
        }
        self.sorted = false;
    }

    /// Adds a session's results.
    pub fn push_session(&mut self, session: &SessionResult) {
        self.push(MEASURES.map(|m| m.of(session)));
    }

    /// Adds every session of `other`.
    pub fn extend(&mut self, other: &BehaviourSample) {
        for (list, more) in self.values.iter_mut().zip(&other.values) {
            list.extend(more);
        }
        self.sorted = false;
    }

    /// Sorts the values, which [`BehaviourSample::percentile`] needs.
    pub fn finish(mut self) -> BehaviourSample {
        for list in &mut self.values {
            list.sort_unstable();
        }
        self.sorted = true;
        self
    }

    /// Sessions with a value of measure `m` (index into [`MEASURES`]).
    pub fn count(&self, m: usize) -> usize {
        self.values[m].len()
    }

    /// The mean of measure `m`; `None` where no session has it.
    pub fn mean(&self, m: usize) -> Option<f64> {
        let list = &self.values[m];
        (!list.is_empty()).then(|| list.iter().map(|&v| v as f64).sum::<f64>() / list.len() as f64)
    }

    /// Percentile `q` of measure `m` (numpy's linear interpolation, as every percentile of
    /// the report); `None` where no session has it.
    pub fn percentile(&self, m: usize, q: f64) -> Option<f64> {
        debug_assert!(self.sorted, "finish() a sample before its percentiles");
        percentile(&self.values[m], q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session(steps: u64, negative: u64, undesired: Option<u64>) -> SessionResult {
        SessionResult {
            session: 0,
            convergence: Vec::new(),
            steps_total: steps,
            feedback_total: steps,
            instructions_total: 0,
            episodes_cut: 0,
            diverged: false,
            behaviour: Behaviour {
                negative_feedback_total: Some(negative),
                states_visited: Some(3),
                undesired_states_visited: undesired.map(|u| u as u32),
                undesired_steps: undesired,
                values_learned: Some(7),
            },
        }
    }

    #[test]
    fn means_and_percentiles_over_sessions() {
        let mut sample = BehaviourSample::default();
        for (steps, negative) in [(10, 1), (40, 4), (20, 2), (30, 3)] {
            sample.push_session(&session(steps, negative, Some(negative * 2)));
        }
        let sample = sample.finish();
        let steps = MEASURES.iter().position(|m| m.label == "steps").unwrap();
        assert_eq!(sample.mean(steps), Some(25.0));
        // numpy: percentile([10, 20, 30, 40], 50) = 25, 90 → 37.
        assert_eq!(sample.percentile(steps, 50.0), Some(25.0));
        assert!((sample.percentile(steps, 90.0).unwrap() - 37.0).abs() < 1e-12);
        let negative = MEASURES
            .iter()
            .position(|m| m.column == "negative_feedback_total")
            .unwrap();
        assert_eq!(sample.mean(negative), Some(2.5));
        let undesired = MEASURES
            .iter()
            .position(|m| m.column == "undesired_steps")
            .unwrap();
        assert_eq!(sample.mean(undesired), Some(5.0));
        assert_eq!(sample.count(undesired), 4);
    }

    #[test]
    fn a_domain_without_undesired_states_has_no_figure_for_them() {
        let mut sample = BehaviourSample::default();
        sample.push_session(&session(10, 1, None));
        let sample = sample.finish();
        for (m, measure) in MEASURES.iter().enumerate() {
            let undefined = measure.column.starts_with("undesired");
            assert_eq!(sample.mean(m).is_none(), undefined, "{}", measure.label);
            assert_eq!(sample.percentile(m, 99.0).is_none(), undefined);
        }
    }

    #[test]
    fn parts_extend_to_the_whole() {
        let sessions: Vec<SessionResult> = (1..=9).map(|k| session(k * 3, k, Some(k))).collect();
        let mut whole = BehaviourSample::default();
        sessions.iter().for_each(|s| whole.push_session(s));
        let (mut a, mut b) = (BehaviourSample::default(), BehaviourSample::default());
        sessions[..4].iter().for_each(|s| a.push_session(s));
        sessions[4..].iter().for_each(|s| b.push_session(s));
        a.extend(&b);
        assert_eq!(a.finish(), whole.finish());
    }
}
