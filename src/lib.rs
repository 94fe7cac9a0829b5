//! `tics`: a batch simulator for the TICS interactive-learning framework
//! (Task model, Instruction model, Contingency model, Shaping), specified in `docs/SPEC.md`.
//!
//! The crate is a core without I/O under a thin shell, and the folders say which is which:
//!
//! * core — [`domain`] compiles a task to dense tables; [`teacher`] simulates the teacher,
//!   with the study's open questions as its variants (protocol, signals per action, teacher
//!   policy: SPEC §9, extending SPEC §2.3, §3 and §4.4);
//!   [`domain::robot`] is the study's robot experiment as a domain, whose learner sees a
//!   projection of the environment's state, and [`learner::q_robot`] its learner (issue
//!   12 §1, documented there in SPEC's style);
//!   [`learner`] holds the four TICS components, small kernels generic over a [`lane::Lane`]
//!   type (plain `f32` or a SIMD vector); [`config`] is one experiment's parameters;
//!   [`engine`] steps sessions, one at a time ([`engine::reference`]) or many in lockstep
//!   ([`engine::batch`]); [`measure`] turns episodes into convergence measures, learning
//!   curves and percentiles.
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

pub mod config;
pub mod domain;
pub mod engine;
pub mod error;
pub mod lane;
pub mod learner;
pub mod measure;
pub mod rng;
pub mod shell;
pub mod teacher;

pub use error::Error;
