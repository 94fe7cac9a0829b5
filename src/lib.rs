//! `tics`: a batch simulator for the TICS interactive-learning framework
//! (Task model, Instruction model, Contingency model, Shaping), specified in `SPEC.md`.
//!
//! The crate is a core without I/O under a thin shell:
//!
//! * core — [`domain`] compiles a task to dense tables; [`teacher`] simulates the teacher;
//!   the four TICS components [`task_model`], [`contingency`], [`instruction`] and
//!   [`shaping`] are small kernels, the arithmetic ones generic over a [`lane::Lane`] type
//!   (plain `f32` or a SIMD vector); [`engine`] steps sessions, one at a time
//!   ([`engine::reference`]) or many in lockstep ([`engine::batch`]); [`metrics`] turns
//!   episodes into convergence measures and percentiles.
//! * shell — [`sweep`] expands sweep files to a grid of configurations, [`output`] writes
//!   their results as a Hive-partitioned Parquet dataset and [`report`] reads it back into
//!   the paper's tables; the `tics` binary owns the CLI, threads and progress bars.
//!
//! ```
//! use tics::{config::Config, engine::{self, EngineKind, RunOptions}};
//! let config = Config { sessions: 4, episodes: 50, stable_episodes: 10, ..Config::default() };
//! let domain = config.build_domain().unwrap();
//! let experiment = engine::run(&config, &domain, &RunOptions::new(EngineKind::Batch)).unwrap();
//! assert_eq!(experiment.sessions.len(), 4);
//! ```

pub mod config;
pub mod contingency;
pub mod domain;
pub mod engine;
pub mod error;
pub mod instruction;
pub mod lane;
pub mod metrics;
pub mod output;
pub mod report;
pub mod rng;
pub mod shaping;
pub mod sweep;
pub mod task_model;
pub mod teacher;

pub use error::Error;
