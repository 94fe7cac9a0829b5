//! A sweep file's text to its grid: the top-level keys (`name`, `seed`, `[defaults]`,
//! `[[experiment]]`), each block's keys read in the order written, the grid's size refused
//! when too large before any point is made, and the points expanded in the order that makes
//! a configuration's index depend on the file's text alone (SPEC §6), the last key fastest.
//! Every error names the file and the line of the key or value it is about. Each point's
//! configuration is built and checked by the child module `point`.

use std::borrow::Cow;
use std::collections::{HashMap, HashSet};
use std::path::Path;

use toml::de::{DeTable, DeValue};
use toml::Spanned;

use self::point::DomainCheck;
use super::{Sweep, RECORD_EPISODES, SNAPSHOT_EPISODES, SNAPSHOT_SESSIONS};
use crate::config::{parameter, Parameter, PARAMETERS, TASK};
use crate::engine::snapshot::DEFAULT_SNAPSHOT_SESSIONS;
use crate::Error;

mod point;

/// The longest sweep or experiment name, in characters: a name becomes a directory name
/// (`experiment=NAME`, `results/NAME`, `DIR.old-<time>`), and file systems take 255 bytes.
pub const MAX_NAME_LEN: usize = 200;

/// The most configurations a sweep may expand to. Each one is a point held in memory and a
/// unit of the survey, plan and report; a million is far beyond any study, and keeps a sweep's
/// own bookkeeping within a few hundred megabytes and seconds.
pub const MAX_POINTS: u64 = 1_000_000;

/// Whether `name` can be a directory name everywhere: `[A-Za-z0-9_.-]+`, at most
/// [`MAX_NAME_LEN`] characters, and not `.` or `..`, which would point elsewhere.
pub fn is_valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= MAX_NAME_LEN
        && name != "."
        && name != ".."
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-'))
}

/// Parses and validates a sweep's `text`. `source` names it in errors; relative `map`
/// paths are joined to `base`.
pub fn parse(source: &str, text: &str, base: &Path) -> Result<Sweep, Error> {
    parse_with(source, text, base, true)
}

/// [`parse`], building (so checking) each point's domain only when `load_maps`.
pub(super) fn parse_with(
    source: &str,
    text: &str,
    base: &Path,
    load_maps: bool,
) -> Result<Sweep, Error> {
    let p = Parser {
        source,
        text,
        load_maps,
    };
    let root = DeTable::parse(text).map_err(|e| {
        p.error(
            e.span().map(|s| s.start),
            format!("{}; fix the TOML syntax", e.message().trim_end()),
        )
    })?;
    let config_keys = config_keys();

    let mut name = None;
    let mut seed = None;
    let mut defaults: Vec<Axis> = Vec::new();
    let mut default_record = None;
    let mut default_snapshot = Snapshot::default();
    let mut blocks = Vec::new();
    for (key, value) in by_position(root.get_ref()) {
        let at = Some(key.span().start);
        match key.get_ref().as_ref() {
            "name" => match value.get_ref() {
                DeValue::String(s) if is_valid_name(s) => name = Some(s.to_string()),
                DeValue::String(s) => {
                    return Err(p.error(at, format!(
                        "sweep name `{s}` cannot be a directory name; use letters, digits, `_`, `.` and `-` only, at most {MAX_NAME_LEN} of them"
                    )))
                }
                _ => return Err(p.error(at, "`name` must be a string, e.g. `name = \"paper\"`")),
            },
            "seed" => {
                let parsed = match value.get_ref() {
                    DeValue::Integer(i) => u64::from_str_radix(i.as_str(), i.radix()).ok(),
                    _ => None,
                };
                seed = Some(parsed.ok_or_else(|| {
                    p.error(at, "`seed` must be an integer from 0 to 2^64 − 1, e.g. `seed = 1`")
                })?);
            }
            "defaults" => match value.get_ref() {
                DeValue::Table(table) => {
                    let block = p.axes(table, "[defaults]", &config_keys)?;
                    defaults = block.axes;
                    default_record = block.record_episodes;
                    default_snapshot = block.snapshot;
                }
                _ => return Err(p.error(at, "`defaults` must be a table: write `[defaults]` on its own line, then its keys")),
            },
            "experiment" => match value.get_ref() {
                DeValue::Array(array) => blocks.extend(array.iter()),
                _ => return Err(p.error(at, "`experiment` must be a list of tables: start each one with `[[experiment]]` (two brackets)")),
            },
            other => {
                let hint = if [RECORD_EPISODES, SNAPSHOT_EPISODES, SNAPSHOT_SESSIONS].contains(&other) {
                    format!("`{other}` is an experiment's key: put it under `[defaults]` or in an `[[experiment]]`")
                } else if config_keys.iter().any(|k| k == other) {
                    format!("`{other}` is a configuration key: put it under `[defaults]` or in an `[[experiment]]`")
                } else {
                    "a sweep file has `name`, `seed`, `[defaults]` and `[[experiment]]` blocks".to_string()
                };
                return Err(p.error(at, format!("unknown key `{other}`; {hint}")));
            }
        }
    }
    let name = name.ok_or_else(|| {
        p.error(None, "the sweep has no `name`; add e.g. `name = \"paper\"` at the top (it names the results directory)")
    })?;
    let seed = seed.ok_or_else(|| {
        p.error(
            None,
            "the sweep has no `seed`; add e.g. `seed = 1` at the top (every session's random stream derives from it)",
        )
    })?;
    if blocks.is_empty() {
        return Err(p.error(
            None,
            "the sweep has no experiments; add an `[[experiment]]` block with a `name`",
        ));
    }

    // First every experiment's axes, so that the grid's size is known, and refused when too
    // large, before a single point is made.
    let mut parsed = Vec::new();
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut total: u64 = 0;
    for block in blocks {
        let start = block.span().start;
        let DeValue::Table(table) = block.get_ref() else {
            return Err(p.error(
                Some(start),
                "an experiment must be a table: start it with `[[experiment]]`",
            ));
        };
        let Block {
            name: exp_name,
            axes: own,
            record_episodes,
            snapshot,
        } = p.axes(table, "an [[experiment]]", &config_keys)?;
        let record_episodes = record_episodes.or(default_record).unwrap_or(false);
        let snapshot = Snapshot {
            episodes: snapshot
                .episodes
                .or_else(|| default_snapshot.episodes.clone()),
            sessions: snapshot.sessions.or(default_snapshot.sessions),
        };
        if let (None, Some((_, at))) = (&snapshot.episodes, snapshot.sessions) {
            return Err(p.error(
                Some(at),
                format!("`{SNAPSHOT_SESSIONS}` says how many sessions to snapshot, but no `{SNAPSHOT_EPISODES}` says at which episodes; add e.g. `{SNAPSHOT_EPISODES} = [1, 10, 100]`, or remove it"),
            ));
        }
        let Some((exp_name, name_at)) = exp_name else {
            return Err(p.error(
                Some(start),
                "this experiment has no `name`; add e.g. `name = \"full-ideal\"` (it names its directory)",
            ));
        };
        if let Some(&first) = seen.get(&exp_name) {
            return Err(p.error(
                Some(name_at),
                format!(
                    "experiment name `{exp_name}` is already used on line {}; give each experiment its own name",
                    p.line(first)
                ),
            ));
        }
        seen.insert(exp_name.clone(), name_at);
        let keys: HashSet<&str> = own.iter().map(|a| a.parameter.name).collect();
        let size = defaults
            .iter()
            .filter(|a| !keys.contains(a.parameter.name))
            .chain(own.iter())
            .try_fold(1u64, |n, a| n.checked_mul(a.values.len() as u64));
        total = size.and_then(|n| total.checked_add(n)).unwrap_or(u64::MAX);
        parsed.push((exp_name, name_at, own, record_episodes, snapshot));
    }
    if total > MAX_POINTS {
        let count = if total == u64::MAX {
            "more than 2^64".to_string()
        } else {
            total.to_string()
        };
        return Err(p.error(
            None,
            format!("the sweep expands to {count} configurations, more than the {MAX_POINTS} a sweep may have; split it into several sweeps, or list fewer values"),
        ));
    }
    let mut experiments = Vec::new();
    let mut points = Vec::with_capacity(total as usize);
    let mut domains = DomainCheck::default();
    for (exp_name, name_at, own, record_episodes, snapshot) in &parsed {
        let keys: HashSet<&str> = own.iter().map(|a| a.parameter.name).collect();
        let axes: Vec<&Axis> = defaults
            .iter()
            .filter(|a| !keys.contains(a.parameter.name))
            .chain(own.iter())
            .collect();
        let ctx = ExperimentContext {
            name: exp_name,
            at: *name_at,
            base,
            seed,
            record_episodes: *record_episodes,
            snapshot,
        };
        for choice in Odometer::new(axes.iter().map(|a| a.values.len()).collect()) {
            // MAX_POINTS is far below 2^32.
            let config_index = points.len() as u32;
            let point = p.point(&ctx, &axes, &choice, config_index, &mut domains)?;
            points.push(point);
        }
        experiments.push(exp_name.clone());
    }
    Ok(Sweep {
        name,
        seed,
        text: text.to_string(),
        source: source.to_string(),
        experiments,
        points,
    })
}

/// The keys a configuration accepts: the parameters' names, in table order, and [`TASK`].
fn config_keys() -> Vec<String> {
    let mut keys: Vec<String> = PARAMETERS.iter().map(|p| p.name.to_string()).collect();
    keys.push(TASK.to_string());
    keys
}

/// A TOML integer as a count: `None` for another value, or one below 0 or beyond `u32`.
fn whole_number(value: &DeValue) -> Option<u32> {
    match value {
        DeValue::Integer(i) => u32::from_str_radix(i.as_str(), i.radix()).ok(),
        _ => None,
    }
}

/// A table's entries in the order they are written (the table itself is sorted by key).
fn by_position<'a, 'i>(
    table: &'a DeTable<'i>,
) -> Vec<(&'a Spanned<Cow<'i, str>>, &'a Spanned<DeValue<'i>>)> {
    let mut entries: Vec<_> = table.iter().collect();
    entries.sort_by_key(|(k, _)| k.span().start);
    entries
}

/// One key of an experiment: its parameter and its values (one, or a list's elements), each
/// with its place.
struct Axis<'i> {
    parameter: &'static Parameter,
    /// The key as written: the parameter's name, or [`TASK`] for `map`.
    key: &'static str,
    values: Vec<Spanned<DeValue<'i>>>,
    list: bool,
}

struct ExperimentContext<'a> {
    name: &'a str,
    at: usize,
    base: &'a Path,
    seed: u64,
    record_episodes: bool,
    snapshot: &'a Snapshot,
}

/// A block's [`SNAPSHOT_EPISODES`] and [`SNAPSHOT_SESSIONS`], each with the place of its
/// key, when given.
#[derive(Clone, Debug, Default)]
struct Snapshot {
    episodes: Option<(Vec<u32>, usize)>,
    sessions: Option<(u32, usize)>,
}

/// An experiment's or the defaults' keys: the experiment's `name` with its place, the
/// configuration keys as axes, and [`RECORD_EPISODES`] when given.
struct Block<'i> {
    name: Option<(String, usize)>,
    axes: Vec<Axis<'i>>,
    record_episodes: Option<bool>,
    snapshot: Snapshot,
}

struct Parser<'a> {
    source: &'a str,
    text: &'a str,
    load_maps: bool,
}

impl Parser<'_> {
    fn line(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        self.text.as_bytes()[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }

    fn error(&self, offset: Option<usize>, message: impl Into<String>) -> Error {
        Error::Sweep {
            file: self.source.to_string(),
            line: offset.map(|o| self.line(o)),
            message: message.into(),
        }
    }

    /// A block's keys.
    fn axes<'i>(
        &self,
        table: &DeTable<'i>,
        what: &str,
        config_keys: &[String],
    ) -> Result<Block<'i>, Error> {
        let mut name = None;
        let mut record_episodes = None;
        let mut snapshot = Snapshot::default();
        let mut axes = Vec::new();
        for (key, value) in by_position(table) {
            let at = Some(key.span().start);
            let k = key.get_ref().as_ref();
            if k == "name" && what != "[defaults]" {
                match value.get_ref() {
                    DeValue::String(s) if is_valid_name(s) => {
                        name = Some((s.to_string(), key.span().start));
                    }
                    _ => {
                        return Err(self.error(
                            at,
                            format!("an experiment's `name` must be a string of at most {MAX_NAME_LEN} letters, digits, `_`, `.` and `-` (it names a directory)"),
                        ))
                    }
                }
                continue;
            }
            if k == RECORD_EPISODES {
                let DeValue::Boolean(on) = value.get_ref() else {
                    return Err(self.error(
                        at,
                        format!("`{RECORD_EPISODES}` in {what} takes `true` or `false`, one value (it says what to write, so it is not swept), e.g. `{RECORD_EPISODES} = true`"),
                    ));
                };
                record_episodes = Some(*on);
                continue;
            }
            if k == SNAPSHOT_EPISODES {
                let numbers = match value.get_ref() {
                    DeValue::Array(array) => array
                        .iter()
                        .map(|v| whole_number(v.get_ref()))
                        .collect::<Option<Vec<u32>>>(),
                    _ => None,
                };
                let Some(numbers) = numbers else {
                    return Err(self.error(
                        at,
                        format!("`{SNAPSHOT_EPISODES}` in {what} takes a list of episode numbers counted from 1, one list (it says what to write, so it is not swept), e.g. `{SNAPSHOT_EPISODES} = [1, 10, 100]`"),
                    ));
                };
                snapshot.episodes = Some((numbers, key.span().start));
                continue;
            }
            if k == SNAPSHOT_SESSIONS {
                let count = whole_number(value.get_ref());
                let Some(count) = count else {
                    return Err(self.error(
                        at,
                        format!("`{SNAPSHOT_SESSIONS}` in {what} takes one whole number, the sessions to snapshot, e.g. `{SNAPSHOT_SESSIONS} = {DEFAULT_SNAPSHOT_SESSIONS}`"),
                    ));
                };
                snapshot.sessions = Some((count, key.span().start));
                continue;
            }
            if k == "seed" {
                return Err(self.error(
                    at,
                    format!("`seed` cannot be set in {what}: the seed is the sweep's, set once at the top of the file (write another sweep file for another seed)"),
                ));
            }
            let (found, key) = if k == TASK {
                (parameter("map"), TASK)
            } else {
                (parameter(k), parameter(k).map_or("", |p| p.name))
            };
            let Some(parameter) = found else {
                let dashed = k.replace('_', "-");
                let hint = if config_keys.contains(&dashed)
                    || [RECORD_EPISODES, SNAPSHOT_EPISODES, SNAPSHOT_SESSIONS]
                        .contains(&dashed.as_str())
                {
                    format!("did you mean `{dashed}`? keys are written with `-` as in `tics run`")
                } else if k == "name" {
                    "`[defaults]` cannot set an experiment's name".to_string()
                } else {
                    format!(
                        "the keys are `name`, `{RECORD_EPISODES}`, `{SNAPSHOT_EPISODES}`, `{SNAPSHOT_SESSIONS}`, {}",
                        quoted(config_keys)
                    )
                };
                return Err(self.error(at, format!("unknown key `{k}` in {what}; {hint}")));
            };
            let (values, list) = match value.get_ref() {
                DeValue::Array(array) => {
                    if array.is_empty() {
                        return Err(self.error(
                            at,
                            format!("`{k}` is an empty list, so {what} expands to no configuration; give at least one value"),
                        ));
                    }
                    (array.iter().cloned().collect(), true)
                }
                _ => (vec![value.clone()], false),
            };
            axes.push(Axis {
                parameter,
                key,
                values,
                list,
            });
        }
        Ok(Block {
            name,
            axes,
            record_episodes,
            snapshot,
        })
    }
}

fn quoted(keys: &[String]) -> String {
    keys.iter()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// All index tuples below `sizes`, the last index fastest.
struct Odometer {
    sizes: Vec<usize>,
    next: Option<Vec<usize>>,
}

impl Odometer {
    fn new(sizes: Vec<usize>) -> Self {
        let next = (!sizes.contains(&0)).then(|| vec![0; sizes.len()]);
        Odometer { sizes, next }
    }
}

impl Iterator for Odometer {
    type Item = Vec<usize>;

    fn next(&mut self) -> Option<Vec<usize>> {
        let current = self.next.take()?;
        let mut following = current.clone();
        for i in (0..following.len()).rev() {
            following[i] += 1;
            if following[i] < self.sizes[i] {
                self.next = Some(following);
                break;
            }
            following[i] = 0;
        }
        Some(current)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometer_runs_the_last_index_fastest() {
        let all: Vec<_> = Odometer::new(vec![2, 3]).collect();
        assert_eq!(all.len(), 6);
        assert_eq!(all[0], vec![0, 0]);
        assert_eq!(all[1], vec![0, 1]);
        assert_eq!(all[3], vec![1, 0]);
        assert_eq!(Odometer::new(vec![]).count(), 1);
    }
}
