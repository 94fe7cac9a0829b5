//! `tics`: a batch simulator for the TICS interactive-learning framework
//! (Task model, Instruction model, Contingency model, Shaping), specified in `docs/SPEC.md`.
//!
//! The crate is a core without I/O under a thin shell, and the folders say which is which:
//!
//! * core — [`domain`], [`teacher`], [`learner`], [`config`], [`engine`] and [`measure`]: the
//!   crate `tics_core` (`src/core.rs`), re-exported here, compiled as a crate of its own for
//!   the build's sake (`Cargo.toml`'s release profile says why).
//! * [`shell`] — sweep files, the Parquet dataset, the report and the `tics` command line:
//!   everything that touches files, text or the user.
//!
//! ```
//! use tics::{config::Config, engine::{self, EngineKind, RunOptions}};
//! let config = Config { sessions: 4, episodes: 50, stable_episodes: 10, ..Config::default() };
//! let domain = config.build_domain(None).unwrap();
//! let experiment = engine::run(&config, &domain, &RunOptions::new(EngineKind::Batch)).unwrap();
//! assert_eq!(experiment.sessions.len(), 4);
//! ```

pub use tics_core::{config, domain, engine, error, lane, learner, measure, rng, teacher, Error};

pub mod shell;
