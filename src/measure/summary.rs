//! Summaries over an experiment's sessions (SPEC §5, §7): sessions not converged, percentiles
//! of steps to convergence over the converged ones, and the interaction load.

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

    /// An accumulator of one episode whose sessions took `lengths` steps.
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
