//! The resume policy: what a sweep process still has to do in its results directory, judged
//! from the [`Store`]'s one inventory of the files (the rules are in `sweeps/README.md`,
//! "Resuming").

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

use super::files::{superseded_stamp, temporary_path};
use super::identity::{tiles, FileName, Identity, Verdict};
use super::Store;
use crate::domain::Domain;
use crate::engine::SessionRange;
use crate::shell::dataset::Kind;
use crate::shell::sweep::{Point, Selection, Sweep};
use crate::Error;

/// One unit of work as a sweep runs it: a point, and the part of its sessions (`None`: all of
/// them, in whole files).
#[derive(Clone, Copy, Debug)]
pub struct Work<'p> {
    pub point: &'p Point,
    pub part: Option<SessionRange>,
}

impl Work<'_> {
    /// `config-0007` or `config-0007 sessions 0..250`, for messages.
    pub fn label(&self) -> String {
        match self.part {
            None => self.point.id(),
            Some(r) => format!("{} sessions {r}", self.point.id()),
        }
    }

    pub fn sessions(&self) -> SessionRange {
        self.part
            .unwrap_or_else(|| SessionRange::all(self.point.config.sessions))
    }

    /// The unit's key among the others: (config_index, part).
    pub fn key(&self) -> (u32, Option<SessionRange>) {
        (self.point.config_index, self.part)
    }
}

/// What a sweep still has to do in its directory.
#[derive(Debug)]
pub struct Survey<'p> {
    /// The units to simulate, in grid order.
    pub compute: Vec<Work<'p>>,
    /// Files of units to simulate that are valid already (a run killed between a unit's
    /// files): kept as they are, not written again.
    pub keep: HashSet<PathBuf>,
    /// What was found and done about it, one line each.
    pub notes: Vec<String>,
}

/// A file to move aside: the unit it belongs to (or the file, for one no unit owns) and why.
struct Aside {
    owner: String,
    why: String,
}

impl Store {
    /// Judges the files of every unit of this process by what they hold ([`super::judge`]):
    /// valid files are kept, and a unit is done when every file it has ([`Kind::of`]) is
    /// valid. A part (`--session-range`) is done when its own files are, or when the
    /// configuration's whole files are; a whole configuration is done when its whole files
    /// are, or when valid parts cover its sessions exactly, no gap and no overlap (parts that
    /// do not are moved aside when the configuration is computed whole, never merged; so are
    /// parts beside a valid whole file, which would count sessions twice). One whose
    /// experiment asks for episodes after its sessions and curves were written is simulated
    /// again, to write them; a point whose whole files are missing but whose results lie
    /// elsewhere in the directory (its configuration moved in the grid, or appears twice)
    /// gets a copy with its own `config_index`. Files that are bad, of another configuration
    /// or of another results version — every such file of a unit, whatever its kind — and
    /// files at places no point of the sweep writes to any more are moved to
    /// `DIR/superseded/<time>/`, never deleted. A file belongs to the process whose
    /// selection holds the index in its name ([`Selection::covers`]), so processes sharing
    /// a directory never move each other's files.
    pub fn survey<'p>(
        &self,
        sweep: &Sweep,
        selection: &Selection,
        units: &[Work<'p>],
        domain_of: &dyn Fn(&Point) -> &'p Domain,
    ) -> Result<Survey<'p>, Error> {
        let dir = &self.dir;
        let stamp = superseded_stamp();
        let aside_dir = dir.root.join("superseded").join(&stamp);
        // Whole files by what they hold, for reuse under another index.
        let mut by_key: HashMap<(Kind, String), Vec<&Path>> = HashMap::new();
        for entry in self.entries() {
            if let (Ok(info), Some(FileName { part: None, .. })) = (&entry.info, entry.name) {
                let key = format!(
                    "{}\n{}\n{}",
                    info.results_version().unwrap_or(0),
                    info.get("tics.config"),
                    info.get("tics.stream_key")
                );
                by_key
                    .entry((entry.kind, key))
                    .or_default()
                    .push(&entry.path);
            }
        }
        let mut notes = Vec::new();
        let mut compute = Vec::new();
        let mut keep = HashSet::new();
        let mut aside: BTreeMap<PathBuf, Aside> = BTreeMap::new();
        let mut copies: Vec<(&Point, Kind, PathBuf)> = Vec::new();
        let mut owned: HashSet<PathBuf> = HashSet::new();
        for &unit in units {
            let point = unit.point;
            let identity = Identity::of(sweep, point, domain_of(point));
            let kinds = Kind::of(point);
            let verdict = |path: &Path, part: Option<SessionRange>, kind: Kind| {
                self.verdict(path, &identity.part(part), kind)
            };
            let owner = format!("{} ({})", unit.label(), point.experiment);
            let put_aside = |aside: &mut BTreeMap<PathBuf, Aside>, path: PathBuf, why| {
                aside.entry(path).or_insert(Aside {
                    owner: owner.clone(),
                    why,
                });
            };
            // Every file named for the point, of a kind it writes, is the point's: this
            // unit's, or another part. Files of kinds it no longer writes (episodes, once an
            // experiment stops recording them) are at places no point writes to, and go
            // aside below.
            let mut parts: Vec<(Kind, SessionRange, PathBuf)> = Vec::new();
            for &kind in kinds {
                owned.insert(dir.path(kind, point));
                for (range, path) in self.parts_of(kind, point) {
                    owned.insert(path.to_path_buf());
                    parts.push((kind, range, path.to_path_buf()));
                }
            }
            let whole_valid = kinds
                .iter()
                .all(|&k| verdict(&dir.path(k, point), None, k) == Some(Verdict::Valid));
            // Bad whole files beside parts would refuse the report; they are never merged.
            let bad_whole = |aside: &mut BTreeMap<PathBuf, Aside>| {
                for &kind in kinds {
                    let path = dir.path(kind, point);
                    if let Some(Verdict::Bad(w) | Verdict::Superseded(w)) =
                        verdict(&path, None, kind)
                    {
                        put_aside(aside, path, w);
                    }
                }
            };
            if let Some(range) = unit.part {
                bad_whole(&mut aside);
                if whole_valid {
                    notes.push(format!(
                        "{owner}: its configuration's whole files are valid here, so it is done"
                    ));
                    continue;
                }
                let mut valid = Vec::new();
                for &kind in kinds {
                    let path = dir.part_path(kind, point, Some(range));
                    match verdict(&path, Some(range), kind) {
                        Some(Verdict::Valid) => valid.push(path),
                        Some(Verdict::Bad(w) | Verdict::Superseded(w)) => {
                            put_aside(&mut aside, path, w)
                        }
                        None => {}
                    }
                }
                if valid.len() < kinds.len() {
                    compute.push(unit);
                    keep.extend(valid);
                }
                continue;
            }
            // A whole configuration: its valid parts, by kind.
            let mut valid_parts: HashMap<Kind, Vec<SessionRange>> = HashMap::new();
            let mut part_files = Vec::new();
            for (kind, range, path) in &parts {
                match verdict(path, Some(*range), *kind) {
                    Some(Verdict::Valid) => {
                        valid_parts.entry(*kind).or_default().push(*range);
                        part_files.push(path.clone());
                    }
                    Some(Verdict::Bad(w) | Verdict::Superseded(w)) => {
                        put_aside(&mut aside, path.clone(), w)
                    }
                    None => {}
                }
            }
            let sessions_ranges = valid_parts
                .get(&Kind::Sessions)
                .cloned()
                .unwrap_or_default();
            let by_parts = tiles(&sessions_ranges, point.config.sessions)
                && kinds.iter().all(|k| {
                    let mut mine = valid_parts.get(k).cloned().unwrap_or_default();
                    let mut theirs = sessions_ranges.clone();
                    mine.sort_unstable();
                    theirs.sort_unstable();
                    mine == theirs
                });
            if by_parts && !whole_valid {
                bad_whole(&mut aside);
                continue;
            }
            let why_parts = if whole_valid {
                "a part beside the configuration's valid whole files, which hold its sessions already"
            } else {
                "a part of parts that do not cover the sessions exactly (a gap, or an overlap), so the configuration is computed whole"
            };
            for path in &part_files {
                put_aside(&mut aside, path.clone(), why_parts.to_string());
            }
            if whole_valid {
                continue;
            }
            // Every whole file is judged: valid ones stay, all the others go aside together.
            let mut valid = Vec::new();
            let mut missing = Vec::new();
            for &kind in kinds {
                let path = dir.path(kind, point);
                match verdict(&path, None, kind) {
                    Some(Verdict::Valid) => valid.push(path),
                    Some(Verdict::Bad(w) | Verdict::Superseded(w)) => {
                        put_aside(&mut aside, path, w);
                        missing.push(kind);
                    }
                    None => missing.push(kind),
                }
            }
            let sources: Option<Vec<(Kind, PathBuf)>> = missing
                .iter()
                .map(|&kind| {
                    let list = by_key.get(&(kind, identity.key()))?;
                    list.iter()
                        .find(|p| self.verdict(p, &identity, kind) == Some(Verdict::Valid))
                        .map(|p| (kind, p.to_path_buf()))
                })
                .collect();
            match sources {
                Some(sources) => {
                    copies.extend(sources.into_iter().map(|(kind, from)| (point, kind, from)))
                }
                None => {
                    compute.push(unit);
                    keep.extend(valid);
                }
            }
        }
        // Every source is first hard-linked to a temporary name of this process: moving
        // files aside and writing copies below then never changes what a later copy reads (a
        // source may be the target of an earlier copy, when points moved in the grid).
        let mut failed: HashSet<u32> = HashSet::new();
        let mut staged = Vec::new();
        let not_reused = |point: &Point, from: &Path, e: &dyn std::fmt::Display| {
            format!(
                "{} ({}): could not reuse {} ({e}); it is simulated",
                point.id(),
                point.experiment,
                from.display()
            )
        };
        for (point, _, from) in &copies {
            let link = temporary_path(from);
            match std::fs::hard_link(from, &link) {
                Ok(()) => staged.push(Some(link)),
                Err(e) => {
                    notes.push(not_reused(point, from, &e));
                    failed.insert(point.config_index);
                    staged.push(None);
                }
            }
        }
        for ((point, kind, from), link) in copies.iter().zip(&staged) {
            let Some(link) = link else { continue };
            if failed.contains(&point.config_index) {
                continue;
            }
            let target = dir.path(*kind, point);
            if let Some(why) = aside.remove(&target) {
                if let Some(to) = dir.move_aside(&target, &stamp)? {
                    notes.push(format!(
                        "{}: {}; moved {} to {}",
                        why.owner,
                        why.why,
                        target.display(),
                        to.display()
                    ));
                }
            }
            match dir.copy_as(link, *kind, sweep, point) {
                Ok(()) => notes.push(format!(
                    "{} ({}): the same configuration as {}, whose {} file is reused",
                    point.id(),
                    point.experiment,
                    from.display(),
                    kind.dir()
                )),
                Err(e) => {
                    notes.push(not_reused(point, from, &e));
                    failed.insert(point.config_index);
                }
            }
        }
        for link in staged.into_iter().flatten() {
            let _ = std::fs::remove_file(link);
        }
        compute.extend(
            units
                .iter()
                .filter(|u| u.part.is_none() && failed.contains(&u.point.config_index)),
        );
        compute.sort_by_key(Work::key);
        compute.dedup_by_key(|u| u.key());
        for entry in self.entries() {
            let index = entry.name.map_or(0, |n| n.config_index);
            if owned.contains(&entry.path) || !selection.covers(index) {
                continue;
            }
            aside.entry(entry.path.clone()).or_insert(Aside {
                owner: entry.path.display().to_string(),
                why: "no configuration of the sweep is written here any more".to_string(),
            });
        }
        self.move_aside_together(aside, &owned, &stamp, &mut notes)?;
        if aside_dir.is_dir() {
            notes.push(format!(
                "files moved aside are in {} (nothing was deleted)",
                aside_dir.display()
            ));
        }
        Ok(Survey {
            compute,
            keep,
            notes,
        })
    }

    /// Moves the files of `aside` to `DIR/superseded/<stamp>/`, a unit's files together,
    /// with one note per unit and reason saying which files went where.
    fn move_aside_together(
        &self,
        aside: BTreeMap<PathBuf, Aside>,
        owned: &HashSet<PathBuf>,
        stamp: &str,
        notes: &mut Vec<String>,
    ) -> Result<(), Error> {
        let mut groups: Vec<((String, String), Vec<PathBuf>)> = Vec::new();
        let mut index: HashMap<(String, String), usize> = HashMap::new();
        for (path, Aside { owner, why }) in aside {
            let key = (owner, why);
            let n = *index.entry(key.clone()).or_insert_with(|| {
                groups.push((key, Vec::new()));
                groups.len() - 1
            });
            groups[n].1.push(path);
        }
        for ((owner, why), paths) in groups {
            let mut moved = Vec::new();
            for path in &paths {
                if let Some(to) = self.dir.move_aside(path, stamp)? {
                    moved.push(to);
                }
            }
            if moved.is_empty() {
                continue;
            }
            let redo = if paths.iter().any(|p| owned.contains(p)) {
                "; recomputed"
            } else {
                ""
            };
            let list: Vec<String> = moved.iter().map(|p| p.display().to_string()).collect();
            notes.push(format!(
                "{owner}: {why}; moved to {}{redo}",
                list.join(", ")
            ));
        }
        Ok(())
    }
}
