//! One configuration of a sweep's grid, built and checked: each axis's value read as its
//! parameter's type and set, the seed the sweep's, [`Config::validate`], the domain's map or
//! task file (SPEC §10) loaded and checked once per (domain, map), the snapshot keys (SPEC
//! §5.1) checked against the configuration, and the map recorded as the dataset keeps it:
//! relative to the sweep file's directory, or a task's identity. An error points at the value
//! it is about, else at the experiment's name.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use toml::de::DeValue;

use super::{whole_number, Axis, ExperimentContext, Parser};
use crate::config::{Config, DomainKey, Parameter, Value, ValueKind, TASK};
use crate::domain::Domain;
use crate::engine::snapshot::{SnapshotSpec, DEFAULT_SNAPSHOT_SESSIONS};
use crate::shell::sweep::{key_of, Point, SNAPSHOT_SESSIONS};
use crate::Error;

/// A TOML value as parameter `p`'s [`Value`]: a float or an integer for a float, an integer in
/// range for a count, a string for a text. The error says what the key takes.
fn value_of(p: &Parameter, value: &DeValue) -> Result<Value, String> {
    let read = match (p.kind, value) {
        (ValueKind::Float, DeValue::Float(f)) => f.as_str().parse().ok().map(Value::Float),
        // An integer is a float too: `instruction-rate = [1, 0.5]`.
        (ValueKind::Float, DeValue::Integer(i)) => i64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(|i| Value::Float(i as f64)),
        (ValueKind::Int, value) => whole_number(value).map(Value::Int),
        (ValueKind::Seed, DeValue::Integer(i)) => u64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(Value::Seed),
        (ValueKind::Text, DeValue::String(s)) => Some(Value::Text(s.to_string())),
        _ => None,
    };
    read.ok_or_else(|| {
        let example = p
            .default_value()
            .map(|v| match v {
                Value::Text(text) => format!("`{} = \"{text}\"`", p.name),
                number => format!("`{} = {number}`", p.name),
            })
            .map_or_else(String::new, |e| format!(", e.g. {e}"));
        let kind = match p.kind {
            ValueKind::Text => "a string".to_string(),
            _ => p.takes(),
        };
        format!("`{}` takes {kind}{example}", p.name)
    })
}

/// Domains already built, by (domain, map), so a map or task file is read and checked once.
#[derive(Default)]
pub(super) struct DomainCheck(HashMap<DomainKey, Domain>);

impl Parser<'_> {
    /// Builds and checks the configuration at `choice` (one value index per axis).
    pub(super) fn point(
        &self,
        ctx: &ExperimentContext,
        axes: &[&Axis],
        choice: &[usize],
        config_index: u32,
        domains: &mut DomainCheck,
    ) -> Result<Point, Error> {
        let experiment = ctx.name;
        let mut config = Config::default();
        for (axis, &i) in axes.iter().zip(choice) {
            let value = &axis.values[i];
            // An error points at the offending value.
            let bad = |message: String| {
                self.error(
                    Some(value.span().start),
                    format!("experiment `{experiment}`: {message}"),
                )
            };
            let p = axis.parameter;
            let read = value_of(p, value.get_ref()).map_err(bad)?;
            p.set(&mut config, read).map_err(|e| bad(e.to_string()))?;
        }
        config.seed = ctx.seed;
        // The domain's file is `map` with a maze and `task` with a task file: the other key
        // would read the file as what it is not.
        for (axis, &i) in axes.iter().zip(choice) {
            if axis.parameter.name == "map" && axis.key != key_of(axis.parameter, config.domain) {
                let message = if axis.key == TASK {
                    format!(
                        "`task` names a task file, which goes with `domain = \"task\"`, not `{}`; a maze's map is `map`",
                        config.domain
                    )
                } else {
                    "domain `task` takes its file as `task = \"FILE\"`, not `map`".to_string()
                };
                return Err(self.error(
                    Some(axis.values[i].span().start),
                    format!("experiment `{experiment}`: {message}"),
                ));
            }
        }
        let mut recorded_map = config
            .map
            .as_ref()
            .map(|typed| recorded_map(ctx.base, typed));
        if let Some(map) = &config.map {
            if map.is_relative() {
                config.map = Some(ctx.base.join(map));
            }
        }
        // A point's value error points at the value it names, else at the experiment.
        let value_at = |key: &str| {
            axes.iter()
                .zip(choice)
                .find(|(a, _)| a.parameter.name == key)
                .map_or(ctx.at, |(a, &i)| a.values[i].span().start)
        };
        let at_value = |e: Error| {
            let at = match &e {
                Error::Param { name, .. } => value_at(name),
                _ => ctx.at,
            };
            self.error(Some(at), format!("experiment `{experiment}`: {e}"))
        };
        config.validate().map_err(at_value)?;
        if self.load_maps {
            let at_file = |e: Error| {
                let key = match &e {
                    Error::Param { name, .. } => name.as_str(),
                    _ if config.map.is_some() => "map",
                    _ => "domain",
                };
                self.error(
                    Some(value_at(key)),
                    format!("experiment `{experiment}`: {e}"),
                )
            };
            let key = config.domain_key();
            if !domains.0.contains_key(&key) {
                let domain = crate::shell::maps::load_domain(&config).map_err(at_file)?;
                domains.0.insert(key.clone(), domain);
            }
            let domain = &domains.0[&key];
            config.check_task(domain).map_err(at_value)?;
            if let Some(identity) = &domain.identity {
                recorded_map = Some(identity.clone());
            }
        }
        let snapshot = match &ctx.snapshot.episodes {
            None => None,
            Some((episodes, at)) => {
                let spec = SnapshotSpec {
                    episodes: episodes.clone(),
                    sessions: ctx
                        .snapshot
                        .sessions
                        .map_or(DEFAULT_SNAPSHOT_SESSIONS.min(config.sessions), |(n, _)| n),
                };
                spec.check(&config).map_err(|e| {
                    let at = match (&e, ctx.snapshot.sessions) {
                        (Error::Param { name, .. }, Some((_, at))) if name == SNAPSHOT_SESSIONS => {
                            at
                        }
                        _ => *at,
                    };
                    self.error(Some(at), format!("experiment `{experiment}`: {e}"))
                })?;
                Some(spec)
            }
        };
        let swept = axes
            .iter()
            .filter(|a| a.list)
            .map(|a| {
                let value = a
                    .parameter
                    .get(&config)
                    .map_or_else(String::new, |v| v.to_string());
                (a.parameter.name.to_string(), value)
            })
            .collect();
        Ok(Point {
            config_index,
            experiment: experiment.to_string(),
            config,
            swept,
            map: recorded_map,
            record_episodes: ctx.record_episodes,
            snapshot,
        })
    }
}

/// The path of map `typed` relative to the sweep file's directory `base`: both are made
/// absolute and symlink-free first, so `./maps/../maps/a.map`, `maps/a.map` and an absolute
/// path to it all give `maps/a.map`. When either cannot be resolved (the map is missing,
/// which validation reports), the typed path is only tidied lexically.
fn recorded_map(base: &Path, typed: &Path) -> String {
    let dir = if base.as_os_str().is_empty() {
        Path::new(".")
    } else {
        base
    };
    let resolved = match (
        std::fs::canonicalize(dir),
        std::fs::canonicalize(dir.join(typed)),
    ) {
        (Ok(dir), Ok(map)) => relative(&map, &dir),
        _ => lexical(typed),
    };
    // `/` on every system, so the recorded text does not depend on where a shard ran.
    resolved
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
        .replace("//", "/")
}

/// `path` relative to `base`, both absolute: up to their common ancestor, then down.
fn relative(path: &Path, base: &Path) -> PathBuf {
    let path: Vec<_> = path.components().collect();
    let base: Vec<_> = base.components().collect();
    let common = path.iter().zip(&base).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..base.len() {
        out.push("..");
    }
    for c in &path[common..] {
        out.push(c);
    }
    out
}

/// `path` without `.` components and with `dir/..` pairs folded.
fn lexical(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out: Vec<Component> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.last(), Some(Component::Normal(_))) => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out.iter().collect()
}
