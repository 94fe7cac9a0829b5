//! The shell's half of knowing a run's memory before it starts: the machine's available
//! memory, compared with the core's estimate ([`crate::engine::memory`]).

use anyhow::Context;

use crate::engine::{memory, EngineKind, Job};
use crate::shell::dataset;

/// Refuses `jobs` when their estimated peak memory exceeds what the machine has available;
/// where that cannot be read (no `/proc/meminfo`), nothing is refused.
pub fn ensure_fits(jobs: &[Job], engine: EngineKind, threads: usize) -> anyhow::Result<()> {
    let Some(available) = available() else {
        return Ok(());
    };
    let mut estimate = memory::estimate(jobs, engine, threads);
    // The shell's share of a snapshot: one session's rows, listed before they are written.
    estimate.snapshots += jobs
        .iter()
        .filter_map(|j| {
            Some(dataset::snapshot_write_bytes(
                j.config,
                j.domain,
                j.snapshot?,
            ))
        })
        .max()
        .unwrap_or(0);
    estimate
        .check(available)
        .context("checking the memory the run needs against MemAvailable in /proc/meminfo")
}

/// `MemAvailable` of `/proc/meminfo`, in bytes: what the kernel can give without swapping.
fn available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut words = line.split_whitespace().skip(1);
    let value: u64 = words.next()?.parse().ok()?;
    match words.next() {
        Some("kB") => value.checked_mul(1024),
        _ => None,
    }
}
