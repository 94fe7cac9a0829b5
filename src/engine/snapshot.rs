//! Snapshots of what a learner learned (SPEC §5.1): the tables of a few sessions at the ends
//! of chosen episodes, and in every episode of those sessions the share of steps in which the
//! Instruction Model decided (SPEC §4.4).
//!
//! A [`SnapshotSpec`] names the episodes (1-based: `1` is the end of the first episode) and how
//! many sessions, the first of the configuration, are snapshotted. Nothing of it enters the
//! engines: [`replay`] runs those sessions again, one at a time, through the reference step
//! ([`super::reference`]), which SPEC §6 holds to give the batch engine's results session for
//! session, and copies the tables at each chosen episode's end. The default step, and the
//! batch engine's instruction counts, pay nothing for snapshots; a snapshot costs its
//! sessions a second, scalar run (4 of 1000 sessions: well under 1 % of a sweep's time).
//! The replayed sessions' episodes ([`SessionSnapshot::episodes`]) are the batch engine's
//! recording of them, bit for bit (`tests/snapshots.rs`).
//!
//! ```
//! use tics_core::config::Config;
//! use tics_core::engine::snapshot::{replay, SnapshotSpec};
//! let config = Config { model: "FB+PU".parse().unwrap(), episodes: 20, stable_episodes: 5, ..Config::default() };
//! let domain = config.build_domain(None).unwrap();
//! let spec = SnapshotSpec { episodes: vec![1, 20], sessions: 2 };
//! spec.check(&config).unwrap();
//! let snapshots = replay(&config, &domain, &spec, 0..2);
//! assert_eq!(snapshots.len(), 2);
//! assert_eq!(snapshots[0].tables.len(), 2);
//! assert_eq!(snapshots[0].im_steps.len(), 20);
//! ```

use rayon::prelude::*;

use super::episodes::{On, SessionEpisodes};
use super::{reference, Plan, Progress, Session};
use crate::config::Config;
use crate::domain::Domain;
use crate::learner::with_learner;
use crate::measure::CurveAccumulator;
use crate::Error;

/// The most sessions a configuration may snapshot: snapshots are pictures of a few learners,
/// not a second dataset (every session's measures are in the sessions file).
pub const MAX_SNAPSHOT_SESSIONS: u32 = 64;

/// The sessions snapshotted when the episodes are given and the sessions are not.
pub const DEFAULT_SNAPSHOT_SESSIONS: u32 = 4;

/// Which episodes' ends to snapshot, in which sessions.
#[derive(Clone, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub struct SnapshotSpec {
    /// 1-based episode numbers, increasing: `k` is the end of the `k`-th episode.
    pub episodes: Vec<u32>,
    /// Sessions `0..sessions` of the configuration are snapshotted.
    pub sessions: u32,
}

impl SnapshotSpec {
    /// Refuses episodes that are zero, unsorted, repeated or beyond the configuration's
    /// `episodes`, and a session count of zero, above the configuration's `sessions` or
    /// above [`MAX_SNAPSHOT_SESSIONS`], naming the key (as a sweep file spells it) and the fix.
    pub fn check(&self, config: &Config) -> Result<(), Error> {
        let episodes = config.normalized().episodes;
        let key = "snapshot-episodes";
        if self.episodes.is_empty() {
            return Err(Error::param(
                key,
                "no episode is given; list the episodes whose ends to snapshot, e.g. 1,10,100",
            ));
        }
        for (i, &k) in self.episodes.iter().enumerate() {
            if k == 0 {
                return Err(Error::param(
                    key,
                    format!("episodes are counted from 1 (the end of the first episode); replace 0 by a number from 1 to {episodes}"),
                ));
            }
            if k > episodes {
                return Err(Error::param(
                    key,
                    format!("{k} is beyond the session's {episodes} episodes; give episodes from 1 to {episodes}"),
                ));
            }
            if i > 0 && k <= self.episodes[i - 1] {
                return Err(Error::param(
                    key,
                    format!(
                        "{} then {k}: list each episode once, in increasing order",
                        self.episodes[i - 1]
                    ),
                ));
            }
        }
        let most = MAX_SNAPSHOT_SESSIONS.min(config.sessions);
        if self.sessions == 0 || self.sessions > most {
            return Err(Error::param(
                "snapshot-sessions",
                format!(
                    "{} sessions cannot be snapshotted; give 1 to {most} (at most the configuration's {} sessions and at most {MAX_SNAPSHOT_SESSIONS})",
                    self.sessions, config.sessions
                ),
            ));
        }
        Ok(())
    }

    /// The snapshotted sessions among `start..end`.
    pub fn sessions_among(&self, start: u32, end: u32) -> std::ops::Range<u32> {
        start.min(self.sessions)..end.min(self.sessions)
    }

    /// `episodes=1,10,100;sessions=4`: what a snapshot file records it was made with.
    pub fn label(&self) -> String {
        let episodes: Vec<String> = self.episodes.iter().map(u32::to_string).collect();
        format!("episodes={};sessions={}", episodes.join(","), self.sessions)
    }
}

/// A learner's tables at one episode's end, as the session holds them: row-major over
/// learner states (`p`, `v`) and signals (`p_signal`, `v_signal`), empty where the model has
/// no such table (`v` without RL, the signal tables without PU or RU, `v_signal` without RU).
#[derive(Clone, Debug, PartialEq)]
pub struct Tables {
    /// The episode at whose end they were copied, 0-based as in the episodes dataset.
    pub episode: u32,
    /// The Task Model's actor preferences `p(s,a)` (q-robot: its `Q(o,a)`).
    pub p: Vec<f32>,
    /// The Task Model's critic `V(s)`.
    pub v: Vec<f32>,
    /// The Instruction Model's `p_I(i,a)`.
    pub p_signal: Vec<f32>,
    /// RU's critic `V_I(i)`.
    pub v_signal: Vec<f32>,
}

/// One replayed session: its teacher's signals, its tables at the chosen episodes, and per
/// episode the steps in which the Instruction Model decided.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionSnapshot {
    pub session: u32,
    /// Per signal, the action the teacher means by it (SPEC §3, §9.1): drawn per session.
    pub signal_action: Vec<u8>,
    /// At each of the spec's episodes, in order.
    pub tables: Vec<Tables>,
    /// Per episode, the steps whose action came from the Instruction Model's policy (SPEC
    /// §4.4's decision, before ε's random draw); always 0 for a model without PU or RU and
    /// for q-robot, whose Instruction Model acts by shaping (SPEC §8.2), not by arbitration.
    pub im_steps: Vec<u32>,
    /// Every episode's row, as the batch engine records it.
    pub episodes: SessionEpisodes,
}

impl SessionSnapshot {
    /// Episode `k`'s share of steps in which the Instruction Model decided.
    pub fn im_share(&self, k: usize) -> f64 {
        f64::from(self.im_steps[k]) / f64::from(self.episodes.steps[k].max(1))
    }
}

/// Replays `sessions` of `config` on `domain` through the reference step and snapshots them
/// as `spec` says; in session order. The sessions run in parallel, each on its own.
pub fn replay(
    config: &Config,
    domain: &Domain,
    spec: &SnapshotSpec,
    sessions: std::ops::Range<u32>,
) -> Vec<SessionSnapshot> {
    let mut plan = Plan::new(config, domain);
    // Recording changes no result; it gives the replay the episodes to compare.
    plan.record_episodes = true;
    let plan = &plan;
    sessions
        .into_par_iter()
        .map(|index| {
            with_learner!(plan.model, plan.learner, L => replay_one::<L>(plan, spec, index))
        })
        .collect()
}

fn replay_one<L: crate::learner::Learner>(
    plan: &Plan,
    spec: &SnapshotSpec,
    index: u32,
) -> SessionSnapshot {
    let mut curves = CurveAccumulator::new(plan.episodes, plan.max_steps);
    let mut session = Session::new(plan);
    session.begin(plan, index);
    let per_action = session.teacher.n_signals() / plan.domain.n_actions;
    let mut signal_action = vec![0u8; session.teacher.n_signals()];
    for (k, &signal) in session.teacher.signal_of.iter().enumerate() {
        signal_action[signal as usize] = (k / per_action) as u8;
    }
    let mut tables = Vec::with_capacity(spec.episodes.len());
    let mut im_steps = Vec::with_capacity(plan.episodes as usize);
    let mut wanted = spec.episodes.iter().peekable();
    let mut decided = 0u32;
    loop {
        let shown = session.observe::<L>(plan);
        decided += u32::from(reference::decide::<L>(plan, &session, shown).1);
        let progress = reference::step_observed::<L, On>(plan, &mut session, shown, &mut curves);
        if matches!(progress, Progress::Running) {
            continue;
        }
        im_steps.push(std::mem::take(&mut decided));
        let ended = im_steps.len() as u32;
        if wanted.next_if_eq(&&ended).is_some() {
            // The next episode has begun, which leaves the tables as the episode left them.
            tables.push(Tables {
                episode: ended - 1,
                p: session.p.clone(),
                v: session.v.clone(),
                p_signal: session.p_signal.clone(),
                v_signal: session.v_signal.clone(),
            });
        }
        if matches!(progress, Progress::Finished(_)) {
            break;
        }
    }
    SessionSnapshot {
        session: index,
        signal_action,
        tables,
        im_steps,
        episodes: session.take_episodes(),
    }
}

/// The entries of one snapshot of `config` on `domain`, `[|p|, |v|, |p_I|, |V_I|]`, as a
/// [`Session`] sizes its tables (computed, not allocated: a store asks for it per file).
pub fn table_sizes(config: &Config, domain: &Domain) -> [usize; 4] {
    let model = config.model;
    let (states, actions) = (domain.n_learner_states, domain.n_actions);
    let signals = n_signals(config, domain);
    let ru = model.interpretation == Some(crate::config::Interpretation::Ru)
        && config.learner == crate::config::LearnerKind::Tics;
    [
        states * actions,
        if model.rl { states } else { 0 },
        if model.interprets() {
            signals * actions
        } else {
            0
        },
        if ru { signals } else { 0 },
    ]
}

/// The signals of `config`'s teacher on `domain`, `|I|`, as its [`crate::teacher::Teacher`]
/// has them: `C·|A|` for a model with PU or RU, `|A|` otherwise.
pub fn n_signals(config: &Config, domain: &Domain) -> usize {
    if config.model.interprets() {
        config.signals_per_action as usize * domain.n_actions
    } else {
        domain.n_actions
    }
}
