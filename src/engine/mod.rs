//! The engines that step training sessions (SPEC §1, §4, §6).
//!
//! Both engines run the same step, in the same order, with the same random draws:
//!
//! 1. **observe** (`Session::observe`) — models with an interpretation: the teacher looks at
//!    what the contingency model shows for `s_t` and may instruct; the contingency model
//!    records the perceived signal; `i*(s_t)` is read. A pending RU update from step `t−1`
//!    is resolved now that `i*(s_t)` is known.
//! 2. **decide** (arithmetic, over lanes) — the confidences `κ` of the task and instruction
//!    policies, the Shaping Component's choice, the greedy candidates.
//! 3. **act** (`Session::act`) — ε-greedy draw among the candidates.
//! 4. **outcome** (`Session::outcome`) — the domain's tables, then the teacher's feedback.
//! 5. **learn** (arithmetic, over lanes) — TD error, critic, actor change, PU.
//! 6. **finish** (`Session::finish_step`) — RU, episode and session bookkeeping.
//!
//! Random draws, in a session's own [`Stream`](crate::rng::Stream): at the session's start the teacher's
//! permutation and subsets; at each episode's start the start state (when there is more than
//! one); per step an erroneous-instruction draw (when `e_i > 0` and the teacher instructs),
//! the action draw (when ε > 0 or the greedy choice is tied) and an erroneous-feedback draw
//! (when `e_f > 0` and feedback is given).
//!
//! Both are generic over the [`Learner`](crate::learner::Learner), so each of the nine models gets
//! a step of its own. [`reference`](mod@reference) runs the phases for one session at a time with
//! `f32`; [`batch`] runs them
//! for [`WIDTH`](crate::lane::WIDTH) sessions in lockstep with SIMD vectors, refilling a
//! finished lane with the next pending session (and finishing its last few sessions with the
//! reference step). Either spreads its work over `threads` workers that take sessions from
//! one queue; results are put back in session order, and curve histograms add up exactly,
//! so thread count and order of work never change a bit. [`run`] runs one configuration;
//! [`run_each`] runs many back to back on the same workers, which go on to the next
//! configuration as soon as the current one has no session left to hand out.
//!
//! A [`Job`] may ask for every episode's row ([`episodes`]): the engines then run a copy of
//! the step that keeps them, and the experiment hands them back in session order.

pub mod batch;
pub mod episodes;
pub mod memory;
mod plan;
pub mod reference;
#[cfg(test)]
mod scenarios;
mod schedule;
mod session;
pub mod snapshot;

use std::sync::atomic::AtomicBool;

use crate::config::Config;
use crate::domain::Domain;
use crate::measure::{summarize, CriterionSummary, CurveAccumulator, SessionResult};
use crate::Error;

pub use episodes::{SessionEpisodes, ROW_BYTES};
pub use plan::Plan;
pub use schedule::run_each;
use schedule::{Queue, WorkerOutput};
pub use session::{Progress, Session, StepOutcome};

/// Which engine steps the sessions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EngineKind {
    /// One session at a time, scalar: the readable oracle.
    Reference,
    /// Sessions in SIMD lockstep: the fast path.
    Batch,
}

impl EngineKind {
    pub const ALL: [EngineKind; 2] = [EngineKind::Reference, EngineKind::Batch];

    pub fn name(self) -> &'static str {
        match self {
            EngineKind::Reference => "reference",
            EngineKind::Batch => "batch",
        }
    }
}

/// How to run an experiment (none of it changes the results).
pub struct RunOptions<'a> {
    pub engine: EngineKind,
    /// Worker threads; 0 means one per core.
    pub threads: usize,
    /// Called from the workers with the session-steps of each finished session.
    pub progress: Option<&'a (dyn Fn(u64) + Sync)>,
    /// Set from any thread to stop early: workers take no new session once it is true, finish
    /// the ones they hold, and the run returns [`Error::Cancelled`]. A caller that polls for
    /// an interruption (a signal, a notebook's stop button) sets it; the engines never do.
    pub cancel: Option<&'a AtomicBool>,
}

impl RunOptions<'_> {
    pub fn new(engine: EngineKind) -> Self {
        RunOptions {
            engine,
            threads: 0,
            progress: None,
            cancel: None,
        }
    }
}

/// One configuration to run on a domain, which of its sessions, whether to keep every
/// episode's row, and which sessions the shell snapshots afterwards (SPEC §5.1).
#[derive(Clone, Copy, Debug)]
pub struct Job<'a> {
    pub config: &'a Config,
    pub domain: &'a Domain,
    /// Keep every episode of every session ([`Experiment::episodes`]); no result changes.
    pub record_episodes: bool,
    /// The sessions to run, by index: session `k`'s stream derives from the configuration
    /// and `k` alone (SPEC §6), so sessions `A..B` run alone are those sessions of the
    /// whole run, bit for bit.
    pub sessions: SessionRange,
    /// The snapshots the shell replays of these sessions once they have run
    /// ([`snapshot::replay`]): not part of the run, but of the memory it needs.
    pub snapshot: Option<&'a snapshot::SnapshotSpec>,
}

/// Sessions `start..end` of a configuration (half-open, 0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub struct SessionRange {
    pub start: u32,
    pub end: u32,
}

impl SessionRange {
    /// Every session of a configuration of `sessions` sessions.
    pub fn all(sessions: u32) -> Self {
        SessionRange {
            start: 0,
            end: sessions,
        }
    }

    pub fn len(self) -> u32 {
        self.end.saturating_sub(self.start)
    }

    pub fn is_empty(self) -> bool {
        self.len() == 0
    }
}

impl std::fmt::Display for SessionRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}..{}", self.start, self.end)
    }
}

impl<'a> Job<'a> {
    /// Every session of `config` on `domain`, without recording episodes.
    pub fn new(config: &'a Config, domain: &'a Domain) -> Self {
        Job {
            config,
            domain,
            record_episodes: false,
            sessions: SessionRange::all(config.sessions),
            snapshot: None,
        }
    }

    /// The same job, running only `sessions`.
    pub fn sessions(self, sessions: SessionRange) -> Self {
        Job { sessions, ..self }
    }

    /// The same job, keeping every episode's row.
    pub fn recording_episodes(self) -> Self {
        Job {
            record_episodes: true,
            ..self
        }
    }

    /// The same job, whose sessions are snapshotted as `spec` says once they have run.
    pub fn snapshotted(self, spec: Option<&'a snapshot::SnapshotSpec>) -> Self {
        Job {
            snapshot: spec,
            ..self
        }
    }
}

/// An experiment's results: every session's measures and the learning curves.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// In session order, the job's sessions only.
    pub sessions: Vec<SessionResult>,
    /// In session order, when the job recorded episodes; empty otherwise.
    pub episodes: Vec<SessionEpisodes>,
    pub curves: CurveAccumulator,
    /// Steps simulated, over all sessions.
    pub session_steps: u64,
    /// Lane-steps issued; `session_steps / lane_steps` is the lane utilisation.
    pub lane_steps: u64,
    /// From the first session's start to the last one's end.
    pub wall_seconds: f64,
}

impl Experiment {
    pub fn summary(&self, domain: &Domain) -> Vec<CriterionSummary> {
        summarize(&domain.criteria, &self.sessions)
    }

    /// Sessions whose learner ended with a value that is not finite.
    pub fn diverged(&self) -> u32 {
        self.sessions.iter().filter(|s| s.diverged).count() as u32
    }

    pub fn lane_utilisation(&self) -> f64 {
        if self.lane_steps == 0 {
            1.0
        } else {
            self.session_steps as f64 / self.lane_steps as f64
        }
    }
}

/// The start state of each episode of session `session` of `config` on a domain that
/// presents its starts in an order drawn per session ([`Domain::presentations`]), drawn as
/// the engines draw it; empty for a domain that draws each episode's start.
pub fn presentation_order(config: &Config, domain: &Domain, session: u32) -> Vec<u32> {
    let plan = Plan::new(config, domain);
    let mut s = Session::new(&plan);
    s.begin(&plan, session);
    std::mem::take(&mut s.order)
}

/// Runs every session of `config` on `domain`.
pub fn run(config: &Config, domain: &Domain, options: &RunOptions) -> Result<Experiment, Error> {
    run_job(Job::new(config, domain), options)
}

/// Runs every session of `job`.
pub fn run_job(job: Job, options: &RunOptions) -> Result<Experiment, Error> {
    let mut result = None;
    run_each(&[job], options, |_, experiment| {
        result = Some(experiment);
        Ok::<(), Error>(())
    })?;
    Ok(result.expect("run_each hands over every experiment"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Step sizes that validation refuses drive preferences to NaN, where no action is a
    /// greedy candidate: the corner the unchecked reads must survive. Both engines must act
    /// within the domain, agree, and report the sessions as diverged.
    #[test]
    fn nan_preferences_act_uniformly_and_count_as_diverged() {
        let config = Config {
            domain: crate::config::DomainKind::Maze,
            model: "RL".parse().unwrap(),
            alpha: 5.0,
            beta: 5.0,
            sessions: 20,
            episodes: 200,
            stable_episodes: 10,
            ..Config::default()
        };
        assert!(config.validate().is_err());
        let domain = config.build_domain(None).unwrap();
        let plan = Plan::new(&config, &domain);
        let run = |engine: EngineKind| {
            let queue = Queue::new(SessionRange::all(config.sessions));
            let output = match engine {
                EngineKind::Reference => {
                    reference::work::<crate::learner::Rl, episodes::Off>(&plan, &queue, None)
                }
                EngineKind::Batch => {
                    batch::work::<crate::learner::Rl, episodes::Off>(&plan, &queue, None)
                }
            };
            let mut sessions = output.unwrap().sessions;
            sessions.sort_unstable_by_key(|s| s.session);
            sessions
        };
        let (reference, batch) = (run(EngineKind::Reference), run(EngineKind::Batch));
        assert_eq!(reference, batch);
        assert_eq!(reference.len(), 20);
        assert!(reference.iter().all(|s| s.diverged), "{reference:?}");
        assert!(reference
            .iter()
            .all(|s| s.steps_total <= u64::from(config.episodes * config.max_steps)));
    }

    /// A cancelled run stops taking sessions and hands over no experiment it could not
    /// finish, even with more configurations than may be in flight (workers waiting for room
    /// must be woken, not left waiting for completions that never come).
    #[test]
    fn a_cancelled_run_stops_early_and_hands_over_nothing_unfinished() {
        use std::sync::atomic::{AtomicU64, Ordering};
        let config = Config {
            sessions: 200,
            episodes: 100,
            stable_episodes: 10,
            ..Config::default()
        };
        let domain = config.build_domain(None).unwrap();
        let jobs = vec![Job::new(&config, &domain); 3 * schedule::IN_FLIGHT];
        let cancel = AtomicBool::new(false);
        let ran = AtomicU64::new(0);
        let count = |_| {
            if ran.fetch_add(1, Ordering::Relaxed) + 1 == 300 {
                cancel.store(true, Ordering::Relaxed);
            }
        };
        let options = RunOptions {
            threads: 2,
            progress: Some(&count),
            cancel: Some(&cancel),
            ..RunOptions::new(EngineKind::Batch)
        };
        let mut handed_over = Vec::new();
        let outcome = run_each(&jobs, &options, |n, experiment| {
            handed_over.push((n, experiment.sessions.len()));
            Ok::<(), Error>(())
        });
        assert!(matches!(outcome, Err(Error::Cancelled)), "{outcome:?}");
        // At most a worker's lanes of sessions were in flight when the 300th ended, so the
        // third configuration's 200 never all ran.
        assert!(handed_over.len() <= 2, "{handed_over:?}");
        assert!(handed_over
            .iter()
            .enumerate()
            .all(|(i, &(n, len))| n == i && len == 200));
        let ran = ran.load(Ordering::Relaxed);
        assert!(
            ran < 300 + 2 * 2 * crate::lane::WIDTH as u64,
            "{ran} sessions ran"
        );

        // Cancelled before the start: no session runs.
        let ran_before = AtomicU64::new(0);
        let count = |_| {
            ran_before.fetch_add(1, Ordering::Relaxed);
        };
        let options = RunOptions {
            progress: Some(&count),
            ..options
        };
        assert!(matches!(
            run(&config, &domain, &options),
            Err(Error::Cancelled)
        ));
        assert_eq!(ran_before.load(Ordering::Relaxed), 0);
    }

    /// A property: under erroneous teaching (e_f = e_i = 0.5, where nothing learns
    /// from feedback) and the largest step sizes validation accepts, no model's tables leave
    /// the finite numbers over at least 10^6 session-steps.
    #[test]
    fn a_million_noisy_steps_stay_finite_for_every_model() {
        for name in crate::config::Model::ALL {
            let mut sessions = 16;
            loop {
                let config = Config {
                    domain: crate::config::DomainKind::Maze,
                    model: name.parse().unwrap(),
                    feedback_error: 0.5,
                    instruction_error: 0.5,
                    alpha: 1.0,
                    beta: 1.0,
                    gamma: 1.0,
                    sessions,
                    episodes: 1000,
                    stable_episodes: 10,
                    ..Config::default()
                };
                let domain = config.build_domain(None).unwrap();
                let options = RunOptions::new(EngineKind::Batch);
                let experiment = run(&config, &domain, &options).unwrap();
                assert_eq!(experiment.diverged(), 0, "{name}");
                if experiment.session_steps >= 1_000_000 {
                    break;
                }
                sessions *= 4;
            }
        }
    }
}
