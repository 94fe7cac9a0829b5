//! Measures (SPEC §5): convergence per session, what a session did on its way (the robot
//! experiment's counts), learning curves per episode, and summaries over an experiment's
//! sessions. Everything is computed online, so memory is bounded by the
//! sessions in flight, not by sessions × episodes.

pub mod behaviour;
pub mod compare;
pub mod convergence;
pub mod curves;
pub mod interval;
pub mod summary;

pub use behaviour::{Behaviour, BehaviourMeasure, BehaviourSample, MEASURES};
pub use convergence::{
    Convergence, EpisodeRecord, Measure, SessionRecorder, SessionResult, Tracker,
};
pub use curves::{CurveAccumulator, CurvePoint, CURVE_RELATIVE_ERROR, EXACT_STEPS};
pub use interval::{
    bootstrap, iqm, percentile_interval, wilson, CriterionIntervals, Interval, RESAMPLES,
};
pub use summary::{
    paper_cell, percentile, samples, summarize, Converged, CriterionSample, CriterionSummary,
    SampleBuilder,
};
