//! `tics sweep FILE --out DIR --adopt SRC`: publishing into a results directory the files a
//! worker computed elsewhere (a cluster node without a shared file system), verified first.

use std::path::PathBuf;

use super::files::{copy_file, read_all, superseded_stamp};
use super::identity::{judge, Identity, Verdict};
use super::{Store, MANIFEST};
use crate::domain::Domain;
use crate::shell::dataset::Kind;
use crate::shell::sweep::{Point, Sweep};
use crate::Error;

/// What [`adopt`] did.
#[derive(Clone, Debug, Default)]
pub struct Adopted {
    /// Files written into the directory.
    pub written: usize,
    /// Files already there, valid, and kept.
    pub kept: usize,
    /// One line per file, and per invalid file moved aside.
    pub notes: Vec<String>,
}

/// Publishes into `dir` the files of `src`, a results directory that `tics sweep` of the
/// same sweep text wrote (`src`'s manifest must be `sweep`'s very text). Every file of `src`
/// is verified first — its place and name agree with its footer, which names a configuration
/// of the sweep (or a part of one), its rows are there and readable — and one that is not
/// refuses the whole adoption before `dir` is touched. Then `dir` is claimed as `tics sweep`
/// claims it, and each file is copied by the same atomic rule (temporary file, fsync,
/// rename): a valid file already there is kept, an invalid one moved aside to
/// `DIR/superseded/<time>/`.
pub fn adopt<'d>(
    dir: &std::path::Path,
    src: &std::path::Path,
    sweep: &Sweep,
    domain_of: &dyn Fn(&Point) -> &'d Domain,
) -> Result<Adopted, Error> {
    let source = Store::open(src)?;
    match source.dir.owner()? {
        Some(text) if text == sweep.text => {}
        Some(_) => {
            return Err(Error::dataset(
                src,
                format!("its {MANIFEST} is not the text of {} (another or an edited sweep); adopt only what `tics sweep` of this very file wrote", sweep.source),
            ))
        }
        None => {
            return Err(Error::dataset(
                src,
                format!("has no {MANIFEST}, so it is not a results directory of `tics sweep`; give the directory a worker's `tics sweep FILE --out SRC` wrote"),
            ))
        }
    }
    let mut verified: Vec<(PathBuf, &Point, Kind, Identity)> = Vec::new();
    for entry in source.entries() {
        let path = &entry.path;
        let refuse = |why: String| {
            Error::dataset(path, format!("{why}; nothing was adopted: rerun the unit into a fresh directory and adopt that"))
        };
        let name = entry
            .name
            .ok_or_else(|| refuse("is not named as a configuration's file".to_string()))?;
        let point = sweep
            .points
            .get(name.config_index as usize)
            .filter(|p| p.experiment == entry.place)
            .ok_or_else(|| {
                refuse(format!(
                    "names configuration {} of experiment `{}`, which the sweep does not have",
                    name.config_index, entry.place
                ))
            })?;
        if let Some(range) = name.part {
            if range.end > point.config.sessions {
                return Err(refuse(format!(
                    "names sessions {range}, beyond the configuration's {}",
                    point.config.sessions
                )));
            }
        }
        if let Some(why) = entry.misplaced() {
            return Err(refuse(why));
        }
        let identity = Identity::of(sweep, point, domain_of(point)).part(name.part);
        if let Verdict::Bad(why) | Verdict::Superseded(why) =
            judge(&entry.info, &identity, entry.kind)
        {
            return Err(refuse(why));
        }
        read_all(path).map_err(refuse)?;
        verified.push((path.clone(), point, entry.kind, identity));
    }
    let _writer = super::ResultsDir::new(dir).claim(sweep, false)?;
    let target = Store::open(dir)?;
    let stamp = superseded_stamp();
    let mut adopted = Adopted::default();
    for (from, point, kind, identity) in verified {
        let to = target.dir.part_path(kind, point, identity.part);
        match target.verdict(&to, &identity, kind) {
            Some(Verdict::Valid) => {
                adopted.kept += 1;
                continue;
            }
            Some(Verdict::Bad(why) | Verdict::Superseded(why)) => {
                if let Some(aside) = target.dir.move_aside(&to, &stamp)? {
                    adopted.notes.push(format!(
                        "{} {why}; moved to {}",
                        to.display(),
                        aside.display()
                    ));
                }
            }
            None => {}
        }
        copy_file(&from, &to)?;
        adopted.notes.push(format!("adopted {}", to.display()));
        adopted.written += 1;
    }
    Ok(adopted)
}
