//! The scheduler: configurations run back to back on one pool of workers, which take sessions
//! from a shared queue and hand back their results; results are put back in session order and
//! curve histograms add up exactly, so thread count and order of work never change a bit.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Instant;

use super::episodes::{Counted, Off, On, SessionEpisodes};
use super::{batch, reference, EngineKind, Experiment, Job, Plan, RunOptions, SessionRange};
use crate::measure::{CurveAccumulator, SessionResult};
use crate::Error;

/// How many configurations [`run_each`] keeps in flight at most: enough that a worker rarely
/// waits for another's long last session, few enough that their curve histograms stay small.
pub(crate) const IN_FLIGHT: usize = 8;

/// Runs every configuration of `jobs`, in order, on one pool of workers, and hands each
/// experiment to `finished` (on the calling thread, in order) as soon as its last session
/// ends. A worker that finds no session left in one configuration goes on to the next while
/// the others finish theirs, so no core waits for another core's last session. Every
/// configuration is checked before any session runs; after `finished` fails, no further
/// configuration is started and its error is returned. Once `options.cancel` is set, workers
/// take no new session, the experiments in flight are dropped and [`Error::Cancelled`] is
/// returned (unless every experiment had already been handed over).
pub fn run_each<E: From<Error>>(
    jobs: &[Job],
    options: &RunOptions,
    mut finished: impl FnMut(usize, Experiment) -> Result<(), E>,
) -> Result<(), E> {
    for job in jobs {
        job.config.validate()?;
        let range = job.sessions;
        if range.is_empty() || range.end > job.config.sessions {
            return Err(Error::param(
                "session-range",
                format!(
                    "{range} is not a non-empty range of the configuration's {} sessions; give A..B with A < B ≤ {}",
                    job.config.sessions, job.config.sessions
                ),
            )
            .into());
        }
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
        .map(|job| Slot::new(job, options.cancel))
        .collect();
    let flow = Flow {
        completed: Mutex::new(0),
        changed: Condvar::new(),
        stop: AtomicBool::new(false),
    };
    let (sender, receiver) = std::sync::mpsc::channel::<Message>();
    let (slots, flow) = (&slots, &flow);
    let mut outcome = Ok(());
    let mut handed_over = 0;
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
                let output = slot.work(options);
                if slot.queue.cancelled() {
                    // Its output may lack sessions that were never taken: nothing of this
                    // configuration is handed over, and waiting workers are woken to stop.
                    flow.halt();
                    break;
                }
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
                    handed_over += 1;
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
    let cancelled = options.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    if outcome.is_ok() && cancelled && handed_over < jobs.len() {
        return Err(Error::Cancelled.into());
    }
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
    queue: Queue<'a>,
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
    fn new(job: &Job<'a>, cancel: Option<&'a AtomicBool>) -> Self {
        let mut plan = Plan::new(job.config, job.domain);
        plan.record_episodes = job.record_episodes;
        Slot {
            plan,
            queue: Queue {
                cancel,
                ..Queue::new(job.sessions)
            },
            partial: Mutex::new(Partial::default()),
        }
    }

    /// Runs this worker's share of the configuration's sessions, with the step of its
    /// model and engine, recording episodes or not, counting steps or not.
    fn work(&self, options: &RunOptions) -> Option<WorkerOutput> {
        let (plan, queue, progress) = (&self.plan, &self.queue, options.progress);
        let recording = (plan.record_episodes, plan.behaviour);
        crate::learner::with_learner!(plan.model, plan.learner, L => match (options.engine, recording) {
            (EngineKind::Reference, (false, false)) => reference::work::<L, Off>(plan, queue, progress),
            (EngineKind::Reference, (false, true)) => reference::work::<L, Counted>(plan, queue, progress),
            (EngineKind::Reference, (true, _)) => reference::work::<L, On>(plan, queue, progress),
            (EngineKind::Batch, (false, false)) => batch::work::<L, Off>(plan, queue, progress),
            (EngineKind::Batch, (false, true)) => batch::work::<L, Counted>(plan, queue, progress),
            (EngineKind::Batch, (true, _)) => batch::work::<L, On>(plan, queue, progress),
        })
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
                    experiment.episodes.extend(output.episodes);
                    experiment.lane_steps += output.lane_steps;
                }
                none => {
                    *none = Some(Experiment {
                        sessions: output.sessions,
                        episodes: output.episodes,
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
        experiment.episodes.sort_unstable_by_key(|e| e.session);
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

/// The sessions still to run, handed out in index order to whichever worker asks, until
/// the run is cancelled.
pub(crate) struct Queue<'a> {
    next: AtomicU32,
    end: u32,
    cancel: Option<&'a AtomicBool>,
}

impl Queue<'_> {
    pub(crate) fn new(sessions: SessionRange) -> Self {
        Queue {
            next: AtomicU32::new(sessions.start),
            end: sessions.end,
            cancel: None,
        }
    }

    pub(crate) fn take(&self) -> Option<u32> {
        if self.cancelled() {
            return None;
        }
        let index = self.next.fetch_add(1, Ordering::Relaxed);
        (index < self.end).then_some(index)
    }

    /// Whether the run was cancelled; once `take` has seen it, this sees it too.
    fn cancelled(&self) -> bool {
        self.cancel.is_some_and(|c| c.load(Ordering::Relaxed))
    }
}

/// What one worker hands back.
pub(crate) struct WorkerOutput {
    pub sessions: Vec<SessionResult>,
    /// Each session's episodes, when recorded; else empty.
    pub episodes: Vec<SessionEpisodes>,
    pub curves: CurveAccumulator,
    pub lane_steps: u64,
    /// When it began its first session.
    pub started: Instant,
}
