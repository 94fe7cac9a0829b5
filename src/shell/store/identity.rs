//! What a results file is, read from the file itself: its footer's provenance (sweep name and
//! seed, experiment, configuration index, normalised configuration, stream key, results
//! version, session range) and its row count. A file is judged by this identity, never by
//! where it lies or what it is called; its name and place only have to agree with it.

use std::collections::HashMap;
use std::fs::File;
use std::path::Path;

use parquet::file::metadata::KeyValue;
use parquet::file::reader::{FileReader, SerializedFileReader};

use crate::domain::Domain;
use crate::engine::SessionRange;
use crate::shell::dataset::Kind;
use crate::shell::sweep::{Point, Sweep};

/// The crate's version, as written to `tics.version`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The version of the results: bumped whenever the same configuration and seed give other
/// numbers (an engine or measure change) or the files change meaning, independently of the
/// crate's version. Every file records it (`tics.results_version`); a resumed sweep redoes a
/// file of another version, and `tics report` refuses to merge files of several versions.
///
/// Version 2: parameters a model ignores are normalised away (SPEC §6), which changed the
/// sessions of such configurations, and are written as null.
/// Version 3: the measures' columns gain `horizon` and `convergence` (SPEC §5's alternative
/// readings), so a file of version 2 lacks columns its configuration now has.
/// Version 4: the configuration columns gain the teacher and learner variants of SPEC §9
/// (`protocol`, `ask-below`, `signals-per-action`, `signal-choice`, `teacher-policy`); at
/// their defaults every session is as in version 3.
///
/// Version 5: the sessions files gain the columns of what a session did
/// (`negative_feedback_total`, `states_visited`, `undesired_states_visited`, `undesired_steps`,
/// `values_learned`), and the configuration columns the robot experiment's and the last
/// variants' parameters; at their defaults every session is as in version 4.
pub const RESULTS_VERSION: u32 = 5;

/// The git commit the binary was built from, when `build.rs` could find one.
pub const COMMIT: Option<&str> = option_env!("TICS_COMMIT");

/// What a configuration's files must say about themselves to count as its results: the
/// recorded configuration, the stream key, the results version and the row counts. Files
/// are matched by this, never by their name or the sweep file's text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Identity {
    pub sweep_name: String,
    /// [`Point::recorded_config`] as JSON, as `tics.config` holds it.
    pub config: String,
    /// [`crate::config::Config::stream_key`], as `tics.stream_key` holds it (16 hex digits).
    pub stream_key: String,
    /// The domain's criteria, in order, as `tics.criteria` holds them (`sort4,sort5`).
    pub criteria: String,
    /// sessions × criteria.
    pub sessions_rows: u64,
    /// One per episode.
    pub curves_rows: u64,
    /// sessions × episodes.
    pub episodes_rows: u64,
    /// What the snapshots were made with ([`crate::engine::snapshot::SnapshotSpec::label`], as
    /// `tics.snapshot` holds it); empty when the point has none.
    pub snapshot: String,
    /// The snapshotted sessions, `0..snapshot_sessions`, and the rows of each.
    pub snapshot_sessions: u32,
    pub snapshot_rows_per_session: u64,
    /// The sessions a part holds, as `tics.sessions_range` records them; `None` for a whole
    /// configuration's files, which record no range.
    pub part: Option<SessionRange>,
}

impl Identity {
    pub fn of(sweep: &Sweep, point: &Point, domain: &Domain) -> Identity {
        let config = point.recorded_config();
        Identity {
            sweep_name: sweep.name.clone(),
            config: serde_json::to_string(&config).unwrap_or_default(),
            stream_key: format!("{:016x}", point.config.stream_key(domain)),
            criteria: domain
                .criteria
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(","),
            sessions_rows: u64::from(config.sessions) * domain.criteria.len() as u64,
            curves_rows: u64::from(config.episodes),
            episodes_rows: u64::from(config.sessions) * u64::from(config.episodes),
            snapshot: point
                .snapshot
                .as_ref()
                .map_or_else(String::new, |s| s.label()),
            snapshot_sessions: point.snapshot.as_ref().map_or(0, |s| s.sessions),
            snapshot_rows_per_session: point.snapshot.as_ref().map_or(0, |spec| {
                crate::shell::dataset::snapshot_rows_per_session(&config, domain, spec)
            }),
            part: None,
        }
    }

    /// The identity of the files that hold `part` of this configuration's sessions (`None`:
    /// all of them, this identity): a part's rows are its range's.
    pub fn part(&self, part: Option<SessionRange>) -> Identity {
        let Some(range) = part else {
            return self.clone();
        };
        let criteria = self.criteria.split(',').count() as u64;
        Identity {
            sessions_rows: u64::from(range.len()) * criteria,
            episodes_rows: u64::from(range.len()) * self.curves_rows,
            part: Some(range),
            ..self.clone()
        }
    }

    pub fn rows(&self, kind: Kind) -> u64 {
        match kind {
            Kind::Sessions => self.sessions_rows,
            Kind::Curves => self.curves_rows,
            Kind::Episodes => self.episodes_rows,
            Kind::Snapshots => {
                let (start, end) = self.part.map_or((0, u32::MAX), |r| (r.start, r.end));
                let snapshotted = end.min(self.snapshot_sessions).saturating_sub(start);
                u64::from(snapshotted) * self.snapshot_rows_per_session
            }
        }
    }

    /// Files with equal keys hold equal results but for `config_index`, wherever they lie.
    pub fn key(&self) -> String {
        format!("{RESULTS_VERSION}\n{}\n{}", self.config, self.stream_key)
    }
}

/// The footer key that records the sessions a part holds, `A..B`; whole files have none.
pub const SESSIONS_RANGE: &str = "tics.sessions_range";

/// The key-value metadata of a configuration's files (of its part, when `identity` is a
/// part's).
pub fn provenance(
    sweep: &Sweep,
    point: &Point,
    identity: &Identity,
    domain: &Domain,
    wall_seconds: f64,
) -> Vec<KeyValue> {
    let mut kv = vec![
        KeyValue::new("tics.version".into(), VERSION.to_string()),
        KeyValue::new("tics.results_version".into(), RESULTS_VERSION.to_string()),
    ];
    if let Some(commit) = COMMIT {
        kv.push(KeyValue::new("tics.commit".into(), commit.to_string()));
    }
    kv.extend([
        KeyValue::new("tics.sweep".into(), sweep.text.clone()),
        KeyValue::new("tics.sweep_name".into(), sweep.name.clone()),
        KeyValue::new("tics.seed".into(), sweep.seed.to_string()),
        KeyValue::new("tics.experiment".into(), point.experiment.clone()),
        KeyValue::new("tics.config_index".into(), point.config_index.to_string()),
        KeyValue::new("tics.config".into(), identity.config.clone()),
        KeyValue::new(
            "tics.inert".into(),
            point.config.inert_parameters().join(","),
        ),
        KeyValue::new("tics.stream_key".into(), identity.stream_key.clone()),
        KeyValue::new("tics.criteria".into(), identity.criteria.clone()),
        KeyValue::new("tics.domain".into(), domain.fingerprint().to_string()),
        KeyValue::new("tics.wall_seconds".into(), format!("{wall_seconds:.3}")),
    ]);
    if let Some(range) = identity.part {
        kv.push(KeyValue::new(SESSIONS_RANGE.into(), range.to_string()));
    }
    kv
}

/// What a Parquet file's footer says about it.
#[derive(Clone, Debug)]
pub struct FileInfo {
    pub rows: u64,
    /// The footer's key-value metadata.
    pub metadata: HashMap<String, String>,
}

impl FileInfo {
    /// The results version the file was written with: `None` for a file that `tics` did not
    /// write, 1 for a `tics` file from before versions were recorded.
    pub fn results_version(&self) -> Option<u32> {
        match self.metadata.get("tics.results_version") {
            Some(v) => v.parse().ok(),
            None => self.metadata.contains_key("tics.version").then_some(1),
        }
    }

    pub fn get(&self, key: &str) -> &str {
        self.metadata.get(key).map_or("", String::as_str)
    }
}

/// Reads the footer of `path`. A zero-byte, truncated or non-Parquet file gives the reason.
pub fn inspect(path: &Path) -> Result<FileInfo, String> {
    let file = File::open(path).map_err(|e| format!("cannot be opened: {e}"))?;
    let size = file.metadata().map_or(0, |m| m.len());
    if size == 0 {
        return Err("is empty (zero bytes)".to_string());
    }
    // The footer alone: whether the pages can be read is `read_all`'s question.
    let reader = SerializedFileReader::new(file).map_err(|e| {
        format!("is not a complete Parquet file ({size} bytes; truncated or foreign): {e}")
    })?;
    let meta = reader.metadata().file_metadata();
    let metadata = meta
        .key_value_metadata()
        .map(|kv| {
            kv.iter()
                .filter_map(|kv| kv.value.clone().map(|v| (kv.key.clone(), v)))
                .collect()
        })
        .unwrap_or_default();
    Ok(FileInfo {
        rows: u64::try_from(meta.num_rows()).unwrap_or(0),
        metadata,
    })
}

/// Whether a file holds the results it should.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The results of the expected configuration, complete.
    Valid,
    /// Unreadable, truncated, foreign or with the wrong number of rows.
    Bad(String),
    /// Complete results of another configuration, or of another results version.
    Superseded(String),
}

/// Judges `info` (or the reason it could not be read) as the `kind` file of `identity`.
pub fn judge(info: &Result<FileInfo, String>, identity: &Identity, kind: Kind) -> Verdict {
    let info = match info {
        Ok(info) => info,
        Err(why) => return Verdict::Bad(why.clone()),
    };
    let Some(version) = info.results_version() else {
        return Verdict::Bad("was not written by `tics sweep` (no tics.* provenance)".to_string());
    };
    if version != RESULTS_VERSION {
        return Verdict::Superseded(format!(
            "was written with results version {version}; this tics writes version {RESULTS_VERSION}"
        ));
    }
    if info.get("tics.sweep_name") != identity.sweep_name {
        return Verdict::Superseded(format!(
            "belongs to sweep `{}`",
            info.get("tics.sweep_name")
        ));
    }
    if info.get("tics.config") != identity.config {
        return Verdict::Superseded(format!(
            "holds another configuration ({})",
            difference(info.get("tics.config"), &identity.config)
        ));
    }
    if info.get("tics.stream_key") != identity.stream_key {
        return Verdict::Superseded(format!(
            "was simulated on other tables (stream key {}, now {}): the map changed",
            info.get("tics.stream_key"),
            identity.stream_key
        ));
    }
    if let Some(why) = range_mismatch(info, identity.part) {
        return Verdict::Bad(why);
    }
    if kind == Kind::Snapshots
        && info.get(crate::shell::dataset::SNAPSHOT_SPEC) != identity.snapshot
    {
        return Verdict::Superseded(format!(
            "holds snapshots made with {}, where the sweep now asks for {}",
            info.get(crate::shell::dataset::SNAPSHOT_SPEC),
            identity.snapshot
        ));
    }
    let expected = identity.rows(kind);
    if info.rows != expected {
        return Verdict::Bad(format!(
            "has {} rows where the configuration gives {expected}",
            info.rows
        ));
    }
    Verdict::Valid
}

/// Why a file's recorded session range is not the `part` its name gives (`None`: all
/// sessions of the configuration); `None` when it is.
pub(crate) fn range_mismatch(info: &FileInfo, part: Option<SessionRange>) -> Option<String> {
    let named = part.map_or_else(String::new, |r| r.to_string());
    let held = info.get(SESSIONS_RANGE);
    if held == named {
        return None;
    }
    let say = |range: &str| match range {
        "" => "all sessions".to_string(),
        range => format!("sessions {range}"),
    };
    Some(format!(
        "holds {} where its name says {}",
        say(held),
        say(&named)
    ))
}

/// How a recorded configuration differs from the expected one, parameter by parameter:
/// ``sessions` 20, now 21`; the whole recorded text when it is not a configuration.
fn difference(recorded: &str, expected: &str) -> String {
    let parse =
        |text: &str| serde_json::from_str::<serde_json::Map<String, serde_json::Value>>(text);
    let (Ok(recorded_map), Ok(expected_map)) = (parse(recorded), parse(expected)) else {
        return format!("recorded: {recorded}");
    };
    let null = serde_json::Value::Null;
    let changed: Vec<String> = expected_map
        .iter()
        .filter(|(k, v)| recorded_map.get(*k).unwrap_or(&null) != *v)
        .map(|(k, v)| format!("`{k}` {}, now {v}", recorded_map.get(k).unwrap_or(&null)))
        .collect();
    if changed.is_empty() {
        format!("recorded: {recorded}")
    } else {
        changed.join(", ")
    }
}

/// What a dataset file's name says: the configuration, and the part of its sessions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FileName {
    pub config_index: u32,
    /// `None`: the whole configuration.
    pub part: Option<SessionRange>,
}

impl FileName {
    /// Reads `config-0007.parquet` or `config-0007.part-000-250.parquet`; `None` for a name
    /// of another form (or a part whose range is empty).
    pub fn of(path: &Path) -> Option<FileName> {
        let name = path.file_name()?.to_str()?.strip_suffix(".parquet")?;
        let rest = name.strip_prefix("config-")?;
        let (index, part) = match rest.split_once(".part-") {
            None => (rest, None),
            Some((index, range)) => {
                let (a, b) = range.split_once('-')?;
                let range = SessionRange {
                    start: a.parse().ok()?,
                    end: b.parse().ok()?,
                };
                if range.is_empty() {
                    return None;
                }
                (index, Some(range))
            }
        };
        if index.is_empty() || !index.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        Some(FileName {
            config_index: index.parse().ok()?,
            part,
        })
    }
}

/// Whether `ranges` cover `0..sessions` exactly: every session once, no gap, no overlap.
pub fn tiles(ranges: &[SessionRange], sessions: u32) -> bool {
    let mut sorted = ranges.to_vec();
    sorted.sort_unstable();
    let mut next = 0;
    for r in sorted {
        if r.start != next {
            return false;
        }
        next = r.end;
    }
    next == sessions && sessions > 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn holding(range: &str) -> FileInfo {
        let mut metadata = HashMap::new();
        if !range.is_empty() {
            metadata.insert(SESSIONS_RANGE.to_string(), range.to_string());
        }
        FileInfo { rows: 0, metadata }
    }

    #[test]
    fn a_session_range_other_than_the_name_says_is_named_both_ways() {
        let part = Some(SessionRange { start: 0, end: 50 });
        assert_eq!(range_mismatch(&holding("0..50"), part), None);
        assert_eq!(range_mismatch(&holding(""), None), None);
        assert_eq!(
            range_mismatch(&holding("50..100"), part).as_deref(),
            Some("holds sessions 50..100 where its name says sessions 0..50")
        );
        assert_eq!(
            range_mismatch(&holding(""), part).as_deref(),
            Some("holds all sessions where its name says sessions 0..50")
        );
        assert_eq!(
            range_mismatch(&holding("0..50"), None).as_deref(),
            Some("holds sessions 0..50 where its name says all sessions")
        );
    }
}
