//! Summaries over an experiment's sessions (SPEC §5, §7): sessions not converged, percentiles
//! of steps to convergence over the converged ones, and the interaction load.
//!
//! [`CriterionSample`] holds one criterion's sessions and answers every figure; it is the one
//! place where a figure is defined. A [`SampleBuilder`] is fed session by session, from
//! [`SessionResult`]s ([`samples`], [`summarize`]) or from the rows of a sessions dataset
//! (`tics report`):
//!
//! ```
//! use tics_core::measure::{Converged, SampleBuilder};
//!
//! let mut sample = SampleBuilder::new("sort4");
//! sample.push(Some(Converged { steps: 300, feedback: 10 }), 40);
//! sample.push(None, 500);
//! sample.push(Some(Converged { steps: 100, feedback: 30 }), 5);
//! let sample = sample.finish();
//! assert_eq!((sample.sessions(), sample.not_converged()), (3, 1));
//! assert_eq!(sample.percentile(50.0), Some(200.0));
//! assert_eq!(sample.max_signals(), Some(50));
//! ```

use super::{Convergence, SessionResult};
use crate::domain::Criterion;

/// The `q`-th percentile of sorted `values`, interpolating linearly between order
/// statistics as numpy's default does; `None` for no values.
pub fn percentile(sorted: &[u64], q: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let pos = q / 100.0 * (n - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    let frac = pos - lo as f64;
    Some(sorted[lo] as f64 + (sorted[hi] as f64 - sorted[lo] as f64) * frac)
}

/// What a converged session took to converge (SPEC §5): the steps and the feedback of the
/// episodes before `k*`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Converged {
    pub steps: u64,
    pub feedback: u64,
}

impl From<Convergence> for Converged {
    fn from(c: Convergence) -> Converged {
        Converged {
            steps: c.steps,
            feedback: c.feedback,
        }
    }
}

/// Gathers one criterion's sessions one by one, in session order; [`SampleBuilder::finish`]
/// turns them into a [`CriterionSample`].
#[derive(Clone, Debug)]
pub struct SampleBuilder {
    criterion: String,
    converged: Vec<Option<Converged>>,
    instructions: Vec<u64>,
}

impl SampleBuilder {
    pub fn new(criterion: impl Into<String>) -> SampleBuilder {
        SampleBuilder {
            criterion: criterion.into(),
            converged: Vec::new(),
            instructions: Vec::new(),
        }
    }

    pub fn criterion(&self) -> &str {
        &self.criterion
    }

    /// Adds the next session: what it took to converge (`None`: it did not) and the
    /// instructions given over the whole session.
    pub fn push(&mut self, converged: Option<Converged>, instructions: u64) {
        self.converged.push(converged);
        self.instructions.push(instructions);
    }

    pub fn finish(self) -> CriterionSample {
        let mut steps: Vec<u64> = self.converged.iter().flatten().map(|c| c.steps).collect();
        // Sorted once here, so that every percentile of the sample is a lookup.
        steps.sort_unstable();
        CriterionSample {
            criterion: self.criterion,
            converged: self.converged,
            instructions: self.instructions,
            steps,
        }
    }
}

/// One criterion's sessions of an experiment, and every figure the summaries show of them
/// (SPEC §5, §7). `tics run` ([`summarize`]), `tics report` (from dataset rows) and the tests
/// all compute their figures here.
///
/// The per-session facts are kept, aligned by session, so that a bootstrap resample is a
/// list of session indices: push [`CriterionSample::session`] of each drawn index into a new
/// [`SampleBuilder`].
#[derive(Clone, Debug, PartialEq)]
pub struct CriterionSample {
    criterion: String,
    /// Per session.
    converged: Vec<Option<Converged>>,
    /// Per session: instructions over the whole session.
    instructions: Vec<u64>,
    /// Steps to convergence of the converged sessions, sorted.
    steps: Vec<u64>,
}

impl CriterionSample {
    pub fn criterion(&self) -> &str {
        &self.criterion
    }

    pub fn sessions(&self) -> u32 {
        self.converged.len() as u32
    }

    /// Session `i` as it was pushed.
    ///
    /// # Panics
    /// If `i` is not below [`CriterionSample::sessions`].
    pub fn session(&self, i: usize) -> (Option<Converged>, u64) {
        (self.converged[i], self.instructions[i])
    }

    pub fn not_converged(&self) -> u32 {
        self.sessions() - self.steps.len() as u32
    }

    /// The `q`-th [`percentile`] of steps to convergence over the converged sessions; `None`
    /// when none converged.
    pub fn percentile(&self, q: f64) -> Option<f64> {
        percentile(&self.steps, q)
    }

    /// Largest feedback-to-convergence over converged sessions.
    pub fn max_feedback(&self) -> Option<u64> {
        self.converged_sessions().map(|(c, _)| c.feedback).max()
    }

    /// Largest instructions over the whole session, over converged sessions.
    pub fn max_instructions(&self) -> Option<u64> {
        self.converged_sessions().map(|(_, n)| n).max()
    }

    /// Largest feedback-to-convergence plus instructions of one session, over converged
    /// sessions.
    pub fn max_signals(&self) -> Option<u64> {
        self.converged_sessions().map(|(c, n)| c.feedback + n).max()
    }

    /// The figures `tics run` prints.
    pub fn summary(&self) -> CriterionSummary {
        CriterionSummary {
            criterion: self.criterion.clone(),
            sessions: self.sessions(),
            not_converged: self.not_converged(),
            p50: self.percentile(50.0),
            p90: self.percentile(90.0),
            p99: self.percentile(99.0),
            max_feedback: self.max_feedback(),
            max_instructions: self.max_instructions(),
            max_signals: self.max_signals(),
        }
    }

    fn converged_sessions(&self) -> impl Iterator<Item = (Converged, u64)> + '_ {
        self.converged
            .iter()
            .zip(&self.instructions)
            .filter_map(|(c, &n)| c.map(|c| (c, n)))
    }
}

/// One criterion's figures as `tics run` prints them, in the table and as `--json` (whose
/// field names scripts read: keep them).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CriterionSummary {
    pub criterion: String,
    pub sessions: u32,
    pub not_converged: u32,
    pub p50: Option<f64>,
    pub p90: Option<f64>,
    pub p99: Option<f64>,
    /// Largest feedback-to-convergence over converged sessions.
    pub max_feedback: Option<u64>,
    /// Largest instructions over the whole session, over converged sessions.
    pub max_instructions: Option<u64>,
    /// Largest sum of the two, over converged sessions.
    pub max_signals: Option<u64>,
}

/// Each criterion's sample of `sessions`, in the criteria's order.
pub fn samples(criteria: &[Criterion], sessions: &[SessionResult]) -> Vec<CriterionSample> {
    criteria
        .iter()
        .enumerate()
        .map(|(c, criterion)| {
            let mut sample = SampleBuilder::new(criterion.name.as_str());
            for s in sessions {
                sample.push(s.convergence[c].map(Converged::from), s.instructions_total);
            }
            sample.finish()
        })
        .collect()
}

/// Summarises sessions under each criterion.
pub fn summarize(criteria: &[Criterion], sessions: &[SessionResult]) -> Vec<CriterionSummary> {
    samples(criteria, sessions)
        .iter()
        .map(CriterionSample::summary)
        .collect()
}

/// The paper's way to write a figure: `503`, `2476 (716)` with 716 sessions not converged,
/// or `NA` when none converged. Large values switch to `5.2e4` style as in the paper.
pub fn paper_cell(value: Option<f64>, not_converged: u32) -> String {
    let figure = match value {
        None => return "NA".to_string(),
        Some(v) if v >= 1e4 => format!("{v:.1e}"),
        Some(v) => format!("{}", v.round() as u64),
    };
    if not_converged > 0 {
        format!("{figure} ({not_converged})")
    } else {
        figure
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Outcome;

    #[test]
    fn percentiles_interpolate_like_numpy() {
        let v = [1, 2, 3, 4, 10];
        assert_eq!(percentile(&v, 50.0), Some(3.0));
        // numpy.percentile([1,2,3,4,10], 90) == 7.6
        assert!((percentile(&v, 90.0).unwrap() - 7.6).abs() < 1e-12);
        assert!((percentile(&v, 99.0).unwrap() - 9.76).abs() < 1e-12);
        assert_eq!(percentile(&[], 99.0), None);
        assert_eq!(percentile(&[5], 99.0), Some(5.0));
    }

    /// From `SessionResult`s, as `tics run` summarises.
    #[test]
    fn summaries_use_converged_sessions_only() {
        let criteria = vec![Criterion {
            name: "c".into(),
            outcome: Outcome::Goal,
            max_steps: 5,
            per_start: false,
        }];
        let session = |i, conv: Option<(u64, u64)>, instructions| SessionResult {
            session: i,
            convergence: vec![conv.map(|(steps, feedback)| Convergence {
                episode: 1,
                steps,
                feedback,
            })],
            steps_total: 0,
            feedback_total: 0,
            instructions_total: instructions,
            episodes_cut: 0,
            diverged: false,
            behaviour: Default::default(),
        };
        let sessions = vec![
            session(0, Some((100, 30)), 5),
            session(1, None, 500),
            session(2, Some((300, 10)), 40),
        ];
        let s = &summarize(&criteria, &sessions)[0];
        assert_eq!((s.sessions, s.not_converged), (3, 1));
        assert_eq!(s.p50, Some(200.0));
        assert_eq!(
            (s.max_feedback, s.max_instructions, s.max_signals),
            (Some(30), Some(40), Some(50))
        );
        let none = summarize(&criteria, &sessions[1..2]);
        assert_eq!((none[0].p99, none[0].max_signals), (None, None));
    }

    fn converged(steps: u64, feedback: u64) -> Option<Converged> {
        Some(Converged { steps, feedback })
    }

    /// Sessions pushed out of order, the unconverged ones with the most instructions: the
    /// figures must come from the converged sessions only, and the signals of one session.
    fn mixed() -> CriterionSample {
        let mut sample = SampleBuilder::new("c");
        sample.push(converged(300, 10), 40);
        sample.push(None, 900);
        sample.push(converged(100, 30), 5);
        sample.push(converged(700, 2), 1);
        sample.push(None, 800);
        sample.push(converged(200, 20), 20);
        sample.finish()
    }

    #[test]
    fn a_sample_answers_every_figure_from_its_converged_sessions() {
        let s = mixed();
        assert_eq!(s.criterion(), "c");
        assert_eq!((s.sessions(), s.not_converged()), (6, 2));
        // numpy.percentile([300, 100, 700, 200], [50, 90, 99]) == [250, 580, 688]
        assert_eq!(s.percentile(50.0), Some(250.0));
        assert!((s.percentile(90.0).unwrap() - 580.0).abs() < 1e-9);
        assert!((s.percentile(99.0).unwrap() - 688.0).abs() < 1e-9);
        assert_eq!(
            (s.percentile(0.0), s.percentile(100.0)),
            (Some(100.0), Some(700.0))
        );
        // 30 + 40 = 70 would be the sum of the maxima; one session's largest sum is 40 + 10.
        assert_eq!(
            (s.max_feedback(), s.max_instructions(), s.max_signals()),
            (Some(30), Some(40), Some(50))
        );
    }

    #[test]
    fn a_sample_without_converged_sessions_has_no_figures() {
        let empty = SampleBuilder::new("c").finish();
        assert_eq!((empty.sessions(), empty.not_converged()), (0, 0));
        let mut none = SampleBuilder::new("c");
        none.push(None, 3);
        none.push(None, 4);
        let none = none.finish();
        assert_eq!((none.sessions(), none.not_converged()), (2, 2));
        for s in [empty, none] {
            assert_eq!(s.percentile(50.0), None);
            assert_eq!(
                (s.max_feedback(), s.max_instructions(), s.max_signals()),
                (None, None, None)
            );
        }
    }

    /// How a bootstrap draws a resample: session indices, each session's facts kept whole.
    #[test]
    fn a_resample_is_a_list_of_session_indices() {
        let s = mixed();
        let resample = |draws: &[usize]| {
            let mut r = SampleBuilder::new(s.criterion());
            for &i in draws {
                let (converged, instructions) = s.session(i);
                r.push(converged, instructions);
            }
            r.finish()
        };
        assert_eq!(resample(&[0, 1, 2, 3, 4, 5]), s);
        let r = resample(&[4, 3, 1, 3]);
        assert_eq!((r.sessions(), r.not_converged()), (4, 2));
        assert_eq!(
            (r.percentile(0.0), r.percentile(50.0)),
            (Some(700.0), Some(700.0))
        );
        assert_eq!(
            (r.max_feedback(), r.max_instructions(), r.max_signals()),
            (Some(2), Some(1), Some(3))
        );
    }

    #[test]
    fn the_summary_is_the_samples_figures() {
        let s = mixed();
        assert_eq!(
            s.summary(),
            CriterionSummary {
                criterion: "c".into(),
                sessions: 6,
                not_converged: 2,
                p50: s.percentile(50.0),
                p90: s.percentile(90.0),
                p99: s.percentile(99.0),
                max_feedback: Some(30),
                max_instructions: Some(40),
                max_signals: Some(50),
            }
        );
    }

    /// Each criterion reads its own entry of a session's convergence.
    #[test]
    fn samples_follow_each_criterion() {
        let criterion = |name: &str| Criterion {
            name: name.into(),
            outcome: Outcome::Goal,
            max_steps: 5,
            per_start: false,
        };
        let session = |i, convergence: Vec<Option<(u64, u64)>>| SessionResult {
            session: i,
            convergence: convergence
                .into_iter()
                .map(|c| {
                    c.map(|(steps, feedback)| Convergence {
                        episode: 1,
                        steps,
                        feedback,
                    })
                })
                .collect(),
            steps_total: 0,
            feedback_total: 0,
            instructions_total: 7,
            episodes_cut: 0,
            diverged: false,
            behaviour: Default::default(),
        };
        let sessions = vec![
            session(0, vec![Some((10, 1)), None]),
            session(1, vec![Some((30, 3)), Some((50, 5))]),
        ];
        let [a, b] =
            <[CriterionSample; 2]>::try_from(samples(&[criterion("a"), criterion("b")], &sessions))
                .unwrap();
        assert_eq!((a.criterion(), a.not_converged()), ("a", 0));
        assert_eq!(
            (a.percentile(50.0), a.max_signals()),
            (Some(20.0), Some(10))
        );
        assert_eq!((b.criterion(), b.not_converged()), ("b", 1));
        assert_eq!(
            (b.percentile(50.0), b.max_signals()),
            (Some(50.0), Some(12))
        );
    }

    #[test]
    fn paper_cells() {
        assert_eq!(paper_cell(Some(502.6), 0), "503");
        assert_eq!(paper_cell(Some(2476.0), 716), "2476 (716)");
        assert_eq!(paper_cell(Some(52_000.0), 0), "5.2e4");
        assert_eq!(paper_cell(None, 1000), "NA");
    }
}
