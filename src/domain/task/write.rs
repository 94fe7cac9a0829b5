//! Any domain written as a task file (SPEC §10): what `tics task export` prints, and what
//! [`super::parse`] reads back to the same tables.

use std::fmt::Write as _;

use super::FORMAT;
use crate::domain::{teacher_policy, Domain, Outcome};

/// Writes `domain` as a task file named `name`, whose `stream-source` is the domain's own
/// (so it replays the domain's sessions, SPEC §10). The optional tables are written where the
/// domain differs from what a file without them means: the learner's view where it is not
/// the state itself, the teacher's table where it is not §2.3's breadth-first search.
pub fn write(domain: &Domain, name: &str) -> String {
    let d = domain;
    let n = d.n_actions;
    let quoted = |t: &str| toml::Value::String(t.to_string()).to_string();
    let list = |items: &mut dyn Iterator<Item = String>| items.collect::<Vec<_>>().join(", ");
    let mut out = String::new();
    // Writing to a String cannot fail.
    let _ = writeln!(out, "# A tics task file (SPEC §10).");
    let _ = writeln!(out, "tics-task = {FORMAT}");
    let _ = writeln!(out, "name = {}", quoted(name));
    let _ = writeln!(
        out,
        "actions = [{}]",
        list(&mut d.action_names.iter().map(|a| quoted(a)))
    );
    let _ = writeln!(out, "states = {}", d.n_states);
    let _ = writeln!(
        out,
        "starts = [{}]",
        list(&mut d.starts.iter().map(u32::to_string))
    );
    if d.presentations > 0 {
        let _ = writeln!(out, "presentations = {}", d.presentations);
    }
    let criteria = d.criteria.iter().map(|c| {
        let key = if c.per_start { "slack" } else { "horizon" };
        format!("{{ name = {}, {key} = {} }}", quoted(&c.name), c.max_steps)
    });
    let _ = writeln!(out, "criteria = [{}]", list(&mut criteria.into_iter()));
    let identity = d.n_learner_states == d.n_states
        && d.learner_state
            .iter()
            .enumerate()
            .all(|(s, &o)| o as usize == s);
    if !identity {
        let _ = writeln!(out, "learner-states = {}", d.n_learner_states);
        let _ = writeln!(
            out,
            "learner-state = [{}]",
            list(&mut d.learner_state.iter().map(u32::to_string))
        );
    }
    if d.undesired.iter().any(|&u| u) {
        let states = (0..d.n_states).filter(|&s| d.undesired[s]);
        let _ = writeln!(
            out,
            "undesired = [{}]",
            list(&mut states.map(|s| s.to_string()))
        );
    }
    let _ = writeln!(out, "stream-source = {}", quoted(d.fingerprint()));
    let searched = teacher_policy(d.n_states, n, &d.next, &d.outcome, d.target, |_| true);
    if (&searched.0, &searched.1, &searched.2) != (&d.distance, &d.teacher, &d.optimal) {
        let _ = writeln!(
            out,
            "# The teacher's preferred action first, then the others it approves."
        );
        let _ = writeln!(out, "teacher = [");
        for s in 0..d.n_states {
            let first = d.teacher[s];
            let others = (0..n as u8).filter(|&a| a != first && d.optimal[s] >> a & 1 == 1);
            let row = std::iter::once(first).chain(others);
            let _ = writeln!(out, "  [{}],", list(&mut row.map(|a| a.to_string())));
        }
        let _ = writeln!(out, "]");
    }
    let rows = |key: &str, out: &mut String, row: &dyn Fn(usize) -> String| {
        let _ = writeln!(out, "{key} = [");
        for s in 0..d.n_states {
            let _ = writeln!(out, "  {},", row(s));
        }
        let _ = writeln!(out, "]");
    };
    let pairs = |s: usize| s * n..(s + 1) * n;
    rows("next", &mut out, &|s| {
        format!(
            "[{}]",
            list(&mut d.next[pairs(s)].iter().map(u32::to_string))
        )
    });
    rows("reward", &mut out, &|s| {
        format!(
            "[{}]",
            list(&mut d.reward[pairs(s)].iter().map(|r| format!("{r:?}")))
        )
    });
    rows("outcome", &mut out, &|s| {
        let letters: String = d.outcome[pairs(s)]
            .iter()
            .map(|o| match o {
                Outcome::Success => 's',
                Outcome::Failure => 'f',
                Outcome::Goal => 'g',
                Outcome::Continue | Outcome::Cut => 'c',
            })
            .collect();
        format!("\"{letters}\"")
    });
    out
}
