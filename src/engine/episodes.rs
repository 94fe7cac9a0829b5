//! Per-episode recording, when asked for (SPEC §5's per-episode measures: steps, outcome,
//! return, feedback and instructions of every episode of every session), and the per-step
//! counts of what a session did ([`crate::measure::behaviour`]), also when asked for.
//!
//! Recording is chosen per configuration ([`super::Job::record_episodes`]) and compiled in
//! per step: the step is generic over [`Recording`], and its [`Off`] copy — the default
//! path — neither sums the return nor keeps a row, so it is the step it was before
//! recording existed (`benches/instructions.sh`). [`Counted`] is the copy that counts steps
//! without recording episodes: counting costs up to 3 % of a step (maze FB), too much to pay
//! on every sweep for measures most never read.
//!
//! Rows are kept per session as columns ([`SessionEpisodes`]): a lane fills its session's,
//! hands it to its worker when the session ends, and the experiment puts them in session
//! order, as it does the sessions' results. A row is [`ROW_BYTES`] bytes, so a configuration
//! at the paper's scale (1000 sessions × 1000 episodes) holds about 21 MB of them until it
//! is written.

use crate::domain::Outcome;
use crate::measure::EpisodeRecord;

/// Whether a step records its episode, and whether it counts what the session does
/// ([`crate::measure::behaviour`]), as a type: the engines' steps are generic over it.
pub(crate) trait Recording {
    /// The episode's row is kept.
    const ON: bool;
    /// The step is counted: its state's visits and, with feedback, whether it was −1.
    const COUNTS: bool;
}

/// The default path: no return is summed, no row kept, nothing counted.
pub(crate) struct Off;

/// Steps are counted (parameter `behaviour`, or the robot domain); no row is kept.
pub(crate) struct Counted;

/// Every episode's row is kept, and steps are counted (whether the results keep the counts
/// is the plan's [`super::Plan::behaviour`]).
pub(crate) struct On;

impl Recording for Off {
    const ON: bool = false;
    const COUNTS: bool = false;
}

impl Recording for Counted {
    const ON: bool = false;
    const COUNTS: bool = true;
}

impl Recording for On {
    const ON: bool = true;
    const COUNTS: bool = true;
}

/// The bytes of one recorded episode in memory: steps, return, feedback, instructions and
/// the outcome.
pub const ROW_BYTES: usize = 4 + 8 + 4 + 4 + 1;

/// One session's episodes, a row per episode in episode order, as columns.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SessionEpisodes {
    pub session: u32,
    pub steps: Vec<u32>,
    pub outcome: Vec<Outcome>,
    /// See [`EpisodeRecord::return_`].
    pub return_: Vec<f64>,
    pub feedback: Vec<u32>,
    pub instructions: Vec<u32>,
}

impl SessionEpisodes {
    /// Room for `episodes` rows of session `session`, allocated once.
    pub(crate) fn with_capacity(session: u32, episodes: u32) -> Self {
        let n = episodes as usize;
        SessionEpisodes {
            session,
            steps: Vec::with_capacity(n),
            outcome: Vec::with_capacity(n),
            return_: Vec::with_capacity(n),
            feedback: Vec::with_capacity(n),
            instructions: Vec::with_capacity(n),
        }
    }

    /// Appends the next episode, whose return was summed.
    pub(crate) fn push(&mut self, record: &EpisodeRecord, return_: f64) {
        self.steps.push(record.steps);
        self.outcome.push(record.outcome);
        self.return_.push(return_);
        self.feedback.push(record.feedback);
        self.instructions.push(record.instructions);
    }

    /// Episodes recorded.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// Episode `k`'s record.
    ///
    /// # Panics
    /// When `k` is not below [`SessionEpisodes::len`].
    pub fn record(&self, k: usize) -> EpisodeRecord {
        EpisodeRecord {
            steps: self.steps[k],
            outcome: self.outcome[k],
            feedback: self.feedback[k],
            instructions: self.instructions[k],
            return_: Some(self.return_[k]),
        }
    }
}
