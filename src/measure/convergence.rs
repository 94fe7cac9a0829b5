//! Convergence (SPEC §5): what one episode did, and the online tracker that finds a
//! session's convergence episode `k*` under each criterion, so memory is bounded by the
//! sessions in flight, not by sessions × episodes.
//!
//! Two readings of `k*` ([`ConvergenceRule`]), both with the window `W = stable_episodes`:
//! * `window` (the default, the study's): the first episode that starts a run of `W`
//!   episodes all meeting the criterion;
//! * `trailing-mean`: the first episode `k` at which the mean steps of episodes
//!   `max(0, k−W+1)..=k` — a partial window at the start — is at most the criterion's
//!   threshold (4 for `sort4`, 5 for `sort5`, `H` for the maze). Only the steps count, not
//!   the outcome, as SPEC §5 defines it; the mean is compared exactly, as sum ≤ threshold ×
//!   count.
//!
//! Either way the steps and feedback to convergence are those of the episodes before `k*`.

use super::behaviour::Behaviour;
use crate::config::{Config, ConvergenceRule};
use crate::domain::{Criterion, Domain, Outcome};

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

/// What convergence is measured by: the domain's criteria, with the maze threshold `H` as
/// configured (`horizon`), the window `W` and the rule.
#[derive(Clone, Debug, PartialEq)]
pub struct Measure {
    pub criteria: Vec<Criterion>,
    pub stable_episodes: u32,
    pub rule: ConvergenceRule,
    /// Per state, the fewest steps to the target from it ([`Domain::distance`]), when a
    /// criterion's threshold is per start (a task file's `slack`, SPEC §10); empty otherwise.
    pub allowance: Vec<u32>,
}

impl Measure {
    pub fn new(config: &Config, domain: &Domain) -> Measure {
        let mut criteria = domain.criteria.clone();
        if let Some(horizon) = config.horizon {
            for criterion in criteria.iter_mut().filter(|c| c.outcome == Outcome::Goal) {
                criterion.max_steps = horizon;
            }
        }
        let allowance = if criteria.iter().any(|c| c.per_start) {
            domain.distance.clone()
        } else {
            Vec::new()
        };
        Measure {
            criteria,
            stable_episodes: config.stable_episodes,
            rule: config.convergence,
            allowance,
        }
    }

    /// What a per-start criterion allows above its slack in an episode that starts in
    /// `start`: the start's fewest steps (0 when no criterion is per start).
    #[inline]
    pub fn allowance(&self, start: u32) -> u32 {
        self.allowance.get(start as usize).copied().unwrap_or(0)
    }

    /// The bytes a session's recorder holds beyond its own size: the trailing window.
    pub fn window_bytes(&self) -> usize {
        match self.rule {
            ConvergenceRule::Window => 0,
            ConvergenceRule::TrailingMean => self.stable_episodes as usize * size_of::<u32>(),
        }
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
    /// What the session did on its way ([`super::behaviour`]).
    pub behaviour: Behaviour,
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
    /// `trailing-mean` only: the steps of the last `W` episodes, a ring indexed by episode
    /// modulo `W`, and their sum.
    recent: Vec<u32>,
    recent_sum: u64,
    /// The state the current episode started in, whose [`Measure::allowance`] a per-start
    /// criterion reads.
    start: u32,
}

impl SessionRecorder {
    pub fn new(measure: &Measure) -> Self {
        let criteria = measure.criteria.len();
        let window = match measure.rule {
            ConvergenceRule::Window => 0,
            ConvergenceRule::TrailingMean => measure.stable_episodes as usize,
        };
        SessionRecorder {
            trackers: vec![Tracker::default(); criteria],
            unconverged: criteria,
            episodes: 0,
            steps_total: 0,
            feedback_total: 0,
            instructions_total: 0,
            episodes_cut: 0,
            recent: vec![0; window],
            recent_sum: 0,
            start: 0,
        }
    }

    /// The next episode starts in `start`: its per-start thresholds are `start`'s.
    ///
    /// PERF: one store; the allowance is read only by a per-start criterion, when the episode
    /// is judged, so the criteria of the built-in domains cost nothing for it (looking it up
    /// here cost sorting RL, whose episodes are short, 3 % of its step; `benches/instructions.sh`).
    #[inline(always)]
    pub fn begin_episode(&mut self, start: u32) {
        self.start = start;
    }

    pub fn push(&mut self, record: &EpisodeRecord, measure: &Measure) {
        // PERF: after convergence under every criterion (most of a long session), the
        // trackers have nothing left to find (`benches/instructions.sh`, sorting).
        if self.unconverged > 0 {
            let start = Convergence {
                episode: self.episodes,
                steps: self.steps_total,
                feedback: self.feedback_total,
            };
            let trailing = match measure.rule {
                ConvergenceRule::Window => None,
                ConvergenceRule::TrailingMean => Some(self.slide(record.steps)),
            };
            for (tracker, criterion) in self.trackers.iter_mut().zip(&measure.criteria) {
                if tracker.converged.is_none() {
                    match trailing {
                        None => {
                            let allowance = if criterion.per_start {
                                measure.allowance(self.start)
                            } else {
                                0
                            };
                            tracker.push(
                                criterion.is_met(record.outcome, record.steps, allowance),
                                start,
                                measure.stable_episodes,
                            )
                        }
                        // The window is in the mean already: the first episode that meets
                        // it is k*.
                        Some((sum, count)) => {
                            tracker.push(sum <= u64::from(criterion.max_steps) * count, start, 1)
                        }
                    }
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

    /// Moves the trailing window on to the episode being recorded, whose steps are `steps`:
    /// the window's sum and its length, `min(episodes so far + 1, W)`.
    fn slide(&mut self, steps: u32) -> (u64, u64) {
        let window = self.recent.len();
        let episode = self.episodes as usize;
        let slot = &mut self.recent[episode % window];
        self.recent_sum = self.recent_sum - u64::from(*slot) + u64::from(steps);
        *slot = steps;
        (self.recent_sum, (episode + 1).min(window) as u64)
    }

    pub fn finish(&self, session: u32, diverged: bool, behaviour: Behaviour) -> SessionResult {
        SessionResult {
            session,
            diverged,
            behaviour,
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

    /// A recorder's `k*` under one criterion (success in at most `threshold` steps) for
    /// successful episodes of the given steps, under `rule` with window `window`.
    fn recorded(
        steps: &[u32],
        threshold: u32,
        window: u32,
        rule: ConvergenceRule,
    ) -> Option<Convergence> {
        let measure = Measure {
            criteria: vec![Criterion {
                name: "c".to_string(),
                outcome: Outcome::Success,
                max_steps: threshold,
                per_start: false,
            }],
            stable_episodes: window,
            rule,
            allowance: Vec::new(),
        };
        let mut recorder = SessionRecorder::new(&measure);
        for &steps in steps {
            let record = EpisodeRecord {
                steps,
                outcome: Outcome::Success,
                feedback: 1,
                instructions: 0,
                return_: None,
            };
            recorder.push(&record, &measure);
        }
        recorder.finish(0, false, Behaviour::default()).convergence[0]
    }

    /// The trailing-mean rule written out from its definition: the first `k` with
    /// mean(steps[max(0, k−W+1)..=k]) ≤ threshold.
    fn trailing_by_definition(steps: &[u32], threshold: u32, window: u32) -> Option<u32> {
        (0..steps.len()).find_map(|k| {
            let from = (k + 1).saturating_sub(window as usize);
            let part = &steps[from..=k];
            let mean = part.iter().map(|&s| f64::from(s)).sum::<f64>() / part.len() as f64;
            (mean <= f64::from(threshold)).then_some(k as u32)
        })
    }

    #[test]
    fn trailing_mean_counts_partial_windows_at_the_start() {
        // 3, then 9: the first episode alone has mean 3 ≤ 4.
        let c = recorded(&[3, 9, 9], 4, 10, ConvergenceRule::TrailingMean).unwrap();
        assert_eq!((c.episode, c.steps, c.feedback), (0, 0, 0));
        // 9, 1, 1, 1: means 9, 5, 3.67 → k* = 2, after 10 steps and 2 feedbacks.
        let c = recorded(&[9, 1, 1, 1], 4, 10, ConvergenceRule::TrailingMean).unwrap();
        assert_eq!((c.episode, c.steps, c.feedback), (2, 10, 2));
        // The same episodes under the window rule with W = 3: the first run of three ≤ 4.
        let c = recorded(&[9, 1, 1, 1], 4, 3, ConvergenceRule::Window).unwrap();
        assert_eq!(c.episode, 1);
    }

    #[test]
    fn trailing_mean_forgets_episodes_that_left_the_window() {
        // W = 2: (10) → 10, (10, 10) → 10, (10, 6) → 8, (6, 2) → 4 ≤ 4 at k = 3, after
        // 26 steps; the mean of the whole session so far would still be 7.
        let steps = [10, 10, 6, 2];
        let c = recorded(&steps, 4, 2, ConvergenceRule::TrailingMean).unwrap();
        assert_eq!((c.episode, c.steps), (3, 26));
        // Never within the threshold.
        assert_eq!(
            recorded(&[5; 50], 4, 5, ConvergenceRule::TrailingMean),
            None
        );
        // Exactly at the threshold is within it: the comparison is exact, not in floats.
        let c = recorded(&[6, 3, 3], 4, 3, ConvergenceRule::TrailingMean).unwrap();
        assert_eq!(c.episode, 2);
    }

    #[test]
    fn trailing_mean_agrees_with_its_definition_on_pseudo_random_episodes() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for trial in 0..300 {
            let len = 1 + trial % 60;
            let steps: Vec<u32> = (0..len)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    1 + (state % 12) as u32
                })
                .collect();
            let window = 1 + (trial % 17) as u32;
            let threshold = 2 + (trial % 7) as u32;
            let got = recorded(&steps, threshold, window, ConvergenceRule::TrailingMean);
            let want = trailing_by_definition(&steps, threshold, window);
            assert_eq!(
                got.map(|c| c.episode),
                want,
                "{steps:?} W={window} t={threshold}"
            );
            if let Some(c) = got {
                let before: u64 = steps[..c.episode as usize]
                    .iter()
                    .map(|&s| u64::from(s))
                    .sum();
                assert_eq!(c.steps, before);
            }
        }
    }

    #[test]
    fn a_horizon_replaces_the_maze_threshold_only() {
        let maze = Config {
            domain: crate::config::DomainKind::Maze,
            horizon: Some(30),
            ..Config::default()
        };
        let domain = maze.build_domain(None).unwrap();
        assert_eq!(domain.criteria[0].max_steps, 24);
        assert_eq!(Measure::new(&maze, &domain).criteria[0].max_steps, 30);
        let sorting = Config::default();
        let domain = sorting.build_domain(None).unwrap();
        assert_eq!(Measure::new(&sorting, &domain).criteria, domain.criteria);
        let refused = Config {
            horizon: Some(30),
            ..Config::default()
        };
        let message = refused.validate().unwrap_err().to_string();
        assert!(
            message.contains("horizon") && message.contains("maze"),
            "{message}"
        );
    }

    #[test]
    fn a_broken_run_restarts_the_window() {
        let mut pattern = vec![true; 60];
        pattern.push(false);
        pattern.extend([true; 100]);
        assert_eq!(converge(&pattern, 100).unwrap().episode, 61);
    }
}
