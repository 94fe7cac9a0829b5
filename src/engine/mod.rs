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
//! Random draws, in a session's own [`Stream`]: at the session's start the teacher's
//! permutation and subsets; at each episode's start the start state (when there is more than
//! one); per step an erroneous-instruction draw (when `e_i > 0` and the teacher instructs),
//! the action draw (when ε > 0 or the greedy choice is tied) and an erroneous-feedback draw
//! (when `e_f > 0` and feedback is given).
//!
//! [`reference`](mod@reference) runs the phases for one session at a time with `f32`; [`batch`] runs them
//! for [`WIDTH`](crate::lane::WIDTH) sessions in lockstep with SIMD vectors, refilling a
//! finished lane with the next pending session (and finishing its last few sessions with the
//! reference step). Either spreads its work over `threads` workers that take sessions from
//! one queue; results are put back in session order, and curve histograms add up exactly,
//! so thread count and order of work never change a bit. [`run`] runs one configuration;
//! [`run_each`] runs many back to back on the same workers, which go on to the next
//! configuration as soon as the current one has no session left to hand out.

pub mod batch;
pub mod memory;
pub mod reference;
#[cfg(test)]
mod scenarios;

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Instant;

use crate::config::MAX_SESSION_STEPS;
use crate::config::{Config, Decision, Interpretation};
use crate::domain::MAX_ACTIONS;
use crate::domain::{Domain, Outcome};
use crate::learner::contingency::{perceive, NO_SIGNAL};
use crate::learner::instruction::{self, Pending};
use crate::learner::shaping::{choose_action, epsilon_at};
use crate::learner::task_model::Params;
use crate::measure::{
    summarize, CriterionSummary, CurveAccumulator, EpisodeRecord, SessionRecorder, SessionResult,
};
use crate::rng::{below, Stream};
use crate::teacher::{Rates, Teacher};
use crate::Error;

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
}

impl RunOptions<'_> {
    pub fn new(engine: EngineKind) -> Self {
        RunOptions {
            engine,
            threads: 0,
            progress: None,
        }
    }
}

/// An experiment's results: every session's measures and the learning curves.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// Indexed by session.
    pub sessions: Vec<SessionResult>,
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

/// Runs every session of `config` on `domain`.
pub fn run(config: &Config, domain: &Domain, options: &RunOptions) -> Result<Experiment, Error> {
    let mut result = None;
    run_each(&[(config, domain)], options, |_, experiment| {
        result = Some(experiment);
        Ok::<(), Error>(())
    })?;
    Ok(result.expect("run_each hands over every experiment"))
}

/// How many configurations [`run_each`] keeps in flight at most: enough that a worker rarely
/// waits for another's long last session, few enough that their curve histograms stay small.
const IN_FLIGHT: usize = 8;

/// Runs every configuration of `jobs`, in order, on one pool of workers, and hands each
/// experiment to `finished` (on the calling thread, in order) as soon as its last session
/// ends. A worker that finds no session left in one configuration goes on to the next while
/// the others finish theirs, so no core waits for another core's last session. Every
/// configuration is checked before any session runs; after `finished` fails, no further
/// configuration is started and its error is returned.
pub fn run_each<E: From<Error>>(
    jobs: &[(&Config, &Domain)],
    options: &RunOptions,
    mut finished: impl FnMut(usize, Experiment) -> Result<(), E>,
) -> Result<(), E> {
    for (config, _) in jobs {
        config.validate()?;
    }
    let threads = if options.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        options.threads
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::param("threads", e.to_string()))?;
    let slots: Vec<Slot> = jobs
        .iter()
        .map(|&(config, domain)| Slot::new(config, domain))
        .collect();
    let flow = Flow {
        completed: Mutex::new(0),
        changed: Condvar::new(),
        stop: AtomicBool::new(false),
    };
    let (sender, receiver) = std::sync::mpsc::channel::<Message>();
    let (slots, flow) = (&slots, &flow);
    let mut outcome = Ok(());
    pool.in_place_scope(|scope| {
        scope.spawn_broadcast(move |_, _| {
            let _farewell = Farewell {
                sender: &sender,
                flow,
            };
            for (index, slot) in slots.iter().enumerate() {
                if !flow.wait_for_room(index) {
                    break;
                }
                let output = match options.engine {
                    EngineKind::Reference => {
                        reference::work(&slot.plan, &slot.queue, options.progress)
                    }
                    EngineKind::Batch => batch::work(&slot.plan, &slot.queue, options.progress),
                };
                if let Some(experiment) = slot.absorb(output, threads) {
                    // Sent before this worker moves on, so experiments arrive in order.
                    let _ = sender.send(Some((index, experiment)));
                    flow.complete_one();
                }
            }
        });
        // Each worker ends with a `None`.
        let mut running = threads;
        while running > 0 {
            match receiver.recv() {
                Ok(Some((index, experiment))) => {
                    if outcome.is_ok() {
                        outcome = finished(index, experiment);
                        if outcome.is_err() {
                            flow.halt();
                        }
                    }
                }
                Ok(None) => running -= 1,
                Err(_) => break,
            }
        }
    });
    outcome
}

type Message = Option<(usize, Experiment)>;

/// A worker's last word, said even when it panics: the calling thread counts the `None`s,
/// and a panic stops the others so that nobody waits for a configuration that cannot end.
struct Farewell<'a> {
    sender: &'a std::sync::mpsc::Sender<Message>,
    flow: &'a Flow,
}

impl Drop for Farewell<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.flow.halt();
        }
        let _ = self.sender.send(None);
    }
}

/// One configuration while workers pass through it.
struct Slot<'a> {
    plan: Plan<'a>,
    queue: Queue,
    partial: Mutex<Partial>,
}

/// What the workers that have finished with a configuration handed back so far.
#[derive(Default)]
struct Partial {
    /// Made from the first worker's output, so a configuration not yet reached holds no
    /// memory.
    experiment: Option<Experiment>,
    workers: usize,
    started: Option<Instant>,
}

impl<'a> Slot<'a> {
    fn new(config: &Config, domain: &'a Domain) -> Self {
        Slot {
            plan: Plan::new(config, domain),
            queue: Queue::new(config.sessions),
            partial: Mutex::new(Partial::default()),
        }
    }

    /// Adds one worker's output (`None`: it found no session left); the last of `workers`
    /// gets the whole experiment.
    fn absorb(&self, output: Option<WorkerOutput>, workers: usize) -> Option<Experiment> {
        let mut partial = self.partial.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(output) = output {
            partial.started = Some(
                partial
                    .started
                    .map_or(output.started, |t| t.min(output.started)),
            );
            match &mut partial.experiment {
                Some(experiment) => {
                    experiment.curves.merge(&output.curves);
                    experiment.sessions.extend(output.sessions);
                    experiment.lane_steps += output.lane_steps;
                }
                none => {
                    *none = Some(Experiment {
                        sessions: output.sessions,
                        curves: output.curves,
                        session_steps: 0,
                        lane_steps: output.lane_steps,
                        wall_seconds: 0.0,
                    })
                }
            }
        }
        partial.workers += 1;
        if partial.workers < workers {
            return None;
        }
        let wall = partial.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let mut experiment = partial
            .experiment
            .take()
            .expect("a configuration has sessions, so some worker ran the first");
        experiment.session_steps = experiment.sessions.iter().map(|s| s.steps_total).sum();
        experiment.sessions.sort_unstable_by_key(|s| s.session);
        experiment.wall_seconds = wall;
        Some(experiment)
    }
}

/// How far the workers may run ahead, and whether they should stop.
struct Flow {
    /// Configurations completed (they complete in order).
    completed: Mutex<usize>,
    changed: Condvar,
    stop: AtomicBool,
}

impl Flow {
    /// Waits until configuration `index` may start; `false` when the run is stopping.
    fn wait_for_room(&self, index: usize) -> bool {
        let mut completed = self.completed.lock().unwrap_or_else(|e| e.into_inner());
        while index >= *completed + IN_FLIGHT && !self.stop.load(Ordering::Relaxed) {
            completed = self
                .changed
                .wait(completed)
                .unwrap_or_else(|e| e.into_inner());
        }
        !self.stop.load(Ordering::Relaxed)
    }

    fn complete_one(&self) {
        *self.completed.lock().unwrap_or_else(|e| e.into_inner()) += 1;
        self.changed.notify_all();
    }

    fn halt(&self) {
        self.stop.store(true, Ordering::Relaxed);
        let _guard = self.completed.lock().unwrap_or_else(|e| e.into_inner());
        self.changed.notify_all();
    }
}

/// The sessions still to run, handed out in index order to whichever worker asks.
pub(crate) struct Queue {
    next: AtomicU32,
    end: u32,
}

impl Queue {
    pub(crate) fn new(sessions: u32) -> Self {
        Queue {
            next: AtomicU32::new(0),
            end: sessions,
        }
    }

    pub(crate) fn take(&self) -> Option<u32> {
        let index = self.next.fetch_add(1, Ordering::Relaxed);
        (index < self.end).then_some(index)
    }
}

/// What one worker hands back.
pub(crate) struct WorkerOutput {
    pub sessions: Vec<SessionResult>,
    pub curves: CurveAccumulator,
    pub lane_steps: u64,
    /// When it began its first session.
    pub started: Instant,
}

/// A configuration compiled for stepping: everything the step reads, in the types it uses.
///
/// Made only by [`Plan::new`], which checks the domain's tables: the engines read them, and
/// the session tables sized from them, without bounds checks (see `at`).
#[derive(Clone, Debug)]
pub struct Plan<'a> {
    domain: &'a Domain,
    pub params: Params,
    pub rl: bool,
    pub fb: bool,
    pub interpretation: Option<Interpretation>,
    pub im_only: bool,
    pub rates: Rates,
    pub epsilon: f64,
    pub epsilon_decay: f64,
    /// The first session step at which ε is 0 (it stays 0 from there on).
    pub explore_steps: u64,
    pub episodes: u32,
    pub max_steps: u32,
    pub stable_episodes: u32,
    pub stream_key: u64,
}

impl<'a> Plan<'a> {
    /// # Panics
    /// When `domain`'s tables name a state or an action out of range, which no domain built
    /// by [`crate::domain`] does.
    pub fn new(config: &Config, domain: &'a Domain) -> Self {
        check_tables(domain);
        let config = &config.normalized();
        let interpretation = config.model.interpretation;
        Plan {
            domain,
            params: Params {
                gamma: config.gamma as f32,
                alpha: config.alpha as f32,
                beta: config.beta as f32,
            },
            rl: config.model.rl,
            fb: config.model.fb,
            interpretation,
            im_only: config.decision == Decision::ImOnly,
            rates: Rates {
                instructs: interpretation.is_some(),
                evaluates: config.model.fb,
                instruction_rate: config.instruction_rate,
                instruction_error: config.instruction_error,
                feedback_rate: config.feedback_rate,
                feedback_error: config.feedback_error,
            },
            epsilon: config.epsilon,
            epsilon_decay: config.epsilon_decay,
            explore_steps: explore_steps(config.epsilon, config.epsilon_decay),
            episodes: config.episodes,
            max_steps: config.max_steps,
            stable_episodes: config.stable_episodes,
            stream_key: config.stream_key(domain),
        }
    }
}

/// What the unchecked reads of the step rely on: every table has one entry per state or
/// state-action pair, and every state and action it names is in range.
fn check_tables(d: &Domain) {
    let pairs = d.n_states * d.n_actions;
    assert!(
        (2..=MAX_ACTIONS).contains(&d.n_actions)
            && d.next.len() == pairs
            && d.reward.len() == pairs
            && d.outcome.len() == pairs
            && d.teacher.len() == d.n_states
            && !d.starts.is_empty(),
        "domain `{}`: its tables do not have one entry per state-action pair",
        d.name
    );
    assert!(
        d.next
            .iter()
            .chain(&d.starts)
            .all(|&s| (s as usize) < d.n_states)
            && d.teacher.iter().all(|&a| (a as usize) < d.n_actions),
        "domain `{}`: a table names a state or an action out of range",
        d.name
    );
}

/// The first session step `t` with `ε_t = 0`, or `u64::MAX` when ε never reaches 0.
/// `ε_t` does not increase with `t`, so a binary search finds it.
fn explore_steps(epsilon: f64, decay: f64) -> u64 {
    let (mut lo, mut hi) = (0u64, MAX_SESSION_STEPS + 1);
    if epsilon_at(epsilon, decay, hi) > 0.0 {
        return u64::MAX;
    }
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if epsilon_at(epsilon, decay, mid) > 0.0 {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo
}

/// `table[i]` without a bounds check.
///
/// # Safety
/// `i < table.len()`. The step only forms indices from states, actions and signals of the
/// plan's domain, and each is in range by construction:
/// * states come from the domain's `starts` and `next` tables, which [`Plan::new`] checked;
/// * actions come from [`choose_action`], which returns an action below `|A|` whatever its
///   candidates — even none, as with NaN preferences (the engine test
///   `nan_preferences_act_uniformly_and_count_as_diverged` drives both engines there);
/// * signals are actions' ids under the teacher's permutation of `0..|A|`.
///
/// A [`Session`]'s tables are sized from the same domain when it is made, are never
/// resized, and a session is only stepped with the plan it was made from.
#[inline(always)]
unsafe fn at<T: Copy>(table: &[T], i: usize) -> T {
    debug_assert!(i < table.len());
    // SAFETY: the caller's.
    unsafe { *table.get_unchecked(i) }
}

/// `&mut table[i]` without a bounds check; see [`at`].
#[inline(always)]
unsafe fn at_mut<T>(table: &mut [T], i: usize) -> &mut T {
    debug_assert!(i < table.len());
    // SAFETY: the caller's.
    unsafe { table.get_unchecked_mut(i) }
}

/// What the environment and the teacher made of an action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    pub action: u8,
    pub next: u32,
    pub reward: f32,
    pub outcome: Outcome,
    /// The feedback, `0` when none was given.
    pub feedback: f32,
    pub feedback_given: bool,
}

/// Where a session stands after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Progress {
    Running,
    /// The step ended an episode; the session goes on.
    EpisodeEnded(EpisodeRecord),
    /// The step ended the session's last episode.
    Finished(EpisodeRecord),
}

/// One session: its tables, its teacher, its stream and its place in the session.
///
/// Tables are row-major: `v[s]`, `p[s·A + a]`, `counts[s·A + i]`, `shown[s]` (`i*(s)`),
/// `v_signal[i]`, `p_signal[i·A + a]`. A `Session` is allocated once per lane and reset for
/// each session it runs.
#[derive(Clone, Debug)]
pub struct Session {
    index: u32,
    stream: Stream,
    teacher: Teacher,
    v: Vec<f32>,
    p: Vec<f32>,
    counts: Vec<u32>,
    shown: Vec<u8>,
    v_signal: Vec<f32>,
    p_signal: Vec<f32>,
    pending: Option<Pending>,
    /// The current state `s_t`.
    state: u32,
    episode: u32,
    episode_steps: u32,
    session_steps: u64,
    episode_feedback: u32,
    episode_instructions: u32,
    episode_reward: f64,
    recorder: SessionRecorder,
}

impl Session {
    fn new(plan: &Plan) -> Session {
        let d = plan.domain;
        let signalled = plan.interpretation.is_some();
        let table = |n: usize, used: bool| vec![0.0f32; if used { n } else { 0 }];
        Session {
            index: 0,
            stream: Stream::for_session(plan.stream_key, 0),
            teacher: Teacher::new(d, plan.rates),
            v: table(d.n_states, plan.rl),
            p: table(d.n_states * d.n_actions, true),
            counts: vec![
                0;
                if signalled {
                    d.n_states * d.n_actions
                } else {
                    0
                }
            ],
            shown: vec![NO_SIGNAL; d.n_states],
            v_signal: table(d.n_actions, plan.interpretation == Some(Interpretation::Ru)),
            p_signal: table(d.n_actions * d.n_actions, signalled),
            pending: None,
            state: 0,
            episode: 0,
            episode_steps: 0,
            session_steps: 0,
            episode_feedback: 0,
            episode_instructions: 0,
            episode_reward: 0.0,
            recorder: SessionRecorder::new(d.criteria.len()),
        }
    }

    /// Starts session `index` from scratch: zero tables, its own stream, a new teacher draw.
    fn begin(&mut self, plan: &Plan, index: u32) {
        self.index = index;
        self.stream = Stream::for_session(plan.stream_key, index);
        self.teacher.begin_session(&mut self.stream);
        self.v.fill(0.0);
        self.p.fill(0.0);
        self.counts.fill(0);
        self.shown.fill(NO_SIGNAL);
        self.v_signal.fill(0.0);
        self.p_signal.fill(0.0);
        self.episode = 0;
        self.session_steps = 0;
        self.recorder = SessionRecorder::new(plan.domain.criteria.len());
        self.begin_episode(plan);
    }

    fn begin_episode(&mut self, plan: &Plan) {
        let starts = &plan.domain.starts;
        let pick = if starts.len() > 1 {
            below(self.stream.draw(), starts.len() as u32) as usize
        } else {
            0
        };
        self.state = starts[pick];
        self.pending = None;
        self.episode_steps = 0;
        self.episode_feedback = 0;
        self.episode_instructions = 0;
        self.episode_reward = 0.0;
    }

    /// Phase 1: the teacher and the contingency model; returns `i*(s_t)`, or
    /// [`NO_SIGNAL`].
    #[inline(always)]
    fn observe(&mut self, plan: &Plan) -> u8 {
        if plan.interpretation.is_none() {
            return NO_SIGNAL;
        }
        let a = plan.domain.n_actions;
        let s = self.state as usize;
        // SAFETY: `s` is a state of the plan's domain (see `at`).
        let (preferred, shown) = unsafe { (at(&plan.domain.teacher, s), at(&self.shown, s)) };
        if let Some(signal) = self
            .teacher
            .instruct(self.state, preferred, shown, &mut self.stream)
        {
            perceive(
                &mut self.counts[s * a..(s + 1) * a],
                &mut self.shown[s],
                signal,
            );
            self.episode_instructions += 1;
        }
        // SAFETY: as above.
        let shown = unsafe { at(&self.shown, s) };
        if let Some(step) = self.pending.take() {
            if shown != NO_SIGNAL {
                instruction::ru(
                    &mut self.v_signal,
                    &mut self.p_signal,
                    a,
                    step,
                    Some(shown),
                    plan.params,
                );
            }
        }
        shown
    }

    /// Phase 3: the ε-greedy action among the greedy candidates `ties`.
    #[inline(always)]
    fn act(&mut self, plan: &Plan, ties: u32) -> u8 {
        if self.session_steps >= plan.explore_steps {
            // No exploration left: only ties are random.
            return choose_action(ties, plan.domain.n_actions as u32, 0.0, &mut self.stream);
        }
        let epsilon = epsilon_at(plan.epsilon, plan.epsilon_decay, self.session_steps);
        choose_action(
            ties,
            plan.domain.n_actions as u32,
            epsilon,
            &mut self.stream,
        )
    }

    /// Phase 4: the domain's response to `action` and the teacher's feedback.
    #[inline(always)]
    fn outcome(&mut self, plan: &Plan, action: u8) -> StepOutcome {
        let d = plan.domain;
        let s = self.state as usize;
        let sa = s * d.n_actions + action as usize;
        // SAFETY: `s` is a state and `action` an action of the plan's domain (see `at`).
        let (next, reward, outcome, preferred) = unsafe {
            (
                at(&d.next, sa),
                at(&d.reward, sa),
                at(&d.outcome, sa),
                at(&d.teacher, s),
            )
        };
        let feedback = self
            .teacher
            .feedback(self.state, action, preferred, &mut self.stream);
        StepOutcome {
            action,
            next,
            reward,
            outcome,
            feedback: feedback.unwrap_or(0.0),
            feedback_given: feedback.is_some(),
        }
    }

    /// Phase 6: RU's update for this step, the step's bookkeeping, and the episode's and
    /// session's ends. `shown` is `i*(s_t)` of phase 1.
    #[inline(always)]
    fn finish_step(
        &mut self,
        plan: &Plan,
        shown: u8,
        step: &StepOutcome,
        curves: &mut CurveAccumulator,
    ) -> Progress {
        let terminal = step.outcome.is_terminal();
        if plan.interpretation == Some(Interpretation::Ru) && shown != NO_SIGNAL {
            let rl_reward = if plan.rl { step.reward } else { 0.0 };
            let pending = Pending {
                signal: shown,
                action: step.action,
                reward: rl_reward + step.feedback,
            };
            if terminal {
                instruction::ru(
                    &mut self.v_signal,
                    &mut self.p_signal,
                    plan.domain.n_actions,
                    pending,
                    None,
                    plan.params,
                );
            } else {
                self.pending = Some(pending);
            }
        }
        self.episode_steps += 1;
        self.session_steps += 1;
        self.episode_reward += f64::from(step.reward);
        self.episode_feedback += u32::from(step.feedback_given);
        self.state = step.next;
        if !terminal && self.episode_steps < plan.max_steps {
            return Progress::Running;
        }
        if let Some(pending) = self.pending.take() {
            // A cut episode: the successor's signal is read as the model shows it.
            let shown = self.shown[self.state as usize];
            if shown != NO_SIGNAL {
                instruction::ru(
                    &mut self.v_signal,
                    &mut self.p_signal,
                    plan.domain.n_actions,
                    pending,
                    Some(shown),
                    plan.params,
                );
            }
        }
        let record = EpisodeRecord {
            steps: self.episode_steps,
            outcome: if terminal { step.outcome } else { Outcome::Cut },
            reward: self.episode_reward,
            feedback: self.episode_feedback,
            instructions: self.episode_instructions,
        };
        self.recorder
            .push(&record, &plan.domain.criteria, plan.stable_episodes);
        curves.push(self.episode, &record);
        self.episode += 1;
        if self.episode == plan.episodes {
            return Progress::Finished(record);
        }
        self.begin_episode(plan);
        Progress::EpisodeEnded(record)
    }

    /// The finished session's results.
    fn result(&self) -> SessionResult {
        // PERF: a fold without early exit, so the check vectorises.
        let finite = [&self.v, &self.p, &self.v_signal, &self.p_signal]
            .iter()
            .all(|table| table.iter().fold(true, |ok, x| ok & x.is_finite()));
        self.recorder.finish(self.index, !finite)
    }

    /// Steps taken in this session so far.
    fn steps(&self) -> u64 {
        self.session_steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::sorting;

    #[test]
    fn exploration_ends_exactly_where_epsilon_reaches_zero() {
        for (epsilon, decay) in [
            (0.1, 0.001),
            (0.3, 1e-7),
            (0.0, 0.001),
            (1.0, 0.3),
            (0.1, 0.0),
        ] {
            let t = explore_steps(epsilon, decay);
            if t == u64::MAX {
                assert!(epsilon_at(epsilon, decay, MAX_SESSION_STEPS) > 0.0);
                continue;
            }
            assert_eq!(
                epsilon_at(epsilon, decay, t),
                0.0,
                "ε={epsilon} decay={decay}"
            );
            assert!(t == 0 || epsilon_at(epsilon, decay, t - 1) > 0.0);
        }
        assert!((100..=101).contains(&explore_steps(0.1, 0.001)));
        assert_eq!(explore_steps(0.1, 0.0), u64::MAX);
    }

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
            let queue = Queue::new(config.sessions);
            let output = match engine {
                EngineKind::Reference => reference::work(&plan, &queue, None),
                EngineKind::Batch => batch::work(&plan, &queue, None),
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

    /// Issue 9's property: under erroneous teaching (e_f = e_i = 0.5, where nothing learns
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

    #[test]
    #[should_panic(expected = "out of range")]
    fn a_domain_that_names_a_state_out_of_range_is_refused() {
        let mut domain = sorting::build();
        domain.next[5] = domain.n_states as u32;
        Plan::new(&Config::default(), &domain);
    }
}
