//! Balanced plans for a sweep spread over workers (`tics sweep --plan`): a cost
//! estimate from a pilot run, units of work below a configuration, and their assignment.
//!
//! Configurations differ in cost by three orders of magnitude, so `config_index % N` leaves
//! most workers idle while one runs. The plan estimates each configuration's session-steps
//! from its first [`PILOT_SESSIONS`] sessions (the same sessions every run has, SPEC §6, so
//! the estimate is deterministic), splits a configuration whose estimate exceeds the mean
//! worker load, or a quarter of it for a configuration of [`SPLIT_STEPS`] or more
//! ([`UNIT_SHARE`]), into the fewest equal session ranges that each fall at or below that,
//! and assigns the units longest first, each to the least-loaded worker (LPT). A unit's cost
//! is its session-steps weighted by its model's CPU time per step on its domain
//! ([`STEP_NS`]): a step of maze RL+PU costs about twice one of maze FB, so balancing
//! session-steps alone left one worker of the paper sweep's eight running 30 % past the mean
//! (`sweeps/README.md`, "Running on a cluster").
//!
//! ```text
//! tics sweep FILE --plan --workers 8 --plan-out plan.json   # print and keep the plan
//! tics sweep FILE --shard 3/8 --plan plan.json              # worker 3's units
//! ```

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{Config, DomainKind};
use crate::domain::Domain;
use crate::engine::{self, EngineKind, Job, RunOptions, SessionRange};
use crate::shell::sweep::{Point, Shard, Sweep, Unit};
use crate::Error;

/// Sessions the pilot runs of each configuration: one batch of SIMD lanes, so the pilot of
/// the paper sweep takes seconds while averaging over enough sessions that one slow session
/// does not make a configuration look many times its cost.
pub const PILOT_SESSIONS: u32 = crate::lane::WIDTH as u32;

/// No unit of a configuration of [`SPLIT_STEPS`] or more is estimated above this share of a
/// worker's mean load: such a configuration that would be is split. The pilot estimates session-steps well, but a unit's cost per step can be
/// twice its model's [`STEP_NS`]: a configuration whose sessions learn slowly or never
/// converge steps slower than the same model at the defaults (maze FB at feedback-rate 0.1:
/// 1.7 times; sorting FB+PU at feedback-error 0.5: 2.1 times; `sweeps/README.md`). Assigning
/// longest first leaves a worker at most the mean plus one unit's error, so at a quarter of
/// the mean such a unit moves its worker by a quarter, where a whole configuration just
/// under the mean moved it by all of it. A session costs the same in a part as in the whole,
/// and the parts together are the same bits (SPEC §6).
const UNIT_SHARE: f64 = 0.25;

/// A configuration under the mean load is held to [`UNIT_SHARE`] of it only from this many
/// estimated session-steps on (seconds of one thread): below, a part's fixed costs (a process
/// and, on a cluster, a task of its own) are no longer small against its work, and a whole
/// configuration's error is a few seconds. Above the mean, a configuration is always split.
const SPLIT_STEPS: u64 = 100_000_000;

/// CPU nanoseconds of one session-step, one thread, by domain and model: what the plan
/// weighs a unit's session-steps by. Measured with `benches/step_costs.py` (each pair's
/// `tics run --threads 1` at the paper sweep's defaults, CPU time over session-steps, the
/// least of three runs) on [`STEP_NS_MACHINE`], with the engines of commit b8a9a7b; run it
/// again and paste its table here when the engines' speed changes. Only the ratios matter to
/// the balance; the figures themselves make the printed makespan a time on that machine. The
/// plan is deterministic: it never times anything itself.
const STEP_NS: &[(DomainKind, &str, f64)] = &[
    (DomainKind::Sorting, "RL", 30.3),
    (DomainKind::Sorting, "FB", 21.9),
    (DomainKind::Sorting, "RL+FB", 30.0),
    (DomainKind::Sorting, "RL+PU", 61.0),
    (DomainKind::Sorting, "FB+PU", 37.4),
    (DomainKind::Sorting, "RL+FB+PU", 49.4),
    (DomainKind::Sorting, "RL+RU", 75.0),
    (DomainKind::Sorting, "FB+RU", 57.2),
    (DomainKind::Sorting, "RL+FB+RU", 57.4),
    (DomainKind::Maze, "RL", 17.5),
    (DomainKind::Maze, "FB", 13.0),
    (DomainKind::Maze, "RL+FB", 19.8),
    (DomainKind::Maze, "RL+PU", 37.9),
    (DomainKind::Maze, "FB+PU", 21.0),
    (DomainKind::Maze, "RL+FB+PU", 30.6),
    (DomainKind::Maze, "RL+RU", 49.6),
    (DomainKind::Maze, "FB+RU", 28.5),
    (DomainKind::Maze, "RL+FB+RU", 36.3),
    (DomainKind::MazeSimplified, "RL", 20.4),
    (DomainKind::MazeSimplified, "FB", 13.7),
    (DomainKind::MazeSimplified, "RL+FB", 20.9),
    (DomainKind::MazeSimplified, "RL+PU", 41.3),
    (DomainKind::MazeSimplified, "FB+PU", 24.6),
    (DomainKind::MazeSimplified, "RL+FB+PU", 31.3),
    (DomainKind::MazeSimplified, "RL+RU", 48.9),
    (DomainKind::MazeSimplified, "FB+RU", 32.2),
    (DomainKind::MazeSimplified, "RL+FB+RU", 36.4),
    (DomainKind::RobotSorting, "RL", 48.8),
    (DomainKind::RobotSorting, "FB", 58.8),
    (DomainKind::RobotSorting, "RL+FB", 65.0),
    (DomainKind::RobotSorting, "RL+PU", 94.3),
    (DomainKind::RobotSorting, "FB+PU", 110.2),
    (DomainKind::RobotSorting, "RL+FB+PU", 117.9),
    (DomainKind::RobotSorting, "RL+RU", 104.8),
    (DomainKind::RobotSorting, "FB+RU", 122.1),
    (DomainKind::RobotSorting, "RL+FB+RU", 135.9),
];

/// Where [`STEP_NS`] was measured, as the plan prints it.
const STEP_NS_MACHINE: &str = "AMD EPYC, 2 CPUs";

/// The cost of one session-step of `config` in CPU nanoseconds ([`STEP_NS`]). A pair the
/// table lacks (a test keeps every pair `tics run` accepts in it) is given the costliest
/// step, so that it crowds no worker.
pub fn step_ns(config: &Config) -> f64 {
    let model = config.model.to_string();
    STEP_NS
        .iter()
        .find(|&&(d, m, _)| d == config.domain && m == model)
        .map_or_else(
            || STEP_NS.iter().map(|&(_, _, ns)| ns).fold(1.0, f64::max),
            |&(_, _, ns)| ns,
        )
}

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

/// The estimated cost of `steps` session-steps at `ns` per step, in CPU nanoseconds.
fn cost(steps: u64, ns: f64) -> u64 {
    // Saturating: far beyond any sweep's cost (585 CPU-years).
    (steps as f64 * ns).round() as u64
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
/// `--plan-out` writes and `--shard K/N --plan` reads. The fields the cost weighting added
/// default when absent, so a plan written before it still runs its shards (as it was
/// balanced, on session-steps).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub sweep: String,
    pub seed: u64,
    /// [`digest`] of the sweep's text: a plan of another or an edited sweep is refused.
    pub sweep_digest: String,
    pub workers: u32,
    pub pilot_sessions: u32,
    /// By `estimated_cost`, largest first.
    pub units: Vec<PlannedUnit>,
    /// What `estimated_cost` is: CPU nanoseconds of one thread on the machine [`STEP_NS`]
    /// was measured on.
    #[serde(default)]
    pub cost_unit: String,
    /// The largest worker load, in cost, and its ratio to the mean load: what the plan
    /// balances.
    #[serde(default)]
    pub makespan_cost: u64,
    #[serde(default)]
    pub cost_imbalance: f64,
    /// The largest worker load in session-steps and its ratio to the mean.
    pub makespan_steps: u64,
    pub imbalance: f64,
    /// The same for `config_index % workers` over whole configurations.
    #[serde(default)]
    pub modulo_makespan_cost: u64,
    #[serde(default)]
    pub modulo_cost_imbalance: f64,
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
    /// `estimated_steps` weighted by the model's cost per step ([`step_ns`]), in
    /// [`Plan::cost_unit`].
    #[serde(default)]
    pub estimated_cost: u64,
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

/// The units of one configuration costing `ns` per step: whole when its cost is at most
/// `cap`, else the fewest equal session ranges that each are.
fn units_of(estimate: &Estimate, ns: f64, cap: f64) -> Vec<SessionRange> {
    let all = SessionRange::all(estimate.sessions);
    let of = |range| cost(estimate.steps(range), ns) as f64;
    let total = of(all);
    if total <= cap || estimate.sessions <= 1 {
        return vec![all];
    }
    let mut k = ((total / cap).ceil() as u32).clamp(2, estimate.sessions);
    loop {
        let ranges = split(estimate.sessions, k);
        if k == estimate.sessions || ranges.iter().all(|&r| of(r) <= cap) {
            return ranges;
        }
        k += 1;
    }
}

/// The largest of `loads` and its ratio to their mean (1 for no work).
fn balance(loads: impl Iterator<Item = u64>) -> (u64, f64) {
    let loads: Vec<u64> = loads.collect();
    let makespan = loads.iter().copied().max().unwrap_or(0);
    let total: u64 = loads.iter().sum();
    if total == 0 {
        return (makespan, 1.0);
    }
    let mean = total as f64 / loads.len() as f64;
    (makespan, makespan as f64 / mean)
}

/// A worker's load: cost, session-steps, units.
#[derive(Clone, Copy, Debug, Default)]
struct Load {
    cost: u64,
    steps: u64,
    units: usize,
}

impl Load {
    fn add(&mut self, unit: &PlannedUnit) {
        self.cost += unit.estimated_cost;
        self.steps += unit.estimated_steps;
        self.units += 1;
    }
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
        let ns: Vec<f64> = estimates
            .iter()
            .map(|e| step_ns(&sweep.points[e.config_index as usize].config))
            .collect();
        let total: u64 = estimates
            .iter()
            .zip(&ns)
            .map(|(e, &ns)| cost(e.total(), ns))
            .sum();
        let mean = total as f64 / f64::from(workers);
        let mut units: Vec<PlannedUnit> = Vec::new();
        for (estimate, &ns) in estimates.iter().zip(&ns) {
            let point = &sweep.points[estimate.config_index as usize];
            let cap = if estimate.total() >= SPLIT_STEPS {
                UNIT_SHARE * mean
            } else {
                mean
            };
            let ranges = units_of(estimate, ns, cap);
            let whole = ranges.len() == 1;
            for range in ranges {
                let part = (!whole).then_some(range);
                let steps = estimate.steps(range);
                units.push(PlannedUnit {
                    unit: 0,
                    config_index: estimate.config_index,
                    experiment: point.experiment.clone(),
                    sessions: [range.start, range.end],
                    whole,
                    estimated_steps: steps,
                    estimated_cost: cost(steps, ns),
                    worker: None,
                    done: done(point, part),
                });
            }
        }
        units.sort_by(|a, b| {
            (b.estimated_cost, a.config_index, a.sessions[0]).cmp(&(
                a.estimated_cost,
                b.config_index,
                b.sessions[0],
            ))
        });
        let mut loads = vec![0u64; workers as usize];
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
            loads[k] += unit.estimated_cost;
            unit.worker = Some(k as u32 + 1);
        }
        let mut plan = Plan {
            sweep: sweep.name.clone(),
            seed: sweep.seed,
            sweep_digest: digest(&sweep.text),
            workers,
            pilot_sessions: PILOT_SESSIONS,
            units,
            cost_unit: format!("CPU ns of one thread on {STEP_NS_MACHINE}"),
            makespan_cost: 0,
            cost_imbalance: 1.0,
            makespan_steps: 0,
            imbalance: 1.0,
            modulo_makespan_cost: 0,
            modulo_cost_imbalance: 1.0,
            modulo_makespan_steps: 0,
            modulo_imbalance: 1.0,
        };
        let (planned, modulo) = (plan.loads(false), plan.loads(true));
        (plan.makespan_cost, plan.cost_imbalance) = balance(planned.iter().map(|l| l.cost));
        (plan.makespan_steps, plan.imbalance) = balance(planned.iter().map(|l| l.steps));
        (plan.modulo_makespan_cost, plan.modulo_cost_imbalance) =
            balance(modulo.iter().map(|l| l.cost));
        (plan.modulo_makespan_steps, plan.modulo_imbalance) =
            balance(modulo.iter().map(|l| l.steps));
        plan
    }

    /// Each worker's load, 1-based: the plan's, or `config_index % workers`'s.
    fn loads(&self, modulo: bool) -> Vec<Load> {
        let mut loads = vec![Load::default(); self.workers as usize];
        for unit in self.units.iter().filter(|u| !u.done) {
            let k = if modulo {
                (unit.config_index % self.workers) as usize
            } else {
                unit.worker.map_or(0, |w| w as usize - 1)
            };
            loads[k].add(unit);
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
            "plan of sweep `{}` (seed {}) for {} workers: {} units ({} configurations, {} parts of split ones), {} done already; session-steps estimated from a pilot of {} sessions per configuration, weighted by each model's CPU time per step on its domain as measured on {STEP_NS_MACHINE}",
            self.sweep,
            self.seed,
            self.workers,
            self.units.len(),
            configs,
            split,
            done,
            self.pilot_sessions
        );
        let seconds = |ns: u64| ns as f64 / 1e9;
        let _ = writeln!(
            out,
            "worker  plan CPU s  session-steps  units  modulo CPU s  session-steps  units"
        );
        for (k, (p, m)) in self
            .loads(false)
            .into_iter()
            .zip(self.loads(true))
            .enumerate()
        {
            let _ = writeln!(
                out,
                "{:>6}  {:>10.1}  {:>13}  {:>5}  {:>12.1}  {:>13}  {:>5}",
                k + 1,
                seconds(p.cost),
                p.steps,
                p.units,
                seconds(m.cost),
                m.steps,
                m.units
            );
        }
        let _ = writeln!(
            out,
            "predicted makespan: {:.1} CPU s of one thread on that machine with the plan (imbalance {:.3}; in session-steps {}, imbalance {:.3}), {:.1} s with config_index % {} (imbalance {:.3}); another machine scales the seconds, not the balance",
            seconds(self.makespan_cost),
            self.cost_imbalance,
            self.makespan_steps,
            self.imbalance,
            seconds(self.modulo_makespan_cost),
            self.workers,
            self.modulo_cost_imbalance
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

    /// A configuration above the cap is cut into the fewest ranges at or below it.
    #[test]
    fn a_costly_configuration_is_split_into_the_fewest_units_under_the_cap() {
        let big = estimate(0, 100, 50);
        assert_eq!(units_of(&big, 1.0, 5000.0).len(), 1);
        let ranges = units_of(&big, 1.0, 1400.0);
        assert_eq!(ranges.len(), 4, "{ranges:?}");
        assert!(ranges.iter().all(|&r| big.steps(r) as f64 <= 1400.0));
        assert!(units_of(&big, 1.0, 1700.0).len() == 3);
        // The cap is a cost: at twice the cost per step, twice the parts.
        assert_eq!(units_of(&big, 2.0, 1400.0).len(), 8);
    }

    /// Every pair of domain and model `tics run` accepts has a measured cost, and the costs
    /// differ by model: otherwise the weighting balances nothing.
    #[test]
    fn every_domain_and_model_has_a_measured_cost_per_step() {
        for domain in DomainKind::ALL {
            for model in crate::config::Model::ALL {
                let known = STEP_NS.iter().any(|&(d, m, _)| d == domain && m == model);
                let config = Config {
                    domain,
                    model: model.parse().unwrap(),
                    ..Config::default()
                };
                if config.validate().is_ok() {
                    assert!(known, "no cost per step for {domain} {model}");
                }
                let ns = step_ns(&config);
                assert!(ns.is_finite() && ns > 0.0, "{domain} {model}: {ns}");
            }
        }
        let of = |domain, model: &str| {
            step_ns(&Config {
                domain,
                model: model.parse().unwrap(),
                ..Config::default()
            })
        };
        assert!(of(DomainKind::Maze, "RL+PU") > 1.3 * of(DomainKind::Maze, "FB"));
    }

    /// The sweep of the two tests below: maze RL+PU, then maze FB twice, and the ratio of
    /// their costs per step.
    fn costly_and_two_cheap() -> (Sweep, f64, f64) {
        let sweep = Sweep::grid(
            "weighted.toml",
            "name = \"w\"\nseed = 1\n[[experiment]]\nname = \"e\"\ndomain = \"maze\"\nmodel = [\"RL+PU\", \"FB\", \"FB\"]\n",
        )
        .unwrap();
        let (costly, cheap) = (
            step_ns(&sweep.points[0].config),
            step_ns(&sweep.points[1].config),
        );
        assert!(costly / cheap > 1.3, "{costly} against {cheap}");
        (sweep, costly, cheap)
    }

    /// A configuration of a costlier model against two of a cheaper one with half its cost
    /// each, all small: the plan gives the costly one a worker and the two cheap ones the
    /// other, even though that worker then runs more session-steps.
    #[test]
    fn the_plan_balances_the_weighted_cost() {
        let (sweep, costly, cheap) = costly_and_two_cheap();
        let half = (100.0 * costly / cheap / 2.0).round() as u64;
        let estimates = [
            estimate(0, 1000, 100),
            estimate(1, 1000, half),
            estimate(2, 1000, half),
        ];
        let plan = Plan::new(&sweep, &estimates, 2, &|_, _| false);
        assert!(plan.units.iter().all(|u| u.whole));
        assert_eq!(plan.units[0].config_index, 0);
        assert_eq!(plan.units[0].estimated_cost, cost(100_000, costly));
        let worker_of = |i: u32| {
            plan.units
                .iter()
                .find(|u| u.config_index == i)
                .unwrap()
                .worker
        };
        assert_eq!(worker_of(1), worker_of(2));
        assert_ne!(worker_of(0), worker_of(1));
        assert!(plan.cost_imbalance < 1.01, "{}", plan.cost_imbalance);
        assert_eq!(plan.makespan_steps, 2 * 1000 * half);
        assert!(plan.imbalance > 1.1, "{}", plan.imbalance);
    }

    /// The same shape at [`SPLIT_STEPS`] and more per configuration: no unit is above a
    /// quarter of a worker's mean cost, a unit of the costlier model runs fewer session-steps
    /// than one of the cheaper for about the same cost, and the workers' costs are level to
    /// within one unit.
    #[test]
    fn large_configurations_are_split_to_a_quarter_of_the_mean() {
        let (sweep, costly, cheap) = costly_and_two_cheap();
        let per_session = 2 * SPLIT_STEPS / 1000;
        let half = (per_session as f64 * costly / cheap / 2.0).round() as u64;
        let estimates = [
            estimate(0, 1000, per_session),
            estimate(1, 1000, half),
            estimate(2, 1000, half),
        ];
        assert!(estimates.iter().all(|e| e.total() >= SPLIT_STEPS));
        let plan = Plan::new(&sweep, &estimates, 2, &|_, _| false);
        let total = cost(1000 * per_session, costly) + 2 * cost(1000 * half, cheap);
        let cap = UNIT_SHARE * total as f64 / 2.0;
        assert!(plan.units.iter().all(|u| u.estimated_cost as f64 <= cap));
        let parts = |i: u32| plan.units.iter().filter(move |u| u.config_index == i);
        // The costly configuration is half the work, so at least four parts; each cheap one
        // a quarter of it, so at least two.
        assert!(parts(0).count() >= 4 && parts(1).count() >= 2);
        let steps = |i: u32| parts(i).next().unwrap().estimated_steps as f64;
        assert!(
            steps(1) > 1.3 * steps(0),
            "{} against {}",
            steps(1),
            steps(0)
        );
        // Longest first leaves the two workers within one unit of each other: at most a
        // quarter of the mean apart, an imbalance of at most 1.125.
        assert!(plan.cost_imbalance <= 1.125, "{}", plan.cost_imbalance);
    }

    /// A plan written before the cost weighting (no cost fields) still reads, so a running
    /// array's shards go on with it.
    #[test]
    fn a_plan_without_costs_still_reads() {
        let old = r#"{"sweep": "w", "seed": 1, "sweep_digest": "0000000000000000",
            "workers": 1, "pilot_sessions": 16, "makespan_steps": 5, "imbalance": 1.0,
            "modulo_makespan_steps": 5, "modulo_imbalance": 1.0,
            "units": [{"unit": 0, "config_index": 0, "experiment": "e", "sessions": [0, 4],
                       "whole": true, "estimated_steps": 5, "worker": 1, "done": false}]}"#;
        let plan: Plan = serde_json::from_str(old).unwrap();
        assert_eq!(plan.units[0].worker, Some(1));
        assert_eq!(plan.units[0].estimated_cost, 0);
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
