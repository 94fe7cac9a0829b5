//! Task files (SPEC §10): a deterministic tabular task written as TOML, read, checked and
//! compiled to a [`Domain`]; and any domain written back in the same format
//! ([`write`], what `tics task export` prints).
//!
//! A file holds the tables of SPEC §2 as they are — `next`, `reward` and `outcome`, one row
//! per state and one entry per action — and what makes them a task: the start states and how
//! they are presented, the convergence criteria, and optionally what the learner sees, the
//! teacher's policy and the undesired states. [`parse`] refuses every malformed file before
//! anything runs, naming the line (the TOML reader's errors) or the state and action (the
//! checks of the tables' values); [`FORMAT`] is the version a file declares.
//!
//! **Identity.** A task is its parsed values, not its bytes: comments, spacing, key order and
//! the spelling of numbers make no difference. [`Domain::identity`] is its name and a digest
//! of those values (FNV-1a over a canonical encoding), which a configuration records in place
//! of the file's path, so a file moved or copied is the same task and two files that differ
//! are never taken for each other. What enters each session's random stream
//! ([`Domain::fingerprint`]) is `task/v1` and that digest, unless the file sets
//! `stream-source`: [`write`] sets it to a built-in domain's own, so that an exported task
//! replays the built-in's sessions bit for bit.
//!
//! ```
//! // SPEC §10's corridor: three cells, whose east door is the way out.
//! let text = r#"
//! tics-task = 1
//! name = "corridor"
//! actions = ["Left", "Right"]
//! states = 3
//! state-names = ["west", "middle", "east"]
//! starts = [0, 1]
//! criteria = [{ name = "optimal", slack = 0 }, { name = "within-6", horizon = 6 }]
//! next = [[0, 1], [0, 2], [1, 2]]
//! reward = [[-0.1, -0.1], [-0.1, -0.1], [-0.1, 1.0]]
//! outcome = ["cc", "cc", "cs"]
//! "#;
//! let corridor = tics_core::domain::task::parse("corridor.toml", text).unwrap();
//! assert_eq!((corridor.n_states, corridor.n_actions), (3, 2));
//! assert_eq!(corridor.teacher, [1, 1, 1]);
//! assert_eq!(corridor.distance, [3, 2, 1]);
//! assert!(corridor.identity.unwrap().starts_with("corridor@"));
//! ```

mod write;

use serde::Deserialize;

use super::{distances, Criterion, Domain, Outcome, MAX_ACTIONS};
use crate::Error;

pub use write::write;

/// The format's version, the value of `tics-task`.
pub const FORMAT: u32 = 1;

/// What a task's random stream starts with when the file sets no `stream-source`.
const STREAM_PREFIX: &str = "task/v1\n";

/// A task file as written: the keys of SPEC §10, in kebab-case.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct TaskFile {
    tics_task: u32,
    name: String,
    actions: Vec<String>,
    states: u32,
    state_names: Option<Vec<String>>,
    starts: Vec<u32>,
    presentations: Option<u32>,
    criteria: Vec<CriterionFile>,
    learner_states: Option<u32>,
    learner_state: Option<Vec<u32>>,
    teacher: Option<Vec<Vec<u32>>>,
    undesired: Option<Vec<u32>>,
    stream_source: Option<String>,
    next: Vec<Vec<u32>>,
    reward: Vec<Vec<f64>>,
    outcome: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct CriterionFile {
    name: String,
    horizon: Option<u32>,
    slack: Option<u32>,
}

/// Refusals of one file, named by its source.
struct Checker<'a> {
    source_name: &'a str,
    state_names: Option<&'a [String]>,
}

impl Checker<'_> {
    fn error(&self, message: impl Into<String>) -> Error {
        Error::Task {
            source_name: self.source_name.to_string(),
            message: message.into(),
        }
    }

    /// `state 17` or `state 17 ("s17")`.
    fn state(&self, s: usize) -> String {
        match self.state_names.and_then(|names| names.get(s)) {
            Some(name) => format!("state {s} ({name:?})"),
            None => format!("state {s}"),
        }
    }

    /// Refuses a list of `what` whose length is not `want`.
    fn length(&self, key: &str, len: usize, want: usize, what: &str) -> Result<(), Error> {
        if len == want {
            return Ok(());
        }
        Err(self.error(format!(
            "`{key}` has {len} entries but the task has {want} {what}; give one per {}",
            what.trim_end_matches('s')
        )))
    }

    /// Refuses a state index at or beyond `states`.
    fn state_index(&self, key: &str, at: &str, s: u32, states: u32) -> Result<(), Error> {
        if s < states {
            return Ok(());
        }
        Err(self.error(format!(
            "`{key}`{at}: {s} is not a state; states are numbered 0 to {}",
            states - 1
        )))
    }

    /// Refuses duplicates in a list of indices (a start or an undesired state given twice).
    fn distinct(&self, key: &str, items: &[u32], len: usize) -> Result<(), Error> {
        let mut seen = vec![false; len];
        for &i in items {
            if std::mem::replace(&mut seen[i as usize], true) {
                return Err(self.error(format!("`{key}` lists {i} twice; list each once")));
            }
        }
        Ok(())
    }
}

/// Reads, checks and compiles a task file; `source_name` (usually its path) names it in
/// errors.
pub fn parse(source_name: &str, text: &str) -> Result<Domain, Error> {
    let file: TaskFile = toml::from_str(text).map_err(|e| Error::Task {
        source_name: source_name.to_string(),
        message: reader_message(&e),
    })?;
    let check = Checker {
        source_name,
        state_names: file.state_names.as_deref(),
    };
    if file.tics_task != FORMAT {
        return Err(check.error(format!(
            "`tics-task = {}` is a format this tics does not read; it reads `tics-task = {FORMAT}`",
            file.tics_task
        )));
    }
    if file.name.trim().is_empty() {
        return Err(check.error("`name` is empty; name the task, e.g. `name = \"taxi\"`"));
    }
    let n_actions = file.actions.len();
    if !(2..=MAX_ACTIONS).contains(&n_actions) {
        return Err(check.error(format!(
            "the task has {n_actions} actions; this tics takes 2 to {MAX_ACTIONS}"
        )));
    }
    for (a, name) in file.actions.iter().enumerate() {
        if name.is_empty() || file.actions[..a].contains(name) {
            return Err(check.error(format!(
                "action {a} is named {name:?}, empty or like an earlier one; give each action its own name"
            )));
        }
    }
    if file.states == 0 || file.states == u32::MAX {
        return Err(check.error(format!(
            "`states = {}`; a task has 1 to {} states",
            file.states,
            u32::MAX - 1
        )));
    }
    let states = file.states;
    let n_states = states as usize;
    if let Some(names) = &file.state_names {
        check.length("state-names", names.len(), n_states, "states")?;
    }
    let outcome = tables(&check, &file, n_actions)?;
    let target = if outcome.contains(&Outcome::Goal) {
        Outcome::Goal
    } else {
        Outcome::Success
    };
    if !outcome.contains(&target) {
        return Err(check.error(
            "no state-action pair ends in success: mark the pairs that succeed with `s` in `outcome`",
        ));
    }

    if file.starts.is_empty() {
        return Err(check.error("`starts` is empty; list the states episodes start in"));
    }
    for (i, &s) in file.starts.iter().enumerate() {
        check.state_index("starts", &format!(" entry {i}"), s, states)?;
    }
    check.distinct("starts", &file.starts, n_states)?;
    if file.presentations == Some(0) {
        return Err(check.error(
            "`presentations = 0` presents nothing; omit it to draw a start uniformly at each episode",
        ));
    }
    let criteria = criteria(&check, &file.criteria, target)?;
    let learner_state = projection(&check, &file)?;
    let undesired = match &file.undesired {
        None => Vec::new(),
        Some(list) => {
            for (i, &s) in list.iter().enumerate() {
                check.state_index("undesired", &format!(" entry {i}"), s, states)?;
            }
            check.distinct("undesired", list, n_states)?;
            let mut flags = vec![false; n_states];
            list.iter().for_each(|&s| flags[s as usize] = true);
            flags
        }
    };
    let teacher = match &file.teacher {
        None => None,
        Some(rows) => Some(teacher_rows(&check, rows, n_states, n_actions)?),
    };
    if file.stream_source.as_deref() == Some("") {
        return Err(check.error(
            "`stream-source` is empty; remove it, and the task's digest seeds its sessions",
        ));
    }

    let digest = digest(&file, &outcome);
    let source = match &file.stream_source {
        Some(text) => text.clone(),
        None => format!("{STREAM_PREFIX}{digest:016x}"),
    };
    let action_names: Vec<&str> = file.actions.iter().map(String::as_str).collect();
    let next: Vec<u32> = file.next.iter().flatten().copied().collect();
    let reward: Vec<f32> = file.reward.iter().flatten().map(|&r| r as f32).collect();
    let mut domain = Domain::from_tables(
        file.name.clone(),
        &action_names,
        next,
        reward,
        outcome,
        file.starts.clone(),
        target,
        |_| criteria,
        source,
    );
    if let Some((preferred, optimal)) = teacher {
        // The teacher's own policy: its steps are the fewest along the actions it approves.
        let allowed = |sa: usize| optimal[sa / n_actions] >> (sa % n_actions) & 1 == 1;
        domain.distance = distances(
            n_states,
            n_actions,
            &domain.next,
            &domain.outcome,
            target,
            allowed,
        );
        domain.teacher = preferred;
        domain.optimal = optimal;
    }
    if let Some(&s) = domain
        .starts
        .iter()
        .find(|&&s| domain.distance[s as usize] == u32::MAX)
    {
        let along = if file.teacher.is_some() {
            " along the actions `teacher` lists"
        } else {
            ""
        };
        return Err(check.error(format!(
            "start {} cannot reach success{along}: no sequence of steps from it ends in an `{}` outcome; remove it from `starts` or open a way",
            check.state(s as usize),
            if target == Outcome::Goal { 'g' } else { 's' }
        )));
    }
    if let Some((learner_state, n)) = learner_state {
        domain.learner_state = learner_state;
        domain.n_learner_states = n;
    }
    domain.presentations = file.presentations.unwrap_or(0);
    domain.undesired = undesired;
    domain.identity = Some(format!("{}@{digest:016x}", file.name));
    Ok(domain)
}

/// The TOML reader's message, which names the line and column and shows them.
fn reader_message(e: &toml::de::Error) -> String {
    let text = e.to_string();
    format!("{}; fix the file (SPEC §10)", text.trim_end())
}

/// Checks `next`, `reward` and `outcome`, and reads the outcomes.
fn tables(check: &Checker, file: &TaskFile, n_actions: usize) -> Result<Vec<Outcome>, Error> {
    let n_states = file.states as usize;
    check.length("next", file.next.len(), n_states, "states")?;
    check.length("reward", file.reward.len(), n_states, "states")?;
    check.length("outcome", file.outcome.len(), n_states, "states")?;
    let row_length = |key: &str, s: usize, len: usize| {
        if len == n_actions {
            return Ok(());
        }
        Err(check.error(format!(
            "`{key}` of {} has {len} entries but the task has {n_actions} actions; give one per action",
            check.state(s)
        )))
    };
    let mut outcome = Vec::with_capacity(n_states * n_actions);
    let mut letters = [false; 2];
    for s in 0..n_states {
        row_length("next", s, file.next[s].len())?;
        row_length("reward", s, file.reward[s].len())?;
        row_length("outcome", s, file.outcome[s].chars().count())?;
        for (a, &to) in file.next[s].iter().enumerate() {
            if to >= file.states {
                return Err(check.error(format!(
                    "`next` of {}, action {a} ({}): {to} is not a state; states are numbered 0 to {}",
                    check.state(s),
                    file.actions[a],
                    file.states - 1
                )));
            }
        }
        // The engine keeps rewards in single precision.
        if let Some(a) = file.reward[s].iter().position(|&r| !(r as f32).is_finite()) {
            return Err(check.error(format!(
                "`reward` of {}, action {a} ({}) is {}; rewards are finite numbers of single precision (below 3.4e38)",
                check.state(s),
                file.actions[a],
                file.reward[s][a]
            )));
        }
        for (a, letter) in file.outcome[s].chars().enumerate() {
            outcome.push(match letter {
                'c' => Outcome::Continue,
                's' => Outcome::Success,
                'f' => Outcome::Failure,
                'g' => Outcome::Goal,
                other => {
                    return Err(check.error(format!(
                        "`outcome` of {}, action {a} ({}): {other:?} is no outcome; write `c` (continue), `s` (success) or `f` (failure)",
                        check.state(s),
                        file.actions[a]
                    )))
                }
            });
            match letter {
                's' => letters[0] = true,
                'g' => letters[1] = true,
                _ => {}
            }
            if letters == [true, true] {
                return Err(check.error(format!(
                    "`outcome` of {} mixes `s` and `g`; `g` is success under the mazes' name, so write one of them throughout",
                    check.state(s)
                )));
            }
        }
    }
    Ok(outcome)
}

/// The criteria, each with a fixed threshold (`horizon`) or one per start (`slack`).
fn criteria(
    check: &Checker,
    given: &[CriterionFile],
    target: Outcome,
) -> Result<Vec<Criterion>, Error> {
    if given.is_empty() {
        return Err(check.error(
            "`criteria` is empty; add one, e.g. `criteria = [{ name = \"optimal\", slack = 0 }]`",
        ));
    }
    let mut out: Vec<Criterion> = Vec::with_capacity(given.len());
    for (i, c) in given.iter().enumerate() {
        let valid = !c.name.is_empty()
            && c.name
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '_' | '-' | '.'));
        if !valid || out.iter().any(|o| o.name == c.name) {
            return Err(check.error(format!(
                "criterion {i} is named {:?}: give each criterion its own name of letters, digits, `_`, `-` and `.`",
                c.name
            )));
        }
        let (max_steps, per_start) = match (c.horizon, c.slack) {
            (Some(0), None) => {
                return Err(check.error(format!(
                    "criterion `{}` has `horizon = 0`, which no episode meets; give at least 1",
                    c.name
                )))
            }
            (Some(h), None) => (h, false),
            (None, Some(k)) => (k, true),
            _ => {
                return Err(check.error(format!(
                    "criterion `{}` needs exactly one of `horizon = H` (success in at most H steps) and `slack = K` (success in at most the start's fewest steps plus K)",
                    c.name
                )))
            }
        };
        out.push(Criterion {
            name: c.name.clone(),
            outcome: target,
            max_steps,
            per_start,
        });
    }
    Ok(out)
}

/// The learner's view (`learner-state`, with `learner-states` of them), when given.
fn projection(check: &Checker, file: &TaskFile) -> Result<Option<(Vec<u32>, usize)>, Error> {
    match (&file.learner_state, file.learner_states) {
        (None, None) => Ok(None),
        (Some(view), Some(n)) => {
            check.length("learner-state", view.len(), file.states as usize, "states")?;
            if n == 0 {
                return Err(check.error("`learner-states = 0`; the learner sees at least one state"));
            }
            if let Some(s) = view.iter().position(|&o| o >= n) {
                return Err(check.error(format!(
                    "`learner-state` of {}: {} is not a learner state; they are numbered 0 to {}",
                    check.state(s),
                    view[s],
                    n - 1
                )));
            }
            Ok(Some((view.clone(), n as usize)))
        }
        _ => Err(check.error(
            "`learner-state` and `learner-states` go together: the learner state each state shows, and how many there are",
        )),
    }
}

/// The teacher's table: per state its preferred action and the bits of the actions it
/// approves.
fn teacher_rows(
    check: &Checker,
    rows: &[Vec<u32>],
    n_states: usize,
    n_actions: usize,
) -> Result<(Vec<u8>, Vec<u16>), Error> {
    check.length("teacher", rows.len(), n_states, "states")?;
    let mut preferred = Vec::with_capacity(n_states);
    let mut optimal = Vec::with_capacity(n_states);
    for (s, row) in rows.iter().enumerate() {
        let mut bits = 0u16;
        for &a in row {
            if a as usize >= n_actions || bits >> a & 1 == 1 {
                return Err(check.error(format!(
                    "`teacher` of {}: {a} is not an action or is listed twice; actions are numbered 0 to {}, each listed once",
                    check.state(s),
                    n_actions - 1
                )));
            }
            bits |= 1 << a;
        }
        let Some(&first) = row.first() else {
            return Err(check.error(format!(
                "`teacher` of {} is empty; list the teacher's preferred action first",
                check.state(s)
            )));
        };
        preferred.push(first as u8);
        optimal.push(bits);
    }
    Ok((preferred, optimal))
}

/// FNV-1a over the task's values in a fixed order, each list after its length: what makes two
/// files the same task.
fn digest(file: &TaskFile, outcome: &[Outcome]) -> u64 {
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    h.text(&file.name);
    h.u32(file.actions.len() as u32);
    file.actions.iter().for_each(|a| h.text(a));
    h.u32(file.states);
    h.list(file.state_names.as_ref(), |h, names| {
        names.iter().for_each(|n| h.text(n))
    });
    h.u32(file.starts.len() as u32);
    file.starts.iter().for_each(|&s| h.u32(s));
    h.u32(file.presentations.unwrap_or(0));
    h.u32(file.criteria.len() as u32);
    for c in &file.criteria {
        h.text(&c.name);
        h.list(c.horizon.as_ref(), |h, &v| h.u32(v));
        h.list(c.slack.as_ref(), |h, &v| h.u32(v));
    }
    h.u32(file.learner_states.unwrap_or(0));
    h.list(file.learner_state.as_ref(), |h, v| {
        v.iter().for_each(|&o| h.u32(o))
    });
    h.list(file.teacher.as_ref(), |h, rows| {
        for row in rows {
            h.u32(row.len() as u32);
            row.iter().for_each(|&a| h.u32(a));
        }
    });
    h.list(file.undesired.as_ref(), |h, v| {
        v.iter().for_each(|&s| h.u32(s))
    });
    h.list(file.stream_source.as_ref(), |h, t| h.text(t));
    file.next.iter().flatten().for_each(|&s| h.u32(s));
    // The reward as the engine keeps it: `1` and `1.0` are one value.
    file.reward
        .iter()
        .flatten()
        .for_each(|&r| h.u32((r as f32).to_bits()));
    h.bytes(&outcome.iter().map(|&o| o as u8).collect::<Vec<u8>>());
    h.0
}

struct Fnv(u64);

impl Fnv {
    fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }

    fn text(&mut self, t: &str) {
        self.u32(t.len() as u32);
        self.bytes(t.as_bytes());
    }

    /// An optional part: absent and present hash apart.
    fn list<T>(&mut self, part: Option<&T>, each: impl FnOnce(&mut Self, &T)) {
        match part {
            None => self.u32(0),
            Some(v) => {
                self.u32(1);
                each(self, v);
            }
        }
    }
}
