//! Convergence (SPEC §5): what one episode did, and the online tracker that finds a
//! session's convergence episode `k*` under each criterion — the first episode that starts a
//! run of `stable_episodes` episodes all meeting the criterion — so memory is bounded by the
//! sessions in flight, not by sessions × episodes.

use crate::domain::{Criterion, Outcome};

/// What one episode did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeRecord {
    pub steps: u32,
    pub outcome: Outcome,
    pub feedback: u32,
    pub instructions: u32,
    /// The episode's return (SPEC §5): the sum of the domain's reward `r` over its steps, in
    /// step order, in `f64` — the reward function's, whatever the model learns from (feedback
    /// is counted in `feedback`, not here). `None` when the engine did not record the episode:
    /// the default path does not sum it, so that it costs nothing.
    pub return_: Option<f64>,
}

/// Online convergence detection for one criterion.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tracker {
    run_length: u32,
    /// Where the current run of good episodes started.
    run_start: Convergence,
    converged: Option<Convergence>,
}

/// Where a session converged under one criterion; also, while it runs, where an episode
/// starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Convergence {
    /// `k*`, 0-based.
    pub episode: u32,
    /// Steps of the episodes before `k*`.
    pub steps: u64,
    /// Feedback given in the episodes before `k*`.
    pub feedback: u64,
}

impl Tracker {
    /// Feeds the next episode: whether it met the criterion, and where it starts (its index,
    /// the steps and the feedback of the session's episodes before it — the same for every
    /// criterion, so the caller counts them once).
    #[inline]
    pub fn push(&mut self, met: bool, start: Convergence, stable_episodes: u32) {
        if self.converged.is_some() {
            return;
        }
        if !met {
            self.run_length = 0;
            return;
        }
        if self.run_length == 0 {
            self.run_start = start;
        }
        self.run_length += 1;
        if self.run_length >= stable_episodes {
            self.converged = Some(self.run_start);
        }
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
    /// Trackers that have not converged yet: once none is left, an episode only adds to the
    /// totals.
    unconverged: usize,
    /// Episodes recorded so far.
    episodes: u32,
    steps_total: u64,
    feedback_total: u64,
    instructions_total: u64,
    episodes_cut: u32,
}

impl SessionRecorder {
    pub fn new(criteria: usize) -> Self {
        SessionRecorder {
            trackers: vec![Tracker::default(); criteria],
            unconverged: criteria,
            episodes: 0,
            steps_total: 0,
            feedback_total: 0,
            instructions_total: 0,
            episodes_cut: 0,
        }
    }

    pub fn push(&mut self, record: &EpisodeRecord, criteria: &[Criterion], stable_episodes: u32) {
        // PERF: after convergence under every criterion (most of a long session), the
        // trackers have nothing left to find (`benches/instructions.sh`, sorting).
        if self.unconverged > 0 {
            let start = Convergence {
                episode: self.episodes,
                steps: self.steps_total,
                feedback: self.feedback_total,
            };
            for (tracker, criterion) in self.trackers.iter_mut().zip(criteria) {
                if tracker.converged.is_none() {
                    let met = criterion.is_met(record.outcome, record.steps);
                    tracker.push(met, start, stable_episodes);
                    self.unconverged -= usize::from(tracker.converged.is_some());
                }
            }
        }
        self.episodes += 1;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs a tracker over a pattern of good (`true`) and bad episodes of 10 steps each.
    fn converge(pattern: &[bool], stable: u32) -> Option<Convergence> {
        let mut tracker = Tracker::default();
        for (episode, &met) in (0..).zip(pattern) {
            let start = Convergence {
                episode,
                steps: 10 * u64::from(episode),
                feedback: u64::from(episode),
            };
            tracker.push(met, start, stable);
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
}
