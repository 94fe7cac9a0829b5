//! Balanced plans for a sweep spread over workers (`tics sweep --plan`): a cost
//! estimate from a pilot run, units of work below a configuration, and their assignment.
//!
//! Configurations differ in cost by three orders of magnitude, so `config_index % N` leaves
//! most workers idle while one runs. The plan estimates each configuration's session-steps
//! from its first [`PILOT_SESSIONS`] sessions (the same sessions every run has, SPEC §6, so
//! the estimate is deterministic), splits a configuration whose estimate exceeds the mean
//! worker load into the fewest equal session ranges that each fall at or below it, and
//! assigns the units longest first, each to the least-loaded worker (LPT). Costs are
//! counted in session-steps, not seconds: a step costs about the same in every domain (see
//! `README.md`, "Running on a cluster").
//!
//! ```text
//! tics sweep FILE --plan --workers 8 --plan-out plan.json   # print and keep the plan
//! tics sweep FILE --shard 3/8 --plan plan.json              # worker 3's units
//! ```

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::domain::Domain;
use crate::engine::{self, EngineKind, Job, RunOptions, SessionRange};
use crate::shell::sweep::{Point, Shard, Sweep, Unit};
use crate::Error;

/// Sessions the pilot runs of each configuration: one batch of SIMD lanes, so the pilot of
/// the paper sweep takes seconds while averaging over enough sessions that one slow session
/// does not make a configuration look many times its cost.
pub const PILOT_SESSIONS: u32 = crate::lane::WIDTH as u32;

/// A configuration's estimated cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Estimate {
    pub config_index: u32,
    /// The pilot's sessions (fewer than [`PILOT_SESSIONS`] when the configuration has
    /// fewer) and their session-steps.
    pub pilot_sessions: u32,
    pub pilot_steps: u64,
    /// The configuration's sessions.
    pub sessions: u32,
}

impl Estimate {
    /// The estimated session-steps of `range` of the configuration's sessions.
    pub fn steps(&self, range: SessionRange) -> u64 {
        let per = u128::from(self.pilot_steps) * u128::from(range.len());
        u64::try_from(per.div_ceil(u128::from(self.pilot_sessions.max(1)))).unwrap_or(u64::MAX)
    }

    pub fn total(&self) -> u64 {
        self.steps(SessionRange::all(self.sessions))
    }
}

/// Runs the first [`PILOT_SESSIONS`] sessions of every configuration of `sweep` on
/// `threads` threads (0: every core) and gives each configuration's estimate, in grid order.
pub fn pilot<'d>(
    sweep: &Sweep,
    domain_of: &dyn Fn(&Point) -> &'d Domain,
    threads: usize,
) -> Result<Vec<Estimate>, Error> {
    let configs: Vec<_> = sweep.points.iter().map(|p| p.config.normalized()).collect();
    let jobs: Vec<Job> = sweep
        .points
        .iter()
        .zip(&configs)
        .map(|(point, config)| {
            let n = config.sessions.min(PILOT_SESSIONS);
            Job::new(config, domain_of(point)).sessions(SessionRange { start: 0, end: n })
        })
        .collect();
    let options = RunOptions {
        threads,
        ..RunOptions::new(EngineKind::Batch)
    };
    let mut estimates = Vec::with_capacity(jobs.len());
    engine::run_each(&jobs, &options, |n, experiment| {
        estimates.push(Estimate {
            config_index: sweep.points[n].config_index,
            pilot_sessions: jobs[n].sessions.len(),
            pilot_steps: experiment.session_steps,
            sessions: configs[n].sessions,
        });
        Ok::<(), Error>(())
    })?;
    Ok(estimates)
}

/// A plan: the units of a sweep, their estimates and their workers. Its JSON is what
/// `--plan-out` writes and `--shard K/N --plan` reads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub sweep: String,
    pub seed: u64,
    /// [`digest`] of the sweep's text: a plan of another or an edited sweep is refused.
    pub sweep_digest: String,
    pub workers: u32,
    pub pilot_sessions: u32,
    /// By `estimated_steps`, largest first.
    pub units: Vec<PlannedUnit>,
    /// The largest worker load.
    pub makespan_steps: u64,
    /// The largest worker load over the mean one.
    pub imbalance: f64,
    /// The same for `config_index % workers` over whole configurations.
    pub modulo_makespan_steps: u64,
    pub modulo_imbalance: f64,
}

/// One unit of a plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannedUnit {
    /// Its position in the plan.
    pub unit: usize,
    pub config_index: u32,
    pub experiment: String,
    /// Sessions `[A, B)`.
    pub sessions: [u32; 2],
    /// Every session of the configuration, published as whole files.
    pub whole: bool,
    pub estimated_steps: u64,
    /// 1-based; `None` for a unit that is done.
    pub worker: Option<u32>,
    /// Complete and valid in the results directory when the plan was made.
    pub done: bool,
}

impl PlannedUnit {
    pub fn unit(&self) -> Unit {
        Unit {
            config_index: self.config_index,
            part: (!self.whole).then_some(SessionRange {
                start: self.sessions[0],
                end: self.sessions[1],
            }),
        }
    }
}

/// The 64-bit FNV-1a hash of `text`, as 16 hex digits: what ties a plan to its sweep's text
/// (a check against mistakes, not against forgery).
pub fn digest(text: &str) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in text.as_bytes() {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{hash:016x}")
}

/// Splits `sessions` into `k` ranges whose lengths differ by at most one, the longer first.
fn split(sessions: u32, k: u32) -> Vec<SessionRange> {
    let (base, extra) = (sessions / k, sessions % k);
    let mut start = 0;
    (0..k)
        .map(|i| {
            let end = start + base + u32::from(i < extra);
            let range = SessionRange { start, end };
            start = end;
            range
        })
        .collect()
}

/// The units of one configuration: whole when its estimate is at most `mean`, else the
/// fewest equal session ranges that each are.
fn units_of(estimate: &Estimate, mean: f64) -> Vec<SessionRange> {
    let all = SessionRange::all(estimate.sessions);
    let total = estimate.total() as f64;
    if total <= mean || estimate.sessions <= 1 {
        return vec![all];
    }
    let mut k = ((total / mean).ceil() as u32).clamp(2, estimate.sessions);
    loop {
        let ranges = split(estimate.sessions, k);
        if k == estimate.sessions || ranges.iter().all(|&r| estimate.steps(r) as f64 <= mean) {
            return ranges;
        }
        k += 1;
    }
}

/// The largest of `loads` and its ratio to their mean (1 for no work).
fn balance(loads: &[u64]) -> (u64, f64) {
    let makespan = loads.iter().copied().max().unwrap_or(0);
    let total: u64 = loads.iter().sum();
    if total == 0 {
        return (makespan, 1.0);
    }
    let mean = total as f64 / loads.len() as f64;
    (makespan, makespan as f64 / mean)
}

impl Plan {
    /// The plan of `sweep` over `workers` from `estimates` (grid order); units for which
    /// `done` holds are marked done and not assigned. Deterministic: ties go to the lower
    /// configuration, the earlier sessions and the lower worker.
    pub fn new(
        sweep: &Sweep,
        estimates: &[Estimate],
        workers: u32,
        done: &dyn Fn(&Point, Option<SessionRange>) -> bool,
    ) -> Plan {
        let workers = workers.max(1);
        let total: u64 = estimates.iter().map(Estimate::total).sum();
        let mean = total as f64 / f64::from(workers);
        let mut units: Vec<PlannedUnit> = Vec::new();
        for estimate in estimates {
            let point = &sweep.points[estimate.config_index as usize];
            let ranges = units_of(estimate, mean);
            let whole = ranges.len() == 1;
            for range in ranges {
                let part = (!whole).then_some(range);
                units.push(PlannedUnit {
                    unit: 0,
                    config_index: estimate.config_index,
                    experiment: point.experiment.clone(),
                    sessions: [range.start, range.end],
                    whole,
                    estimated_steps: estimate.steps(range),
                    worker: None,
                    done: done(point, part),
                });
            }
        }
        units.sort_by(|a, b| {
            (b.estimated_steps, a.config_index, a.sessions[0]).cmp(&(
                a.estimated_steps,
                b.config_index,
                b.sessions[0],
            ))
        });
        let mut loads = vec![0u64; workers as usize];
        let mut modulo = vec![0u64; workers as usize];
        for (n, unit) in units.iter_mut().enumerate() {
            unit.unit = n;
            if unit.done {
                continue;
            }
            let (k, _) = loads
                .iter()
                .enumerate()
                .min_by_key(|&(k, &load)| (load, k))
                .expect("at least one worker");
            loads[k] += unit.estimated_steps;
            unit.worker = Some(k as u32 + 1);
            modulo[(unit.config_index % workers) as usize] += unit.estimated_steps;
        }
        let (makespan_steps, imbalance) = balance(&loads);
        let (modulo_makespan_steps, modulo_imbalance) = balance(&modulo);
        Plan {
            sweep: sweep.name.clone(),
            seed: sweep.seed,
            sweep_digest: digest(&sweep.text),
            workers,
            pilot_sessions: PILOT_SESSIONS,
            units,
            makespan_steps,
            imbalance,
            modulo_makespan_steps,
            modulo_imbalance,
        }
    }

    /// Each worker's load and units, 1-based.
    fn loads(&self, modulo: bool) -> Vec<(u64, usize)> {
        let mut loads = vec![(0u64, 0usize); self.workers as usize];
        for unit in self.units.iter().filter(|u| !u.done) {
            let k = if modulo {
                (unit.config_index % self.workers) as usize
            } else {
                unit.worker.map_or(0, |w| w as usize - 1)
            };
            loads[k].0 += unit.estimated_steps;
            loads[k].1 += 1;
        }
        loads
    }

    /// The plan as `tics sweep --plan` prints it.
    pub fn describe(&self) -> String {
        let mut out = String::new();
        let split = self.units.iter().filter(|u| !u.whole).count();
        let configs = {
            let mut c: Vec<u32> = self.units.iter().map(|u| u.config_index).collect();
            c.sort_unstable();
            c.dedup();
            c.len()
        };
        let done = self.units.iter().filter(|u| u.done).count();
        let _ = writeln!(
            out,
            "plan of sweep `{}` (seed {}) for {} workers: {} units ({} configurations, {} parts of split ones), {} done already; estimates in session-steps from a pilot of {} sessions per configuration",
            self.sweep,
            self.seed,
            self.workers,
            self.units.len(),
            configs,
            split,
            done,
            self.pilot_sessions
        );
        let _ = writeln!(out, "worker  plan steps  units  modulo steps  units");
        for (k, ((load, n), (mload, mn))) in self
            .loads(false)
            .into_iter()
            .zip(self.loads(true))
            .enumerate()
        {
            let _ = writeln!(
                out,
                "{:>6}  {load:>10}  {n:>5}  {mload:>12}  {mn:>5}",
                k + 1
            );
        }
        let _ = writeln!(
            out,
            "predicted makespan: {} session-steps with the plan (imbalance {:.3}), {} with config_index % {} (imbalance {:.3})",
            self.makespan_steps,
            self.imbalance,
            self.modulo_makespan_steps,
            self.workers,
            self.modulo_imbalance
        );
        out
    }

    /// Writes the plan's JSON to `path` as every output file is written
    /// ([`crate::shell::store::write_output`]): atomically, and only over a regular file.
    pub fn save(&self, path: &Path) -> Result<(), Error> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| Error::dataset(path, format!("cannot write the plan: {e}")))?;
        crate::shell::store::write_output(path, (text + "\n").as_bytes(), "--plan-out")
    }

    /// Reads a plan written by [`Plan::save`].
    pub fn load(path: &Path) -> Result<Plan, Error> {
        let text = super::input::read_text(path, "plan file")?;
        serde_json::from_str(&text).map_err(|e| {
            Error::dataset(
                path,
                format!("is not a plan of `tics sweep --plan-out` ({e}); make a new plan with --plan-out"),
            )
        })
    }

    /// The units this plan gives worker `shard.index`, after checking that the plan is
    /// `sweep`'s (by its text's digest) and was made for `shard.count` workers.
    pub fn worker_units(
        &self,
        sweep: &Sweep,
        shard: Shard,
        path: &Path,
    ) -> Result<Vec<Unit>, Error> {
        let refuse =
            |why: String| Error::dataset(path, format!("{why}; make a new plan with --plan-out"));
        if self.sweep != sweep.name
            || self.seed != sweep.seed
            || self.sweep_digest != digest(&sweep.text)
        {
            return Err(refuse(format!(
                "is a plan of sweep `{}` (seed {}, digest {}), not of {} as written now (digest {})",
                self.sweep,
                self.seed,
                self.sweep_digest,
                sweep.source,
                digest(&sweep.text)
            )));
        }
        if self.workers != shard.count {
            return Err(refuse(format!(
                "was made for {} workers, not for the {} of --shard {shard}",
                self.workers, shard.count
            )));
        }
        Ok(self
            .units
            .iter()
            .filter(|u| !u.done && u.worker == Some(shard.index))
            .map(PlannedUnit::unit)
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate(config_index: u32, sessions: u32, per_session: u64) -> Estimate {
        Estimate {
            config_index,
            pilot_sessions: 4,
            pilot_steps: 4 * per_session,
            sessions,
        }
    }

    #[test]
    fn ranges_split_evenly_and_cover_the_sessions() {
        let ranges = split(10, 3);
        assert_eq!(
            ranges.iter().map(|r| (r.start, r.end)).collect::<Vec<_>>(),
            vec![(0, 4), (4, 7), (7, 10)]
        );
    }

    /// A configuration above the mean is cut into the fewest ranges at or below it.
    #[test]
    fn a_costly_configuration_is_split_into_the_fewest_units_under_the_mean() {
        let big = estimate(0, 100, 50);
        assert_eq!(units_of(&big, 5000.0).len(), 1);
        let ranges = units_of(&big, 1400.0);
        assert_eq!(ranges.len(), 4, "{ranges:?}");
        assert!(ranges.iter().all(|&r| big.steps(r) as f64 <= 1400.0));
        assert!(units_of(&big, 1700.0).len() == 3);
    }

    #[test]
    fn digests_are_fnv1a_and_tell_texts_apart() {
        // The published 64-bit FNV-1a test vectors.
        assert_eq!(digest(""), "cbf29ce484222325");
        assert_eq!(digest("a"), "af63dc4c8601ec8c");
        assert_eq!(digest("foobar"), "85944171f73967e8");
        assert_ne!(digest("seed = 1"), digest("seed = 2"));
        assert_eq!(digest("").len(), 16);
    }
}
