//! `tics_core`: the core of the `tics` batch simulator for the TICS interactive-learning
//! framework (Task model, Instruction model, Contingency model, Shaping), specified in
//! `docs/SPEC.md`. It has no I/O; the `tics` crate (`src/lib.rs`) is its shell and re-exports
//! every module here, so that both are used as `tics::…`.
//!
//! * [`domain`] compiles a task to dense tables; [`teacher`] simulates the teacher, with the
//!   study's open questions as its variants (protocol, signals per action, teacher policy:
//!   SPEC §9, extending SPEC §2.3, §3 and §4.4); [`domain::robot`] is the study's robot
//!   experiment as a domain, whose learner sees a projection of the environment's state, and
//!   [`learner::q_robot`] its learner (SPEC §8).
//! * [`learner`] holds the four TICS components, small kernels generic over a [`lane::Lane`]
//!   type (plain `f32` or a SIMD vector); [`config`] is one experiment's parameters.
//! * [`engine`] steps sessions, one at a time ([`engine::reference`]) or many in lockstep
//!   ([`engine::batch`]); [`measure`] turns episodes into convergence measures, learning
//!   curves and percentiles.
//!
//! It is a crate of its own, with its sources beside the shell's, for the build: it compiles
//! in one codegen unit, so that the step's kernels are inlined into it, and beside the
//! shell's dependencies rather than after them (`Cargo.toml`'s release profile).
//!
//! ```
//! use tics_core::{config::Config, engine::{self, EngineKind, RunOptions}};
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
pub mod teacher;

pub use error::Error;
