//! Measures (SPEC §5): per-episode records, convergence, per-experiment summaries and
//! learning curves.
//!
//! Everything is computed online, so memory is bounded by the sessions in flight, not by
//! sessions × episodes:
//! * a [`Tracker`] per criterion follows a session's episodes and finds the convergence
//!   episode `k*`, the first that starts a run of `stable_episodes` episodes all meeting the
//!   criterion;
//! * [`CurveAccumulator`] keeps, per episode, a histogram of episode lengths (lengths are
//!   small integers, so quantiles over sessions are exact) and sums of feedback and
//!   instructions; accumulators add up exactly, in any order.

use ndarray::Array2;

use crate::domain::{Criterion, Outcome};

/// What one episode did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeRecord {
    pub steps: u32,
    pub outcome: Outcome,
    pub reward: f64,
    pub feedback: u32,
    pub instructions: u32,
}

/// Online convergence detection for one criterion.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tracker {
    episodes_seen: u32,
    steps_before: u64,
    feedback_before: u64,
    run_length: u32,
    run_start: (u32, u64, u64),
    converged: Option<Convergence>,
}

/// Where a session converged under one criterion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Convergence {
    /// `k*`, 0-based.
    pub episode: u32,
    /// Steps of the episodes before `k*`.
    pub steps: u64,
    /// Feedback given in the episodes before `k*`.
    pub feedback: u64,
}

impl Tracker {
    /// Feeds the next episode: whether it met the criterion, its steps and its feedback.
    pub fn push(&mut self, met: bool, steps: u32, feedback: u32, stable_episodes: u32) {
        if self.converged.is_none() {
            if met {
                if self.run_length == 0 {
                    self.run_start = (self.episodes_seen, self.steps_before, self.feedback_before);
                }
                self.run_length += 1;
                if self.run_length >= stable_episodes {
                    let (episode, steps, feedback) = self.run_start;
                    self.converged = Some(Convergence {
                        episode,
                        steps,
                        feedback,
                    });
                }
            } else {
                self.run_length = 0;
            }
        }
        self.episodes_seen += 1;
        self.steps_before += u64::from(steps);
        self.feedback_before += u64::from(feedback);
    }

    pub fn result(&self) -> Option<Convergence> {
        self.converged
    }
}

/// One session's results.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionResult {
    pub session: u32,
    /// One entry per criterion of the domain, in the domain's order; `None`: not converged.
    pub convergence: Vec<Option<Convergence>>,
    pub steps_total: u64,
    pub feedback_total: u64,
    pub instructions_total: u64,
    pub episodes_cut: u32,
    /// The learner's tables held a value that is not finite when the session ended. Inputs
    /// that validation accepts never get there; it is counted so that nothing else could
    /// ever pass silently as a result.
    pub diverged: bool,
}

/// Follows one session's episodes.
#[derive(Clone, Debug)]
pub struct SessionRecorder {
    trackers: Vec<Tracker>,
    steps_total: u64,
    feedback_total: u64,
    instructions_total: u64,
    episodes_cut: u32,
}

impl SessionRecorder {
    pub fn new(criteria: usize) -> Self {
        SessionRecorder {
            trackers: vec![Tracker::default(); criteria],
            steps_total: 0,
            feedback_total: 0,
            instructions_total: 0,
            episodes_cut: 0,
        }
    }

    pub fn push(&mut self, record: &EpisodeRecord, criteria: &[Criterion], stable_episodes: u32) {
        for (tracker, criterion) in self.trackers.iter_mut().zip(criteria) {
            let met = criterion.is_met(record.outcome, record.steps);
            tracker.push(met, record.steps, record.feedback, stable_episodes);
        }
        self.steps_total += u64::from(record.steps);
        self.feedback_total += u64::from(record.feedback);
        self.instructions_total += u64::from(record.instructions);
        self.episodes_cut += u32::from(record.outcome == Outcome::Cut);
    }

    pub fn finish(&self, session: u32, diverged: bool) -> SessionResult {
        SessionResult {
            session,
            diverged,
            convergence: self.trackers.iter().map(Tracker::result).collect(),
            steps_total: self.steps_total,
            feedback_total: self.feedback_total,
            instructions_total: self.instructions_total,
            episodes_cut: self.episodes_cut,
        }
    }
}

/// Per-episode learning-curve sums over sessions.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveAccumulator {
    /// `hist[[episode, steps]]`: how many sessions took `steps` steps in `episode`.
    pub hist: Array2<u32>,
    pub feedback: Vec<u64>,
    pub instructions: Vec<u64>,
}

impl CurveAccumulator {
    pub fn new(episodes: u32, max_steps: u32) -> Self {
        let episodes = episodes as usize;
        CurveAccumulator {
            hist: Array2::zeros((episodes, max_steps as usize + 1)),
            feedback: vec![0; episodes],
            instructions: vec![0; episodes],
        }
    }

    pub fn push(&mut self, episode: u32, record: &EpisodeRecord) {
        let e = episode as usize;
        self.hist[[e, record.steps as usize]] += 1;
        self.feedback[e] += u64::from(record.feedback);
        self.instructions[e] += u64::from(record.instructions);
    }

    /// Adds another accumulator's counts (the order of merging does not matter).
    pub fn merge(&mut self, other: &CurveAccumulator) {
        self.hist += &other.hist;
        for (a, b) in self.feedback.iter_mut().zip(&other.feedback) {
            *a += b;
        }
        for (a, b) in self.instructions.iter_mut().zip(&other.instructions) {
            *a += b;
        }
    }

    /// The learning curves over the `sessions` that were accumulated.
    pub fn curves(&self) -> Vec<CurvePoint> {
        self.hist
            .outer_iter()
            .enumerate()
            .map(|(e, row)| {
                let counts = row.as_slice().unwrap_or(&[]);
                let n: u64 = counts.iter().map(|&c| u64::from(c)).sum();
                let total: u64 = counts
                    .iter()
                    .enumerate()
                    .map(|(s, &c)| s as u64 * u64::from(c))
                    .sum();
                let per = |x: u64| if n == 0 { 0.0 } else { x as f64 / n as f64 };
                CurvePoint {
                    episode: e as u32,
                    sessions: n,
                    min: histogram_quantile(counts, 0.0),
                    p10: histogram_quantile(counts, 10.0),
                    median: histogram_quantile(counts, 50.0),
                    p90: histogram_quantile(counts, 90.0),
                    max: histogram_quantile(counts, 100.0),
                    mean: per(total),
                    mean_feedback: per(self.feedback[e]),
                    mean_instructions: per(self.instructions[e]),
                }
            })
            .collect()
    }
}

/// One episode of the learning curves: statistics of the episode's steps over sessions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    pub episode: u32,
    pub sessions: u64,
    pub min: f64,
    pub p10: f64,
    pub median: f64,
    pub p90: f64,
    pub max: f64,
    pub mean: f64,
    pub mean_feedback: f64,
    pub mean_instructions: f64,
}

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

/// The same percentile over values given as a histogram (`counts[v]` copies of `v`).
fn histogram_quantile(counts: &[u32], q: f64) -> f64 {
    let n: u64 = counts.iter().map(|&c| u64::from(c)).sum();
    if n == 0 {
        return f64::NAN;
    }
    let pos = q / 100.0 * (n - 1) as f64;
    let lo = pos.floor() as u64;
    let frac = pos - lo as f64;
    let nth = |k: u64| -> f64 {
        let mut seen = 0u64;
        for (value, &c) in counts.iter().enumerate() {
            seen += u64::from(c);
            if seen > k {
                return value as f64;
            }
        }
        (counts.len() - 1) as f64
    };
    let a = nth(lo);
    if frac == 0.0 {
        a
    } else {
        a + (nth((lo + 1).min(n - 1)) - a) * frac
    }
}

/// One criterion's summary over an experiment's sessions.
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

/// Summarises sessions under each criterion.
pub fn summarize(criteria: &[Criterion], sessions: &[SessionResult]) -> Vec<CriterionSummary> {
    criteria
        .iter()
        .enumerate()
        .map(|(c, criterion)| {
            let converged: Vec<(&SessionResult, Convergence)> = sessions
                .iter()
                .filter_map(|s| s.convergence[c].map(|conv| (s, conv)))
                .collect();
            let mut steps: Vec<u64> = converged.iter().map(|(_, conv)| conv.steps).collect();
            steps.sort_unstable();
            CriterionSummary {
                criterion: criterion.name.clone(),
                sessions: sessions.len() as u32,
                not_converged: (sessions.len() - converged.len()) as u32,
                p50: percentile(&steps, 50.0),
                p90: percentile(&steps, 90.0),
                p99: percentile(&steps, 99.0),
                max_feedback: converged.iter().map(|(_, conv)| conv.feedback).max(),
                max_instructions: converged.iter().map(|(s, _)| s.instructions_total).max(),
                max_signals: converged
                    .iter()
                    .map(|(s, conv)| conv.feedback + s.instructions_total)
                    .max(),
            }
        })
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

    /// Runs a tracker over a pattern of good (`true`) and bad episodes of 10 steps each.
    fn converge(pattern: &[bool], stable: u32) -> Option<Convergence> {
        let mut tracker = Tracker::default();
        for &met in pattern {
            tracker.push(met, 10, 1, stable);
        }
        tracker.result()
    }

    #[test]
    fn a_run_one_short_of_the_window_does_not_converge() {
        let mut pattern = vec![false; 5];
        pattern.extend([true; 99]);
        pattern.push(false);
        assert_eq!(converge(&pattern, 100), None);
    }

    #[test]
    fn a_relapse_after_a_full_window_still_counts_from_the_window_start() {
        let mut pattern = vec![false; 7];
        pattern.extend([true; 100]);
        pattern.extend([false; 50]);
        let c = converge(&pattern, 100).unwrap();
        assert_eq!(
            c,
            Convergence {
                episode: 7,
                steps: 70,
                feedback: 7
            }
        );
    }

    #[test]
    fn never_and_from_the_first_episode() {
        assert_eq!(converge(&[false; 300], 100), None);
        let c = converge(&[true; 100], 100).unwrap();
        assert_eq!(
            c,
            Convergence {
                episode: 0,
                steps: 0,
                feedback: 0
            }
        );
    }

    #[test]
    fn stable_episodes_one_is_the_first_good_episode() {
        let c = converge(&[false, false, true, false, true], 1).unwrap();
        assert_eq!(c.episode, 2);
        assert_eq!(c.steps, 20);
    }

    #[test]
    fn a_broken_run_restarts_the_window() {
        let mut pattern = vec![true; 60];
        pattern.push(false);
        pattern.extend([true; 100]);
        assert_eq!(converge(&pattern, 100).unwrap().episode, 61);
    }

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

    #[test]
    fn histogram_quantiles_equal_sorted_quantiles() {
        let values = [4u64, 4, 5, 9, 4, 12, 7, 4, 5, 30, 6];
        let mut counts = vec![0u32; 31];
        for &v in &values {
            counts[v as usize] += 1;
        }
        let mut sorted = values.to_vec();
        sorted.sort_unstable();
        for q in [0.0, 10.0, 50.0, 90.0, 99.0, 100.0] {
            assert_eq!(
                histogram_quantile(&counts, q),
                percentile(&sorted, q).unwrap(),
                "q = {q}"
            );
        }
    }

    #[test]
    fn summaries_use_converged_sessions_only() {
        let criteria = vec![Criterion {
            name: "c".into(),
            outcome: Outcome::Goal,
            max_steps: 5,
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

    #[test]
    fn paper_cells() {
        assert_eq!(paper_cell(Some(502.6), 0), "503");
        assert_eq!(paper_cell(Some(2476.0), 716), "2476 (716)");
        assert_eq!(paper_cell(Some(52_000.0), 0), "5.2e4");
        assert_eq!(paper_cell(None, 1000), "NA");
    }
}
