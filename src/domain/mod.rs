//! Domains compiled to dense tables (SPEC §2).
//!
//! A [`Domain`] is a deterministic tabular MDP: `next[s·A + a]`, `reward[s·A + a]` and
//! `outcome[s·A + a]` (whether the step ends the episode, and how), a list of start states
//! drawn uniformly, and the teacher's preferred action `teacher[s]`, found by breadth-first
//! search over the tables (SPEC §2.3), with the set of optimal actions `optimal[s]` it is the
//! first of (for the `any-optimal` teacher, [`crate::teacher`]). The engines see nothing else, so a new domain is only
//! new tables: see [`sorting`], [`maze`] and [`robot`], and [`task`] for tables read from a
//! task file (SPEC §10).
//!
//! The learner may see less than the environment: `learner_state[s]` is what the learner
//! observes in environment state `s`, one of `n_learner_states` (the identity for sorting and
//! the mazes; a projection that hides the object until it is pictured for [`robot`]). The
//! environment's tables (`next`, `reward`, `outcome`, `teacher`, `optimal`, `undesired`) are
//! per environment state; the learner's (its values, preferences and counts, and the
//! teacher's instructable states and evaluated pairs) per learner state.
//!
//! ```
//! let maze = tics_core::domain::maze::standard().unwrap();
//! assert_eq!(maze.n_actions, 4);
//! assert_eq!(maze.horizon(), 24);
//! ```

pub mod maze;
pub mod robot;
pub mod sorting;
pub mod task;

use std::collections::VecDeque;

/// The most actions a domain may have: a state's actions are bits of a `u16` (its optimal
/// actions, the teacher's evaluated ones). The engines keep one lane vector per action, in
/// arrays of the domain's own width for the shipped domains (4, 8 and the robot's 9) and of
/// this one for any other.
pub const MAX_ACTIONS: usize = 16;

/// How a step, or an episode, ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Outcome {
    /// The episode goes on.
    Continue = 0,
    /// Sorting: the object was placed on its right zone.
    Success = 1,
    /// Sorting: the object was placed on the wrong zone.
    Failure = 2,
    /// Maze: the goal was reached.
    Goal = 3,
    /// The episode reached `max_steps` (never in a table; only an episode's outcome).
    Cut = 4,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Continue => "continue",
            Outcome::Success => "success",
            Outcome::Failure => "failure",
            Outcome::Goal => "goal",
            Outcome::Cut => "cut",
        }
    }

    pub fn is_terminal(self) -> bool {
        !matches!(self, Outcome::Continue)
    }
}

/// A convergence criterion (SPEC §5): an episode meets it when it ends with `outcome` in at
/// most `max_steps` steps — or, `per_start`, in at most its start's fewest steps to the
/// target ([`Domain::distance`]) plus `max_steps`, a task file's `slack` (SPEC §10).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Criterion {
    pub name: String,
    pub outcome: Outcome,
    pub max_steps: u32,
    pub per_start: bool,
}

impl Criterion {
    /// Whether an episode that ended with `outcome` after `steps` steps meets the criterion,
    /// `allowance` being its start's fewest steps (read only when `per_start`).
    pub fn is_met(&self, outcome: Outcome, steps: u32, allowance: u32) -> bool {
        let over = if self.per_start {
            steps.saturating_sub(allowance)
        } else {
            steps
        };
        outcome == self.outcome && over <= self.max_steps
    }
}

/// A domain's tables. Indices are `u32` states and `u8` actions; `s·A + a` indexes the
/// per-pair tables.
#[derive(Clone, Debug)]
pub struct Domain {
    /// `sorting`, `maze`, `maze-simplified`, the map file's name or the task file's `name`.
    pub name: String,
    pub n_states: usize,
    pub n_actions: usize,
    pub action_names: Vec<String>,
    pub next: Vec<u32>,
    pub reward: Vec<f32>,
    pub outcome: Vec<Outcome>,
    /// Start states, drawn uniformly at each episode's start.
    pub starts: Vec<u32>,
    /// The outcome the teacher steers towards (`Success` or `Goal`).
    pub target: Outcome,
    /// Fewest steps from each state to `target`; `u32::MAX` where it cannot be reached.
    pub distance: Vec<u32>,
    /// The teacher's preferred action `π_T*(s)`: the first action on a shortest path.
    pub teacher: Vec<u8>,
    /// The actions on a shortest path from each state, as bits (bit `a` for action `a`):
    /// what a teacher of policy `any-optimal` chooses from and approves of. A state from
    /// which the target cannot be reached has the preferred action's bit alone.
    pub optimal: Vec<u16>,
    pub criteria: Vec<Criterion>,
    /// What the learner observes in each environment state: `learner_state[s]` is below
    /// `n_learner_states` (the identity where the learner sees the whole state).
    pub learner_state: Vec<u32>,
    pub n_learner_states: usize,
    /// How each session presents the start states: `0`, one drawn uniformly at each
    /// episode's start (SPEC §2); `k`, each start `k` times in an order drawn per session
    /// ([`robot`]), so a session has exactly `k·|starts|` episodes.
    pub presentations: u32,
    /// Per environment state, whether it is one of the study's undesired states (only
    /// [`robot`] has them; empty for the other domains).
    pub undesired: Vec<bool>,
    /// A task file's identity (SPEC §10): its name and the digest of its values,
    /// `NAME@HEX`, which a configuration records in place of the file's path; `None` for the
    /// built-in domains and maps.
    pub identity: Option<String>,
    /// What makes these tables these tables (a maze's canonical grid text, the domain's
    /// version, a task file's digest or `stream-source`); it enters every session's random
    /// stream.
    source: String,
}

impl Domain {
    /// Builds a domain from its transition tables and computes the teacher's policy.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_tables(
        name: String,
        action_names: &[&str],
        next: Vec<u32>,
        reward: Vec<f32>,
        outcome: Vec<Outcome>,
        starts: Vec<u32>,
        target: Outcome,
        criteria: impl FnOnce(u32) -> Vec<Criterion>,
        source: String,
    ) -> Domain {
        let n_actions = action_names.len();
        assert!(
            (2..=MAX_ACTIONS).contains(&n_actions),
            "a domain has 2 to {MAX_ACTIONS} actions"
        );
        let n_states = next.len() / n_actions;
        debug_assert_eq!(next.len(), n_states * n_actions);
        let (distance, teacher, optimal) =
            teacher_policy(n_states, n_actions, &next, &outcome, target, |_| true);
        let horizon = starts
            .iter()
            .map(|&s| distance[s as usize])
            .filter(|&d| d != u32::MAX)
            .max()
            .unwrap_or(0);
        Domain {
            name,
            n_states,
            n_actions,
            action_names: action_names.iter().map(|a| a.to_string()).collect(),
            next,
            reward,
            outcome,
            starts,
            target,
            distance,
            teacher,
            optimal,
            criteria: criteria(horizon),
            learner_state: (0..n_states as u32).collect(),
            n_learner_states: n_states,
            presentations: 0,
            undesired: Vec::new(),
            identity: None,
            source,
        }
    }

    /// Recomputes the teacher's policy (`distance`, `teacher`, `optimal`) by the same
    /// breadth-first search over the pairs `allowed` admits only: a teacher with a rule of
    /// its own, such as the robot's "take the picture first" ([`robot`]).
    pub(crate) fn restrict_teacher(&mut self, allowed: impl Fn(usize) -> bool) {
        let (distance, teacher, optimal) = teacher_policy(
            self.n_states,
            self.n_actions,
            &self.next,
            &self.outcome,
            self.target,
            &allowed,
        );
        self.distance = distance;
        self.teacher = teacher;
        self.optimal = optimal;
    }

    /// The largest distance to the target over the start states.
    pub fn horizon(&self) -> u32 {
        self.starts
            .iter()
            .map(|&s| self.distance[s as usize])
            .filter(|&d| d != u32::MAX)
            .max()
            .unwrap_or(0)
    }

    /// The actions that start a shortest path to the target from `state`, by the tables
    /// alone (a teacher's rule, [`Domain::restrict_teacher`], is not applied).
    pub fn optimal_actions(&self, state: u32) -> Vec<u8> {
        let s = state as usize;
        let cost = |a: usize| {
            step_cost(
                &self.distance,
                &self.next,
                &self.outcome,
                self.target,
                s * self.n_actions + a,
            )
        };
        let best = (0..self.n_actions).map(cost).min().unwrap_or(u32::MAX);
        if best == u32::MAX {
            return Vec::new();
        }
        (0..self.n_actions)
            .filter(|&a| cost(a) == best)
            .map(|a| a as u8)
            .collect()
    }

    /// A short text that identifies the tables, for random streams and provenance.
    pub fn fingerprint(&self) -> &str {
        &self.source
    }

    /// A maze's grid as canonical text — rows joined by `\n`, no line-end whitespace, no final
    /// newline — so that a dataset can record the map itself; `None` for other domains.
    pub fn map_text(&self) -> Option<&str> {
        self.source.strip_prefix(maze::FINGERPRINT_PREFIX)
    }
}

/// The fewest steps from each state to `target`, the teacher's preferred action and the
/// optimal actions as bits (SPEC §2.3), over the state-action pairs `allowed` admits.
fn teacher_policy(
    n_states: usize,
    n_actions: usize,
    next: &[u32],
    outcome: &[Outcome],
    target: Outcome,
    allowed: impl Fn(usize) -> bool,
) -> (Vec<u32>, Vec<u8>, Vec<u16>) {
    let distance = distances(n_states, n_actions, next, outcome, target, &allowed);
    let cost = |sa: usize| {
        if allowed(sa) {
            step_cost(&distance, next, outcome, target, sa)
        } else {
            u32::MAX
        }
    };
    let teacher: Vec<u8> = (0..n_states)
        .map(|s| {
            let best = (0..n_actions)
                .map(|a| cost(s * n_actions + a))
                .min()
                .unwrap_or(u32::MAX);
            (0..n_actions)
                .position(|a| cost(s * n_actions + a) == best)
                .unwrap_or(0) as u8
        })
        .collect();
    let optimal = (0..n_states)
        .map(|s| {
            let costs: Vec<u32> = (0..n_actions).map(|a| cost(s * n_actions + a)).collect();
            let best = costs.iter().copied().min().unwrap_or(u32::MAX);
            if best == u32::MAX {
                return 1 << teacher[s];
            }
            costs
                .iter()
                .enumerate()
                .filter(|&(_, &c)| c == best)
                .fold(0u16, |bits, (a, _)| bits | 1 << a)
        })
        .collect();
    (distance, teacher, optimal)
}

/// Steps to the target when taking the pair `sa` and then following a shortest path.
fn step_cost(
    distance: &[u32],
    next: &[u32],
    outcome: &[Outcome],
    target: Outcome,
    sa: usize,
) -> u32 {
    match outcome[sa] {
        o if o == target => 1,
        Outcome::Continue => distance[next[sa] as usize].saturating_add(1),
        _ => u32::MAX,
    }
}

/// Breadth-first search backwards from the pairs that reach `target`, over the `allowed`
/// pairs.
fn distances(
    n_states: usize,
    n_actions: usize,
    next: &[u32],
    outcome: &[Outcome],
    target: Outcome,
    allowed: impl Fn(usize) -> bool,
) -> Vec<u32> {
    let mut predecessors = vec![Vec::new(); n_states];
    let mut distance = vec![u32::MAX; n_states];
    let mut queue = VecDeque::new();
    #[allow(clippy::needless_range_loop)] // `s` indexes three tables
    for s in 0..n_states {
        for a in 0..n_actions {
            let sa = s * n_actions + a;
            if !allowed(sa) {
                continue;
            }
            match outcome[sa] {
                o if o == target && distance[s] == u32::MAX => {
                    distance[s] = 1;
                    queue.push_back(s);
                }
                Outcome::Continue if next[sa] as usize != s => {
                    predecessors[next[sa] as usize].push(s);
                }
                _ => {}
            }
        }
    }
    while let Some(s) = queue.pop_front() {
        for &p in &predecessors[s] {
            if distance[p] == u32::MAX {
                distance[p] = distance[s] + 1;
                queue.push_back(p);
            }
        }
    }
    distance
}
