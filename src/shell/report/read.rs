//! A results directory read back into one [`ConfigRecord`] per configuration (SPEC §5):
//! which sessions files count (each judged by the store against the directory's sweep, its
//! rows checked), a configuration's session parts merged as if one run had written them,
//! and the warnings a reader needs: files skipped, results versions mixed, configurations
//! missing. Only `DIR/sessions` and the curves files' footers are read, so a directory
//! copied from elsewhere, a partial sweep and merged shards all report.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::record::read_file;
use super::{ConfigRecord, Options};
use crate::engine::SessionRange;
use crate::measure::SampleBuilder;
use crate::shell::dataset::Kind;
use crate::shell::store::{tiles, Entry, FileName, Store, MANIFEST, RESULTS_VERSION};
use crate::Error;

/// The sessions files under `dir`, each checked ([`crate::shell::store::inspect`], its rows,
/// its provenance against the directory's sweep), with the curves files' footers and row
/// counts; sorted by experiment name, then `config_index`. Bad files are refused, naming
/// them, unless `options.skip_bad`; files of several results versions are refused unless
/// `options.allow_mixed`. The warnings say what was skipped and which configurations of the
/// sweep are missing.
pub fn read_sessions(
    dir: &Path,
    options: Options,
) -> Result<(Vec<ConfigRecord>, Vec<String>), Error> {
    if !dir.join("sessions").is_dir() {
        return Err(Error::dataset(
            dir,
            "has no `sessions` dataset; run `tics sweep` into it first",
        ));
    }
    let store = Store::open(dir)?;
    // The directory's sweep, when it has its manifest: each file must be of it, and it
    // says what is missing. Without one, the files must at least be of one sweep.
    let grid = store.manifest_sweep();
    if grid.is_none() {
        refuse_several_sweeps(&store, dir)?;
    }
    let mut bad: Vec<(PathBuf, String)> = Vec::new();
    let mut versions: Vec<(u32, PathBuf)> = Vec::new();
    let mut pieces = Vec::new();
    for entry in store.entries().iter().filter(|e| e.kind == Kind::Sessions) {
        let checked = store
            .check_published(entry, grid.as_ref())
            .and_then(|version| Ok((read_checked(entry)?, version)));
        match checked {
            Ok((record, version)) => {
                versions.push((version, entry.path.clone()));
                pieces.push((entry.path.clone(), record));
            }
            Err(why) => bad.push((entry.path.clone(), why)),
        }
    }
    let (mut records, incomplete) = merge_parts(pieces)?;
    let episodes: HashMap<(String, u32), u32> = records
        .iter()
        .map(|r| ((r.experiment.clone(), r.config_index), r.episodes()))
        .collect();
    for entry in store.entries().iter().filter(|e| e.kind == Kind::Curves) {
        let key = (
            entry.place.clone(),
            entry.name.map_or(u32::MAX, |n| n.config_index),
        );
        let verdict = match store.check_published(entry, grid.as_ref()) {
            Err(why) => Some(why),
            Ok(v) => match (&entry.info, episodes.get(&key)) {
                (Ok(info), Some(&n)) if info.rows != u64::from(n) => Some(format!(
                    "has {} rows where the configuration has {n} episodes",
                    info.rows
                )),
                _ => {
                    versions.push((v, entry.path.clone()));
                    None
                }
            },
        };
        if let Some(why) = verdict {
            bad.push((entry.path.clone(), why));
        }
    }
    let mut warnings = incomplete;
    // Each bad file as the messages name it: its path, then why.
    let list: Vec<String> = bad
        .iter()
        .map(|(p, why)| format!("{} {why}", p.display()))
        .collect();
    if !bad.is_empty() {
        if !options.skip_bad {
            return Err(Error::dataset(
                dir,
                format!(
                    "{} bad files: {}; rerun `tics sweep` on the directory to redo them, or pass --skip-bad to report without them",
                    bad.len(),
                    list.join("; ")
                ),
            ));
        }
        let skipped: Vec<&PathBuf> = bad.iter().map(|(p, _)| p).collect();
        records.retain(|r| {
            !skipped.iter().any(|p| {
                experiment_of(p) == r.experiment
                    && index_of(p) == Some(r.config_index)
                    && p.starts_with(dir.join("sessions"))
            })
        });
        warnings.extend(list.iter().map(|l| format!("skipped (--skip-bad): {l}")));
    }
    let mut distinct: Vec<u32> = versions.iter().map(|(v, _)| *v).collect();
    distinct.sort_unstable();
    distinct.dedup();
    if distinct.len() > 1 {
        let by_version = distinct
            .iter()
            .map(|v| {
                let files: Vec<String> = versions
                    .iter()
                    .filter(|(w, _)| w == v)
                    .map(|(_, p)| p.display().to_string())
                    .collect();
                format!("version {v}: {}", files.join(", "))
            })
            .collect::<Vec<_>>()
            .join("; ");
        if !options.allow_mixed {
            return Err(Error::dataset(
                dir,
                format!(
                    "holds files of several results versions, whose numbers are not comparable ({by_version}); rerun `tics sweep` on it to bring every file to version {RESULTS_VERSION}, or pass --allow-mixed to merge them anyway"
                ),
            ));
        }
        warnings.push(format!(
            "--allow-mixed: merging results versions ({by_version})"
        ));
    }
    if records.is_empty() {
        let skipped = if bad.is_empty() {
            String::new()
        } else {
            format!(" (--skip-bad skipped every file: {})", list.join("; "))
        };
        return Err(Error::dataset(
            dir,
            format!("holds no finished configuration yet{skipped}; run `tics sweep` into it to compute them"),
        ));
    }
    if let Some(sweep) = &grid {
        let missing: Vec<String> = sweep
            .points
            .iter()
            .filter(|p| {
                !records
                    .iter()
                    .any(|r| r.experiment == p.experiment && r.config_index == p.config_index)
            })
            .map(|p| format!("{}/{}", p.experiment, p.id()))
            .collect();
        if !missing.is_empty() {
            const SHOWN: usize = 20;
            let more = missing.len().saturating_sub(SHOWN);
            let tail = if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            };
            warnings.push(format!(
                "partial results: {} of the sweep's {} configurations are not in {} (not run yet, another shard's, or skipped): {}{tail}",
                missing.len(),
                sweep.points.len(),
                dir.display(),
                missing[..missing.len().min(SHOWN)].join(", ")
            ));
        }
    }
    records.sort_by(|a, b| {
        (a.experiment.as_str(), a.config_index).cmp(&(b.experiment.as_str(), b.config_index))
    });
    Ok((records, warnings))
}

/// The experiment of a file, from its Hive directory `experiment=NAME`.
fn experiment_of(path: &Path) -> String {
    path.parent()
        .and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .and_then(|n| n.strip_prefix("experiment=").map(str::to_string))
        .unwrap_or_default()
}

/// The `config_index` in a file's name `config-0007.parquet` (or a part's).
fn index_of(path: &Path) -> Option<u32> {
    FileName::of(path).map(|n| n.config_index)
}

/// One record per configuration from the sessions files read (`path`, record): a whole
/// file's record as it is, a configuration's parts merged in session order when they cover
/// its sessions exactly — every session's facts, so each figure is the one over all of
/// them, as if one run had written them. Parts that leave a gap are left out with a warning
/// (the configuration then counts as missing); files that hold a session twice — two
/// overlapping parts, or a part beside the whole file — are an error naming them.
fn merge_parts(
    pieces: Vec<(PathBuf, ConfigRecord)>,
) -> Result<(Vec<ConfigRecord>, Vec<String>), Error> {
    // By (experiment, config_index): each file's sessions, path and record.
    type Files = Vec<(SessionRange, PathBuf, ConfigRecord)>;
    let mut groups: Vec<((String, u32), Files)> = Vec::new();
    for (path, record) in pieces {
        let range = FileName::of(&path)
            .and_then(|n| n.part)
            .unwrap_or_else(|| SessionRange::all(record.sessions()));
        let key = (record.experiment.clone(), record.config_index);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, list)) => list.push((range, path, record)),
            None => groups.push((key, vec![(range, path, record)])),
        }
    }
    let mut records = Vec::new();
    let mut warnings = Vec::new();
    let mut overlaps = Vec::new();
    for ((experiment, index), mut list) in groups {
        list.sort_by_key(|(range, _, _)| *range);
        for pair in list.windows(2) {
            if pair[1].0.start < pair[0].0.end {
                overlaps.push(format!(
                    "{} and {}",
                    pair[0].1.display(),
                    pair[1].1.display()
                ));
            }
        }
        let sessions = list[0].2.sessions();
        let ranges: Vec<SessionRange> = list.iter().map(|(r, _, _)| *r).collect();
        if !tiles(&ranges, sessions) {
            let held: Vec<String> = ranges.iter().map(ToString::to_string).collect();
            warnings.push(format!(
                "incomplete: {experiment}/config-{index:04} has parts for sessions {} of its {sessions}; it is left out until the missing sessions are run",
                held.join(", ")
            ));
            continue;
        }
        let mut pieces = list.into_iter().map(|(_, _, record)| record);
        let mut merged = pieces.next().expect("a group has a file");
        let rest: Vec<ConfigRecord> = pieces.collect();
        if !rest.is_empty() {
            merged.criteria = merged
                .criteria
                .iter()
                .enumerate()
                .map(|(c, first)| {
                    let mut builder = SampleBuilder::new(first.criterion());
                    for sample in
                        std::iter::once(first).chain(rest.iter().filter_map(|r| r.criteria.get(c)))
                    {
                        for i in 0..sample.sessions() as usize {
                            let (reached, instructions) = sample.session(i);
                            builder.push(reached, instructions);
                        }
                    }
                    builder.finish()
                })
                .collect();
            for record in &rest {
                merged.behaviour.extend(&record.behaviour);
            }
            merged.behaviour = std::mem::take(&mut merged.behaviour).finish();
        }
        records.push(merged);
    }
    if !overlaps.is_empty() {
        return Err(Error::dataset(
            overlaps[0].split(" and ").next().unwrap_or_default(),
            format!(
                "files hold the same sessions twice, so they cannot be merged: {}; move aside the ones that should not count (or rerun `tics sweep` without --session-range, which replaces the parts by the whole)",
                overlaps.join("; ")
            ),
        ));
    }
    Ok((records, warnings))
}

/// Reads a sessions file the store has judged ([`Store::check_published`]) and checks its
/// rows: every criterion has a row per session it holds.
fn read_checked(entry: &Entry) -> Result<ConfigRecord, String> {
    let path = &entry.path;
    let record = read_file(&entry.place, path).map_err(|e| match e {
        Error::Dataset { message, .. } => message,
        other => other.to_string(),
    })?;
    let part = entry.name.and_then(|n| n.part);
    if part.is_some_and(|r| r.end > record.sessions()) {
        return Err(format!(
            "is named for sessions {}, beyond the configuration's {}",
            part.map_or_else(String::new, |r| r.to_string()),
            record.sessions()
        ));
    }
    let expected = part.map_or(record.sessions(), SessionRange::len);
    if let Some(c) = record.criteria.iter().find(|c| c.sessions() != expected) {
        return Err(format!(
            "has {} rows for criterion {} where it should hold {expected} sessions",
            c.sessions(),
            c.criterion(),
        ));
    }
    Ok(record)
}

/// Without a manifest nothing says whose files these are: they are read only when they are
/// all of one sweep (name and seed), never merged across sweeps.
fn refuse_several_sweeps(store: &Store, dir: &Path) -> Result<(), Error> {
    let mut sweeps: Vec<(String, Vec<&Path>)> = Vec::new();
    for entry in store.entries() {
        let Ok(info) = &entry.info else { continue };
        if info.results_version().is_none() {
            continue;
        }
        let key = format!(
            "`{}` (seed {})",
            info.get("tics.sweep_name"),
            info.get("tics.seed")
        );
        match sweeps.iter_mut().find(|(k, _)| *k == key) {
            Some((_, paths)) => paths.push(&entry.path),
            None => sweeps.push((key, vec![&entry.path])),
        }
    }
    if sweeps.len() < 2 {
        return Ok(());
    }
    let list: Vec<String> = sweeps
        .iter()
        .map(|(k, paths)| {
            format!(
                "sweep {k}: {} files, e.g. {}",
                paths.len(),
                paths[0].display()
            )
        })
        .collect();
    Err(Error::dataset(
        dir,
        format!(
            "has no {MANIFEST} and holds the files of {} sweeps ({}), which must not be merged; give each sweep its own directory, or put back the {MANIFEST} of the one it belongs to",
            sweeps.len(),
            list.join("; ")
        ),
    ))
}
