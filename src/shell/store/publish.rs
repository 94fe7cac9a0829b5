//! Publishing a unit's results: its files in the order that keeps a directory readable at
//! every instant, each atomically ([`super::files`]).

use std::collections::HashSet;
use std::path::PathBuf;

use super::files::{write_parquet, write_parquet_batches, ROW_GROUP_ROWS};
use super::identity::{provenance, Identity};
use super::survey::Work;
use super::ResultsDir;
use crate::domain::Domain;
use crate::engine::Experiment;
use crate::shell::dataset::{self, Kind};
use crate::shell::sweep::Sweep;
use crate::Error;

impl ResultsDir {
    /// Writes the files of `unit` from its simulated `experiment`: the episodes (when its
    /// experiment records them), the snapshots (when it snapshots: its snapshotted sessions
    /// replayed, SPEC §5.1) and the curves first, the sessions file last, since that is
    /// what readers go by. A file in `keep` — valid already, left by a run killed between a
    /// unit's files — is not written again, so that a published file is never replaced.
    pub fn publish(
        &self,
        sweep: &Sweep,
        unit: Work,
        domain: &Domain,
        experiment: &Experiment,
        keep: &HashSet<PathBuf>,
    ) -> Result<(), Error> {
        let point = unit.point;
        let identity = Identity::of(sweep, point, domain).part(unit.part);
        let metadata = provenance(sweep, point, &identity, domain, experiment.wall_seconds);
        let path =
            |kind| Some(self.part_path(kind, point, unit.part)).filter(|p| !keep.contains(p));
        if point.record_episodes {
            if let Some(path) = path(Kind::Episodes) {
                let batches = dataset::episodes_batches(point, experiment, ROW_GROUP_ROWS);
                write_parquet_batches(
                    &path,
                    dataset::episodes_schema(),
                    batches,
                    metadata.clone(),
                )?;
            }
        }
        if let Some(spec) = &point.snapshot {
            if let Some(path) = path(Kind::Snapshots) {
                let range = unit
                    .part
                    .unwrap_or(crate::engine::SessionRange::all(point.config.sessions));
                let snapshots = crate::engine::snapshot::replay(
                    &point.config,
                    domain,
                    spec,
                    spec.sessions_among(range.start, range.end),
                );
                let grid = dataset::grid(domain, point.config.map.as_deref());
                let mut snapshot_metadata = metadata.clone();
                snapshot_metadata.extend(dataset::snapshot_metadata(spec, domain, grid.as_ref()));
                write_parquet_batches(
                    &path,
                    dataset::snapshots_schema(),
                    dataset::snapshots_batches(point, domain, &snapshots, ROW_GROUP_ROWS),
                    snapshot_metadata,
                )?;
            }
        }
        if let Some(path) = path(Kind::Curves) {
            let curves = dataset::curves_batch(point, experiment)?;
            let mut curves_metadata = metadata.clone();
            // Parts carry their histograms, so that their curves can be merged exactly.
            if unit.part.is_some() {
                curves_metadata.push(dataset::histogram_metadata(&experiment.curves));
            }
            write_parquet(&path, &[curves], curves_metadata)?;
        }
        if let Some(path) = path(Kind::Sessions) {
            let sessions = dataset::sessions_batch(point, domain, experiment)?;
            write_parquet(&path, &[sessions], metadata)?;
        }
        Ok(())
    }
}
