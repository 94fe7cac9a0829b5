//! Who may write a results directory, and for which sweep (the rules are in
//! `sweeps/README.md`, "Results directories").
//!
//! A directory belongs to a sweep by name and seed: `DIR/sweep.toml` (the manifest) holds the
//! text of the sweep last run into it. An edited sweep resumes there, and each configuration
//! is then judged by its own files ([`super::Store::survey`]).
//!
//! While a process writes, it holds a lock that says which *version* of the sweep it writes
//! (a digest of the sweep's text): a shared `flock` on `DIR/.writers/<digest>.lock`, held until
//! the process ends, however it ends — the kernel drops the locks of a killed process, so a
//! SIGKILL leaves no stale claim. Processes of the same version (shards, parts, the same
//! command twice, adoptions) share it and work side by side as before. A process of another
//! version is refused, naming the running one, while any writer of a version other than its
//! own is alive: two versions could otherwise publish the same file name with different
//! contents, one silently replacing the other, and leave the manifest naming one version
//! beside the other's data. The check and the registration happen under an exclusive lock on
//! `DIR/.writers/claim`, so two versions started at the same moment cannot both pass. `flock` works
//! on local file systems and on NFS (Linux emulates it with byte-range locks there).

use std::fs::{self, File, OpenOptions};
use std::io::{Read as _, Write as _};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use super::files::{sync_dir, temporary_path, utc_stamp, Temporary};
use super::layout::ResultsDir;
use crate::shell::sweep::Sweep;
use crate::Error;

/// The manifest that marks a results directory as a sweep's.
pub const MANIFEST: &str = "sweep.toml";

/// The directory of the writers' locks: the claim lock and one version lock per version.
const WRITERS: &str = ".writers";

/// The lock taken, briefly and exclusively, around every claim, in [`WRITERS`].
const CLAIM: &str = "claim";

/// What [`ResultsDir::claim`] found and did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Claim {
    /// A new (or empty) directory, now marked as the sweep's.
    Fresh,
    /// The sweep's own directory (same name and seed): finished configurations are kept.
    /// `edited` when the sweep's text differs from the one recorded, which is replaced.
    Resume { edited: bool },
    /// `--force`: the previous contents were moved to `moved_to`, nothing was deleted.
    MovedAside { moved_to: PathBuf },
}

/// A process's right to write a results directory: what its claim found, and its version
/// lock, held until this value is dropped (or the process ends).
#[derive(Debug)]
pub struct Writer {
    pub claim: Claim,
    _lock: File,
}

/// The name and seed a sweep text gives itself, read without checking the rest.
fn identity_of(text: &str) -> Option<(String, u64)> {
    let table: toml::Table = text.parse().ok()?;
    let name = table.get("name")?.as_str()?.to_string();
    let seed = u64::try_from(table.get("seed")?.as_integer()?).ok()?;
    Some((name, seed))
}

/// `flock(fd, op)`, as an I/O result.
fn flock(file: &File, op: libc::c_int) -> std::io::Result<()> {
    // SAFETY: the descriptor is owned by `file`, open for the whole call.
    if unsafe { libc::flock(file.as_raw_fd(), op) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

fn lock_file(path: &Path) -> Result<File, Error> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| Error::io(path, e))
}

impl ResultsDir {
    /// Makes the directory the sweep's, refusing one that holds anything else, and takes
    /// the sweep's version lock.
    ///
    /// Nothing a user computed is ever deleted: a directory owned by another sweep, or one
    /// with files but no manifest, is refused; with `force` it is renamed to
    /// `DIR.old-<UTC time>` and a fresh one is started. A directory that a process of
    /// another version of the sweep is writing is refused, with or without `force`.
    pub fn claim(&self, sweep: &Sweep, force: bool) -> Result<Writer, Error> {
        self.refuse_a_file()?;
        // Refused before anything is written: a directory of another sweep stays untouched.
        if !force {
            self.check_owner(sweep)?;
        }
        self.locked(sweep, || self.claim_manifest(sweep, force))
    }

    /// Makes the directory `sweep`'s for a writer that owns it alone (`tics run
    /// --episodes-out`): a new or empty directory, or one whose manifest is `sweep`'s very
    /// text, whose files are then written again with the same data. Anything else — another
    /// run's or sweep's results, or files without a manifest — is refused, since nothing a
    /// user computed is ever overwritten.
    pub fn claim_exact(&self, sweep: &Sweep) -> Result<Writer, Error> {
        if self.root.exists() && !self.root.is_dir() {
            return Err(self.exact_refusal("is a file, not a directory"));
        }
        self.check_exact(sweep)?;
        self.locked(sweep, || {
            // Again under the lock: another process may have claimed it since.
            self.check_exact(sweep)?;
            let manifest = self.root.join(MANIFEST);
            if self.write_manifest(&sweep.text, &manifest, false)?
                || self.owner()?.is_some_and(|text| text == sweep.text)
            {
                return Ok(Claim::Fresh);
            }
            Err(self.exact_refusal("was claimed at the same moment by another run or sweep"))
        })
    }

    fn refuse_a_file(&self) -> Result<(), Error> {
        if self.root.exists() && !self.root.is_dir() {
            return Err(Error::dataset(
                &self.root,
                "is a file, not a directory; give --out a directory (new or this sweep's)",
            ));
        }
        Ok(())
    }

    /// Runs `claim` under the directory's claim lock, after refusing live writers of other
    /// versions, and registers this process as a writer of `sweep`'s version.
    fn locked(
        &self,
        sweep: &Sweep,
        claim: impl FnOnce() -> Result<Claim, Error>,
    ) -> Result<Writer, Error> {
        let writers = self.root.join(WRITERS);
        fs::create_dir_all(&writers).map_err(|e| Error::io(&writers, e))?;
        let mutex = lock_file(&writers.join(CLAIM))?;
        flock(&mutex, libc::LOCK_EX).map_err(|e| Error::io(writers.join(CLAIM), e))?;
        // The same digest ties a plan to its sweep's text.
        let version = crate::shell::workload::digest(&sweep.text);
        self.refuse_other_versions(sweep, &version)?;
        let claim = claim()?;
        // After `--force` the directory is a new one: the lock goes there.
        let writers = self.root.join(WRITERS);
        fs::create_dir_all(&writers).map_err(|e| Error::io(&writers, e))?;
        let path = writers.join(format!("{version}.lock"));
        let mut lock = lock_file(&path)?;
        flock(&lock, libc::LOCK_SH | libc::LOCK_NB).map_err(|e| Error::io(&path, e))?;
        if lock.metadata().map_or(0, |m| m.len()) == 0 {
            let who = format!(
                "pid {}, from {}, since {}\n",
                std::process::id(),
                sweep.source,
                utc_stamp(SystemTime::now())
            );
            lock.write_all(who.as_bytes())
                .map_err(|e| Error::io(&path, e))?;
        }
        drop(mutex);
        Ok(Writer { claim, _lock: lock })
    }

    /// Refuses while a process of another version of the sweep (another text) writes the
    /// directory; clears the locks of versions whose writers have all ended.
    fn refuse_other_versions(&self, sweep: &Sweep, version: &str) -> Result<(), Error> {
        let writers = self.root.join(WRITERS);
        let Ok(entries) = fs::read_dir(&writers) else {
            return Ok(());
        };
        for entry in entries.filter_map(Result::ok) {
            let path = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            let Some(other) = name.strip_suffix(".lock") else {
                continue;
            };
            if other == version {
                continue;
            }
            let mut file = match File::open(&path) {
                Ok(file) => file,
                Err(_) => continue,
            };
            match flock(&file, libc::LOCK_EX | libc::LOCK_NB) {
                Ok(()) => {
                    // Every writer of that version has ended.
                    let _ = fs::remove_file(&path);
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    let mut who = String::new();
                    let _ = file.read_to_string(&mut who);
                    let recorded = self.owner()?.and_then(|t| identity_of(&t));
                    let what = match recorded {
                        Some((name, seed)) => format!("sweep `{name}` (seed {seed})"),
                        None => "another sweep".to_string(),
                    };
                    return Err(Error::dataset(
                        &self.root,
                        format!(
                            "is being written by another version of {what} ({}), whose text differs from {}'s; two versions must not write one directory at once, or one's files would replace the other's. Wait for it to end (or stop it) and run this again, or give this one its own --out",
                            who.trim(),
                            sweep.source
                        ),
                    ));
                }
                Err(e) => return Err(Error::io(&path, e)),
            }
        }
        Ok(())
    }

    /// Refuses, without writing, a directory that holds another sweep's results or files
    /// without a manifest.
    fn check_owner(&self, sweep: &Sweep) -> Result<(), Error> {
        let empty = self.is_empty()?;
        match self.owner()? {
            Some(text) => match identity_of(&text) {
                Some((name, seed)) if name == sweep.name && seed == sweep.seed => Ok(()),
                other => Err(self.refusal(other_sweep(other, sweep))),
            },
            None if !empty => Err(self.refusal(format!(
                "is not empty and has no {MANIFEST}, so it is not a sweep's results directory"
            ))),
            None => Ok(()),
        }
    }

    /// The manifest's part of a claim, under the lock.
    ///
    /// Processes started at once may all claim a new directory: the manifest is linked into
    /// place from a temporary file of each one's own, which fails for all but the first,
    /// and the others then check that the winner's manifest names their sweep.
    fn claim_manifest(&self, sweep: &Sweep, force: bool) -> Result<Claim, Error> {
        let manifest = self.root.join(MANIFEST);
        // The listing comes before the manifest is read: a process that claims the
        // directory in between places its manifest before any other file, so files seen
        // without a manifest read afterwards are not a sweep's.
        let empty = self.is_empty()?;
        let mut claim = Claim::Fresh;
        match self.owner()? {
            Some(text) => match identity_of(&text) {
                Some((name, seed)) if name == sweep.name && seed == sweep.seed => {
                    let edited = text != sweep.text;
                    if edited {
                        self.write_manifest(&sweep.text, &manifest, true)?;
                    }
                    return Ok(Claim::Resume { edited });
                }
                other => claim = self.refuse_or_move(other_sweep(other, sweep), force)?,
            },
            None if !empty => {
                claim = self.refuse_or_move(
                    format!("is not empty and has no {MANIFEST}, so it is not a sweep's results directory"),
                    force,
                )?;
            }
            None => {}
        }
        fs::create_dir_all(&self.root).map_err(|e| Error::io(&self.root, e))?;
        if self.write_manifest(&sweep.text, &manifest, false)? {
            return Ok(claim);
        }
        // Another process claimed the directory first: it must be for this sweep.
        match self.owner()?.as_deref().and_then(identity_of) {
            Some((name, seed)) if name == sweep.name && seed == sweep.seed => {
                Ok(Claim::Resume { edited: false })
            }
            _ => Err(Error::dataset(
                &self.root,
                format!(
                    "was claimed at the same moment by another sweep than `{}` (seed {}); give each sweep its own --out",
                    sweep.name, sweep.seed
                ),
            )),
        }
    }

    /// Refuses, without writing, what [`ResultsDir::claim_exact`] may not take.
    fn check_exact(&self, sweep: &Sweep) -> Result<(), Error> {
        // Listed before the manifest is read, as in `claim_manifest`.
        let empty = self.is_empty()?;
        match self.owner()? {
            Some(text) if text == sweep.text => Ok(()),
            Some(_) => Err(self.exact_refusal(&format!(
                "holds the results of another run or sweep (its {MANIFEST} describes another configuration)"
            ))),
            None if !empty => Err(self.exact_refusal(&format!(
                "is not empty and has no {MANIFEST}, so it is not a results directory"
            ))),
            None => Ok(()),
        }
    }

    fn exact_refusal(&self, why: &str) -> Error {
        Error::dataset(&self.root, format!("{why}; give a new or empty directory"))
    }

    fn refusal(&self, why: String) -> Error {
        Error::dataset(
            &self.root,
            format!("{why}; choose another directory with --out, or pass --force to move the old contents aside (nothing is deleted)"),
        )
    }

    /// The manifest's text, if there is one.
    pub(super) fn owner(&self) -> Result<Option<String>, Error> {
        let manifest = self.root.join(MANIFEST);
        match fs::read_to_string(&manifest) {
            Ok(text) => Ok(Some(text)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(Error::io(&manifest, e)),
        }
    }

    /// Whether the directory holds nothing but temporary files and the writers' locks (it
    /// may not exist).
    fn is_empty(&self) -> Result<bool, Error> {
        match fs::read_dir(&self.root) {
            Ok(entries) => Ok(entries.filter_map(Result::ok).all(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                (name.starts_with('.') && name.ends_with(".tmp")) || name == WRITERS
            })),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(true),
            Err(e) => Err(Error::io(&self.root, e)),
        }
    }

    fn refuse_or_move(&self, why: String, force: bool) -> Result<Claim, Error> {
        if !force {
            return Err(self.refusal(why));
        }
        let moved_to = self.aside_path();
        fs::rename(&self.root, &moved_to).map_err(|e| Error::io(&moved_to, e))?;
        Ok(Claim::MovedAside { moved_to })
    }

    /// Writes the manifest through a temporary file of this process's own: replacing it
    /// (`replace`) by rename, or else linking it into place only if there is none yet.
    /// `false` when another process's manifest was there first.
    fn write_manifest(&self, text: &str, manifest: &Path, replace: bool) -> Result<bool, Error> {
        let tmp = Temporary::new(temporary_path(manifest));
        fs::write(&tmp.0, text).map_err(|e| Error::io(&tmp.0, e))?;
        File::open(&tmp.0)
            .and_then(|f| f.sync_all())
            .map_err(|e| Error::io(&tmp.0, e))?;
        let placed = if replace {
            fs::rename(&tmp.0, manifest).map_err(|e| Error::io(manifest, e))?;
            true
        } else {
            match fs::hard_link(&tmp.0, manifest) {
                Ok(()) => true,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => false,
                Err(e) => return Err(Error::io(manifest, e)),
            }
        };
        sync_dir(&self.root)?;
        Ok(placed)
    }

    /// A name for the old contents that does not exist yet: `DIR.old-20240131T120000Z`.
    fn aside_path(&self) -> PathBuf {
        let stamp = utc_stamp(SystemTime::now());
        let base = self.root.as_os_str().to_string_lossy().into_owned();
        let base = base.trim_end_matches('/');
        let mut candidate = PathBuf::from(format!("{base}.old-{stamp}"));
        let mut n = 1;
        while candidate.exists() {
            candidate = PathBuf::from(format!("{base}.old-{stamp}-{n}"));
            n += 1;
        }
        candidate
    }
}

/// Why a directory recorded for `other` is not `sweep`'s.
fn other_sweep(other: Option<(String, u64)>, sweep: &Sweep) -> String {
    let other = other.map_or_else(
        || "another sweep".to_string(),
        |(n, s)| format!("sweep `{n}` (seed {s})"),
    );
    format!(
        "holds the results of {other}, not of sweep `{}` (seed {}) as written in {}",
        sweep.name, sweep.seed, sweep.source
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(comment: &str) -> Sweep {
        let text = format!(
            "{comment}\nname = \"v\"\nseed = 1\n[[experiment]]\nname = \"a\"\nsessions = 2\n"
        );
        Sweep::grid("sweep.toml", &text).unwrap()
    }

    #[test]
    fn one_version_writes_at_a_time_and_shares_with_its_own() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = ResultsDir::new(tmp.path().join("out"));
        let (first, edited) = (sweep("# one"), sweep("# two"));
        let writer = dir.claim(&first, false).unwrap();
        assert_eq!(writer.claim, Claim::Fresh);
        // The same version again (a shard) shares the directory.
        let shard = dir.claim(&first, false).unwrap();
        assert_eq!(shard.claim, Claim::Resume { edited: false });
        // Another version is refused while either writer lives, with or without --force,
        // and leaves the manifest as it was.
        for force in [false, true] {
            let refused = dir.claim(&edited, force).unwrap_err().to_string();
            assert!(refused.contains("another version"), "{refused}");
            assert!(
                refused.contains(&format!("pid {}", std::process::id())),
                "{refused}"
            );
        }
        drop(writer);
        assert!(dir.claim(&edited, false).is_err(), "the shard still writes");
        drop(shard);
        assert_eq!(dir.owner().unwrap(), Some(first.text.clone()));
        // Once every writer of the first version has ended, the edited sweep resumes.
        let resumed = dir.claim(&edited, false).unwrap();
        assert_eq!(resumed.claim, Claim::Resume { edited: true });
        assert_eq!(dir.owner().unwrap(), Some(edited.text.clone()));
    }

    #[test]
    fn a_refused_claim_writes_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("out");
        std::fs::create_dir(&root).unwrap();
        std::fs::write(root.join("notes.txt"), "mine").unwrap();
        let dir = ResultsDir::new(&root);
        let refused = dir.claim(&sweep(""), false).unwrap_err().to_string();
        assert!(refused.contains("has no sweep.toml"), "{refused}");
        let mut left: Vec<_> = std::fs::read_dir(&root)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        left.sort();
        assert_eq!(left, vec![std::ffi::OsString::from("notes.txt")]);
    }
}
