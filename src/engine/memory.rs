//! A run's peak memory, known from its configuration before any session starts, so that a
//! run that would not fit is refused with the figure and the flag that lowers it, instead of
//! aborting mid-run.
//!
//! [`estimate`] counts what [`run_each`](super::run_each) holds at its peak (SPEC §1's
//! sessions, episodes and steps; the measures of §5):
//!
//! * **tables** — one [`Session`] per lane (16 per worker for the batch engine, 1 for the
//!   reference), each with its task, contingency and instruction tables and its teacher's
//!   subsets; measured on a session built for the configuration, not recomputed by hand;
//! * **curves** — one [`CurveAccumulator`] per worker, and the merged curves of every other
//!   configuration held: those in flight and the one being written while the next starts
//!   (a configuration's merged curves are the accumulator of the first worker done with it,
//!   which has moved on); their size is [`CurveAccumulator::footprint`], which grows with
//!   `episodes` but hardly with `max_steps`;
//! * **results** — a [`SessionResult`] per session of every configuration held, with its
//!   per-criterion vector, allowing for a growing vector's spare room and its move;
//! * **snapshots** — the tables the shell copies from each snapshotted session at its chosen
//!   episodes (SPEC §5.1), with the replayed sessions' episodes and per-episode counts, of
//!   the configuration being written (the writer replays one at a time), and the replay's
//!   own sessions, one per core;
//! * **base** — the program, its allocator and thread stacks: a fixed
//!   [`BASE_BYTES`], about what a one-session run measures (6 MB with `/usr/bin/time -v`).
//!
//! It does not count what the shell builds to write an experiment to Parquet (a few hundred
//! bytes per session and criterion, for one experiment at a time), nor experiments waiting
//! for a writer that fell behind. [`Estimate::check`] compares the total with the memory
//! the shell found available and names the flag that lowers the largest part.
//!
//! ```
//! use tics_core::{config::Config, engine::{memory, EngineKind, Job}};
//! let config = Config::default();
//! let domain = config.build_domain(None).unwrap();
//! let estimate = memory::estimate(&[Job::new(&config, &domain)], EngineKind::Batch, 2);
//! assert!(estimate.total() < 64 << 20);
//! assert!(estimate.check(1 << 20).is_err());
//! ```

use std::mem::size_of;

use super::episodes::SessionEpisodes;
use super::plan::Transition;
use super::schedule::IN_FLIGHT;
use super::snapshot::{n_signals, table_sizes, SessionSnapshot, SnapshotSpec, Tables};
use super::{EngineKind, Job, Plan, Session};
use crate::config::Config;
use crate::domain::{Domain, Outcome};
use crate::lane::WIDTH;
use crate::measure::{Convergence, CurveAccumulator, SessionResult, Tracker};
use crate::Error;

/// What every run takes besides its sessions: the program's pages, the allocator's arenas,
/// the threads' stacks. A one-session run measures about 6 MB of peak resident memory.
pub const BASE_BYTES: u64 = 8 << 20;

/// A run's peak memory in bytes, by what holds it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Estimate {
    /// The sessions' tables, one set per lane of every worker.
    pub tables: u64,
    /// The learning-curve accumulators.
    pub curves: u64,
    /// The per-session results kept until their configuration ends.
    pub results: u64,
    /// The recorded episodes' rows, kept like the results (0 when nothing records them).
    pub episodes: u64,
    /// The snapshots of the replayed sessions (0 when nothing is snapshotted).
    pub snapshots: u64,
    pub base: u64,
}

impl Estimate {
    pub fn total(&self) -> u64 {
        self.tables + self.curves + self.results + self.episodes + self.snapshots + self.base
    }

    /// Refuses a run whose estimate exceeds `available` bytes, with the figures and the flag
    /// that lowers the largest part.
    pub fn check(&self, available: u64) -> Result<(), Error> {
        if self.total() <= available {
            return Ok(());
        }
        let largest = [self.tables, self.curves, self.results, self.episodes]
            .into_iter()
            .max()
            .unwrap_or(0);
        let (name, advice) = if self.snapshots >= largest {
            (
                "snapshot-episodes",
                "snapshot fewer episodes or fewer sessions (`snapshot-episodes` and \
                 `snapshot-sessions` in a sweep file, --snapshot-episodes): each snapshot \
                 copies the session's tables",
            )
        } else if self.episodes >= self.tables.max(self.curves).max(self.results) {
            (
                "record-episodes",
                "record the episodes of fewer configurations (`record-episodes` in a sweep \
                 file, --episodes-out), or of shorter ones: each episode's row is kept until \
                 its configuration is written",
            )
        } else if self.curves >= self.tables && self.curves >= self.results {
            (
                "episodes",
                "lower --episodes (`episodes` in a sweep file), or --threads: each worker \
                 keeps a learning curve per episode",
            )
        } else if self.results >= self.tables {
            (
                "sessions",
                "lower --sessions (`sessions` in a sweep file): every session's results are \
                 kept until its configuration ends",
            )
        } else {
            (
                "threads",
                "lower --threads: each worker keeps its sessions' tables",
            )
        };
        Err(Error::param(
            name,
            format!(
                "the run needs about {} of memory but {} is available (learning curves {}, \
                 session tables {}, session results {}, recorded episodes {}, snapshots {}, \
                 program {}); {advice}",
                bytes(self.total()),
                bytes(available),
                bytes(self.curves),
                bytes(self.tables),
                bytes(self.results),
                bytes(self.episodes),
                bytes(self.snapshots),
                bytes(self.base),
            ),
        ))
    }
}

/// Bytes in the largest binary unit that keeps the figure at least 1.
fn bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = n as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{n} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

/// The peak memory of [`run_each`](super::run_each) over `jobs` with `engine` on `threads`
/// workers (0: one per core, as `run_each` counts them). Each part is the largest any
/// configuration of `jobs` needs, times how many hold it at once, so the total is an upper
/// bound for a mix of configurations.
pub fn estimate(jobs: &[Job], engine: EngineKind, threads: usize) -> Estimate {
    let workers = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    } as u64;
    let lanes = match engine {
        EngineKind::Batch => WIDTH as u64,
        EngineKind::Reference => 1,
    };
    // The configurations in flight, and one more finished one being written while the next
    // starts, when there is a next.
    let held = jobs.len().clamp(1, IN_FLIGHT + 1) as u64;
    let largest = |part: &dyn Fn(&Config, &Domain) -> u64| {
        jobs.iter()
            .map(|j| part(j.config, j.domain))
            .max()
            .unwrap_or(0)
    };
    let recorded = jobs
        .iter()
        .filter(|j| j.record_episodes)
        .map(|j| u64::from(j.sessions.len()) * episodes_bytes(j.config.episodes))
        .max()
        .unwrap_or(0);
    let snapshotted = jobs
        .iter()
        .filter_map(|j| Some((j, j.snapshot?)))
        .map(|(j, spec)| {
            let n = spec.sessions_among(j.sessions.start, j.sessions.end).len() as u64;
            n * snapshot_bytes(j.config, j.domain, spec)
        })
        .max()
        .unwrap_or(0);
    // The replay runs its sessions on every core, one session each.
    let replaying = jobs
        .iter()
        .filter(|j| j.snapshot.is_some())
        .map(|j| {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
            cores
                * (session_bytes(j.config, j.domain)
                    + CurveAccumulator::footprint(j.config.episodes, j.config.max_steps))
        })
        .max()
        .unwrap_or(0);
    Estimate {
        tables: largest(&|c, d| workers * lanes * session_bytes(c, d) + domain_bytes(d)),
        curves: (workers + held - 1)
            * largest(&|c, _| CurveAccumulator::footprint(c.episodes, c.max_steps)),
        results: held * largest(&|c, d| u64::from(c.sessions) * result_bytes(d)),
        episodes: held * recorded,
        // The writer replays and writes one configuration's snapshots at a time.
        snapshots: snapshotted + replaying,
        base: BASE_BYTES,
    }
}

/// One replayed session's snapshots ([`SessionSnapshot`]): its four tables at each chosen
/// episode, its count of Instruction-Model steps per episode, its teacher's signals and its
/// recorded episodes.
fn snapshot_bytes(config: &Config, domain: &Domain, spec: &SnapshotSpec) -> u64 {
    let per_snapshot: usize = table_sizes(config, domain)
        .iter()
        .map(|&n| allocation(n * size_of::<f32>()))
        .sum::<usize>()
        + size_of::<Tables>();
    let heap = spec.episodes.len() * per_snapshot
        + allocation(config.episodes as usize * size_of::<u32>())
        + allocation(n_signals(config, domain));
    (size_of::<SessionSnapshot>() + heap) as u64 + episodes_bytes(config.episodes)
}

/// What one lane's [`Session`] holds, measured on one built for `config`.
fn session_bytes(config: &Config, domain: &Domain) -> u64 {
    let plan = Plan::new(config, domain);
    let s = Session::new(&plan);
    let heap = s.v.capacity() * size_of::<f32>()
        + s.p.capacity() * size_of::<f32>()
        + s.counts.capacity() * size_of::<u32>()
        + s.shown.capacity()
        + s.v_signal.capacity() * size_of::<f32>()
        + s.p_signal.capacity() * size_of::<f32>()
        + s.teacher.signal_of.capacity()
        + s.teacher.instructable.capacity() * size_of::<bool>()
        + s.teacher.evaluated.capacity() * size_of::<u16>()
        + s.visits.capacity() * size_of::<u32>()
        + domain.criteria.len() * size_of::<Tracker>()
        + plan.measure.window_bytes();
    (size_of::<Session>() + heap) as u64
}

/// The domain's own tables, shared by all sessions, and the plan's copy of them: what grows
/// with a task file's states and actions (SPEC §10).
fn domain_bytes(d: &Domain) -> u64 {
    let pairs = d.n_states * d.n_actions;
    let heap = d.next.capacity() * size_of::<u32>()
        + d.reward.capacity() * size_of::<f32>()
        + d.outcome.capacity() * size_of::<Outcome>()
        + d.starts.capacity() * size_of::<u32>()
        + d.distance.capacity() * size_of::<u32>()
        + d.teacher.capacity()
        + d.optimal.capacity() * size_of::<u16>()
        + d.learner_state.capacity() * size_of::<u32>()
        + d.undesired.capacity()
        // The plan's transitions (`Plan::transitions`), preferred actions and per-start
        // allowances.
        + pairs * size_of::<Transition>()
        + d.n_states
        + d.n_states * size_of::<u32>();
    heap as u64
}

/// One session's results: its [`SessionResult`] three times over, since a growing vector
/// holds up to twice its length and, while it moves to a larger block, the old block too;
/// and the allocation of its per-criterion vector.
fn result_bytes(domain: &Domain) -> u64 {
    let convergence = domain.criteria.len() * size_of::<Option<Convergence>>();
    (3 * size_of::<SessionResult>() + allocation(convergence)) as u64
}

/// One session's recorded episodes: its rows, in five column blocks allocated once, and its
/// [`SessionEpisodes`] three times over, as [`result_bytes`] counts a result.
fn episodes_bytes(episodes: u32) -> u64 {
    let n = episodes as usize;
    let columns = [
        n * size_of::<u32>(),
        n * size_of::<Outcome>(),
        n * size_of::<f64>(),
        n * size_of::<u32>(),
        n * size_of::<u32>(),
    ];
    let heap: usize = columns.iter().map(|&c| allocation(c)).sum();
    (heap + 3 * size_of::<SessionEpisodes>()) as u64
}

/// What the allocator takes for a block of `n` bytes: glibc's malloc adds an 8-byte header
/// and rounds up to 16, at least 32.
fn allocation(n: usize) -> usize {
    (n + 8).div_ceil(16).max(2) * 16
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::DomainKind;
    use crate::engine::SessionRange;

    fn config(sessions: u32, episodes: u32, max_steps: u32) -> Config {
        Config {
            domain: DomainKind::Maze,
            model: "RL+FB+RU".parse().unwrap(),
            sessions,
            episodes,
            max_steps,
            stable_episodes: 1,
            ..Config::default()
        }
    }

    fn of(config: &Config, threads: usize) -> Estimate {
        let domain = config.build_domain(None).unwrap();
        estimate(&[Job::new(config, &domain)], EngineKind::Batch, threads)
    }

    #[test]
    fn tables_grow_with_threads_and_lanes_only() {
        let one = of(&config(1000, 1000, 1000), 1);
        let four = of(&config(1000, 1000, 1000), 4);
        let domain = config(1, 1, 1).build_domain(None).unwrap();
        let per_worker = one.tables - domain_bytes(&domain);
        assert_eq!(four.tables - domain_bytes(&domain), 4 * per_worker);
        // The maze: 43 cells × 4 actions, in `p` and `counts`, and a cell's evaluated
        // actions as 2 bytes of bits; `V`, `V_I`, `p_I` with RL and RU; 16 lanes.
        assert!(per_worker > 16 * 43 * (4 * (4 + 4) + 2), "{per_worker}");
        assert_eq!(of(&config(7, 3, 5), 1).tables, one.tables);
        let reference = estimate(
            &[Job::new(&config(1000, 1000, 1000), &domain)],
            EngineKind::Reference,
            1,
        );
        assert_eq!(reference.tables - domain_bytes(&domain), per_worker / 16);
        // Models without RL, RU or PU hold fewer tables.
        let fb = Config {
            model: "FB".parse().unwrap(),
            ..config(1000, 1000, 1000)
        };
        assert!(of(&fb, 1).tables < one.tables);
    }

    #[test]
    fn curves_grow_with_episodes_and_workers_but_not_with_max_steps_beyond_the_bound() {
        let base = of(&config(64, 1000, 1000), 2);
        // One per worker; the first done holds the merged curves.
        assert_eq!(base.curves, 2 * CurveAccumulator::footprint(1000, 1000));
        let episodes = of(&config(64, 4000, 1000), 2);
        assert!(episodes.curves > 39 * base.curves / 10, "{episodes:?}");
        assert_eq!(of(&config(64, 1000, 1000), 5).curves, 5 * base.curves / 2);
        let long = of(&config(64, 1000, 100_000), 2);
        let longest = of(&config(1, 1000, 2_000_000), 2);
        assert!(long.curves < 2 * base.curves, "{long:?}");
        assert!(longest.curves < 3 * base.curves, "{longest:?}");
        // One bin per step would have taken 100 times the base for max-steps 100 000.
        assert!(long.total() < 60 << 20, "{long:?}");
    }

    #[test]
    fn results_grow_with_sessions_and_configurations_held() {
        let small = of(&config(1000, 10, 10), 2);
        let large = of(&config(100_000, 10, 10), 2);
        assert_eq!(large.results, 100 * small.results);
        // A session result is a few dozen bytes and its criteria vector.
        assert!((50_000..500_000).contains(&small.results), "{small:?}");
        let c = config(1000, 10, 10);
        let domain = c.build_domain(None).unwrap();
        let jobs = vec![Job::new(&c, &domain); 20];
        let sweep = estimate(&jobs, EngineKind::Batch, 2);
        assert_eq!(sweep.results, (IN_FLIGHT as u64 + 1) * small.results);
        assert_eq!(
            sweep.curves,
            (2 + IN_FLIGHT as u64) * CurveAccumulator::footprint(10, 10)
        );
        assert_eq!(sweep.tables, small.tables);
    }

    #[test]
    fn a_mix_takes_the_largest_of_each_part() {
        let wide = config(50_000, 10, 10);
        let long = config(10, 5000, 10);
        let domain = wide.build_domain(None).unwrap();
        let mix = estimate(
            &[Job::new(&wide, &domain), Job::new(&long, &domain)],
            EngineKind::Batch,
            1,
        );
        let (w, l) = (of(&wide, 1), of(&long, 1));
        assert_eq!(mix.results, 2 * w.results);
        assert_eq!(mix.curves, 2 * l.curves);
        assert_eq!(mix.episodes, 0, "nothing records its episodes");
    }

    #[test]
    fn recorded_episodes_grow_with_sessions_times_episodes_and_are_named_when_they_dominate() {
        let c = config(1000, 1000, 10);
        let domain = c.build_domain(None).unwrap();
        let recording = |jobs: &[Job]| estimate(jobs, EngineKind::Batch, 2);
        let one = recording(&[Job::new(&c, &domain).recording_episodes()]);
        // At least a row's bytes per episode, and not twice that.
        let rows = 1000 * 1000 * super::super::episodes::ROW_BYTES as u64;
        assert!((rows..2 * rows).contains(&one.episodes), "{one:?}");
        let wider = config(4000, 1000, 10);
        let four = recording(&[Job::new(&wider, &domain).recording_episodes()]);
        assert!(
            four.episodes.abs_diff(4 * one.episodes) <= 4 * 3 * 64,
            "{four:?}"
        );
        // Only the jobs that record count, the largest of them once per configuration held.
        let mixed = recording(&[
            Job::new(&wider, &domain),
            Job::new(&c, &domain).recording_episodes(),
        ]);
        assert_eq!(mixed.episodes, 2 * one.episodes);
        let message = four.check(four.total() - 1).unwrap_err().to_string();
        assert!(message.contains("record-episodes"), "{message}");
        assert!(message.contains("recorded episodes"), "{message}");
    }

    #[test]
    fn snapshots_grow_with_chosen_episodes_times_sessions_and_are_named_when_they_dominate() {
        let c = config(100, 1000, 100);
        let domain = c.build_domain(None).unwrap();
        let of = |spec: Option<&SnapshotSpec>| {
            estimate(
                &[Job::new(&c, &domain).snapshotted(spec)],
                EngineKind::Batch,
                2,
            )
        };
        let one = SnapshotSpec {
            episodes: vec![1],
            sessions: 1,
        };
        let all = SnapshotSpec {
            episodes: (1..=1000).collect(),
            sessions: 64,
        };
        let (none, one, all) = (of(None), of(Some(&one)), of(Some(&all)));
        assert_eq!(none.snapshots, 0);
        // Every further snapshot copies the four tables.
        let tables = table_sizes(&c, &domain).iter().sum::<usize>() * size_of::<f32>();
        assert!(all.snapshots - one.snapshots >= (64 * 1000 - 1) * tables as u64);
        assert_eq!(all.total() - all.snapshots, none.total());
        let error = all.check(all.total() - 1).unwrap_err().to_string();
        assert!(error.contains("snapshot-episodes"), "{error}");
        // Sessions outside the snapshotted ones hold no snapshot, only the replay's sessions.
        let spec = SnapshotSpec {
            episodes: (1..=1000).collect(),
            sessions: 64,
        };
        let job = Job::new(&c, &domain)
            .sessions(SessionRange {
                start: 64,
                end: 100,
            })
            .snapshotted(Some(&spec));
        let rest = estimate(&[job], EngineKind::Batch, 2);
        assert!(rest.snapshots < one.snapshots, "{rest:?} {one:?}");
    }

    #[test]
    fn a_run_that_does_not_fit_is_refused_naming_the_flag_that_lowers_it() {
        let fits = of(&config(1000, 1000, 1000), 2);
        assert!(fits.check(fits.total()).is_ok());
        let message = fits.check(fits.total() - 1).unwrap_err().to_string();
        assert!(message.contains("--episodes"), "{message}");
        let sessions = of(&config(10_000_000, 10, 10), 2);
        let message = sessions.check(1 << 30).unwrap_err().to_string();
        assert!(message.contains("--sessions"), "{message}");
        assert!(message.contains("1.0 GiB is available"), "{message}");
        let threads = of(&config(1, 1, 1), 10_000);
        let message = threads.check(threads.total() / 2).unwrap_err().to_string();
        assert!(message.contains("--threads"), "{message}");
    }

    #[test]
    fn figures_are_written_in_binary_units() {
        assert_eq!(bytes(512), "512 B");
        assert_eq!(bytes(1536), "1.5 KiB");
        assert_eq!(bytes(3 << 30), "3.0 GiB");
        assert_eq!(allocation(1), 32);
        assert_eq!(allocation(48), 64);
    }
}
