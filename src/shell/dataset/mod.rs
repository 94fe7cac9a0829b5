//! The sweep dataset: one results directory per sweep, Parquet files per configuration
//! (SPEC §5 measures; the columns are documented in `analysis/README.md`, "The dataset").
//!
//! ```text
//! DIR/sweep.toml                                        the sweep's text: who owns DIR
//! DIR/sessions/experiment=NAME/config-0007.parquet      a row per (session, criterion)
//! DIR/curves/experiment=NAME/config-0007.parquet        a row per episode
//! DIR/episodes/experiment=NAME/config-0007.parquet      a row per (session, episode), when
//!                                                       the experiment records episodes
//! DIR/snapshots/experiment=NAME/config-0007.parquet     a row per entry of the snapshotted
//!                                                       sessions' tables (SPEC §5.1), when
//!                                                       the experiment snapshots them
//! ```
//!
//! The layout is Hive-partitioned: the `experiment` column comes from the path and is not
//! stored in the files, so polars, pyarrow and DuckDB read `DIR/sessions` as one table.
//!
//! The snapshots' rows, grid and footer are [`snapshots`]. Writing the files atomically and
//! deciding which ones to trust is [`super::store`]'s job.

use std::path::Path;
use std::sync::Arc;

use crate::config::{
    Column as ColumnKind, Config, Parameter, Relevance, Value, ValueKind, PARAMETERS,
};
use crate::domain::Domain;
use crate::engine::{Experiment, SessionEpisodes};
use crate::measure::CurveAccumulator;
use crate::shell::sweep::Point;
use crate::shell::table::{Column, DataType, Field, Schema, SchemaRef, Table};
use crate::Error;
use parquet::file::metadata::KeyValue;

mod snapshots;
pub use snapshots::{
    grid, snapshot_metadata, snapshot_rows_per_session, snapshot_write_bytes, snapshots_batches,
    snapshots_schema, snapshots_table, Grid, SNAPSHOT_ACTIONS, SNAPSHOT_GRID, SNAPSHOT_SPEC,
    SNAPSHOT_TABLES,
};

/// The parameters of the configuration columns both datasets start with, after
/// `config_index`: the table's [`Column::Config`] parameters grouped by [`ValueKind`] — texts,
/// floats, counts, the seed — each group in table order.
pub fn config_parameters() -> Vec<&'static Parameter> {
    let mut parameters: Vec<&Parameter> = PARAMETERS
        .iter()
        .filter(|p| p.column == ColumnKind::Config)
        .collect();
    parameters.sort_by_key(|p| p.kind);
    parameters
}

/// The parameters each dataset writes beside its measures ([`Column::Measures`]), in table
/// order.
fn measure_parameters() -> impl Iterator<Item = &'static Parameter> {
    PARAMETERS
        .iter()
        .filter(|p| p.column == ColumnKind::Measures)
}

/// The type of a parameter's column.
pub fn data_type(kind: ValueKind) -> DataType {
    match kind {
        ValueKind::Text => DataType::Utf8,
        ValueKind::Float => DataType::Float64,
        ValueKind::Int => DataType::UInt32,
        ValueKind::Seed => DataType::UInt64,
    }
}

/// A parameter's column, named as its field; nullable when the configuration may leave it
/// unset, or when some model ignores it (null in that model's rows, SPEC §6).
fn parameter_field(p: &Parameter) -> Field {
    let nullable = p.optional || p.relevance != Relevance::Always;
    Field::new(p.field, data_type(p.kind), nullable)
}

/// The configuration columns both datasets start with, `config_index` … `seed`.
fn config_fields() -> Vec<Field> {
    let mut fields = vec![Field::new("config_index", DataType::UInt32, false)];
    fields.extend(config_parameters().into_iter().map(parameter_field));
    fields
}

/// The schema of `DIR/sessions`: one row per (session, criterion).
pub fn sessions_schema() -> SchemaRef {
    let mut fields = config_fields();
    fields.extend([
        Field::new("session", DataType::UInt32, false),
        Field::new("criterion", DataType::Utf8, false),
        Field::new("converged", DataType::Boolean, false),
    ]);
    fields.extend(measure_parameters().map(parameter_field));
    fields.extend([
        Field::new("convergence_episode", DataType::UInt32, true),
        Field::new("steps_to_convergence", DataType::UInt64, true),
        Field::new("feedback_to_convergence", DataType::UInt64, true),
        Field::new("instructions_total", DataType::UInt64, false),
        Field::new("feedback_total", DataType::UInt64, false),
        Field::new("steps_total", DataType::UInt64, false),
        Field::new("episodes_cut", DataType::UInt32, false),
        Field::new("diverged", DataType::Boolean, false),
        Field::new("negative_feedback_total", DataType::UInt64, true),
        Field::new("states_visited", DataType::UInt32, true),
        Field::new("undesired_states_visited", DataType::UInt32, true),
        Field::new("undesired_steps", DataType::UInt64, true),
        Field::new("values_learned", DataType::UInt32, true),
    ]);
    Arc::new(Schema::new(fields))
}

/// The schema of `DIR/curves`: one row per episode.
///
/// The configuration's `sessions` column is also the number of sessions behind each
/// episode's statistics (every session runs every episode), so it is not repeated.
pub fn curves_schema() -> SchemaRef {
    let mut fields = config_fields();
    fields.extend(measure_parameters().map(parameter_field));
    fields.push(Field::new("episode", DataType::UInt32, false));
    for name in [
        "steps_median",
        "steps_min",
        "steps_max",
        "steps_p10",
        "steps_p90",
        "steps_mean",
        "feedback_mean",
        "instructions_mean",
    ] {
        fields.push(Field::new(name, DataType::Float64, false));
    }
    Arc::new(Schema::new(fields))
}

/// The schema of `DIR/episodes`: one row per (session, episode), SPEC §5's per-episode
/// measures.
pub fn episodes_schema() -> SchemaRef {
    let mut fields = config_fields();
    fields.extend(measure_parameters().map(parameter_field));
    fields.extend([
        Field::new("session", DataType::UInt32, false),
        Field::new("episode", DataType::UInt32, false),
        Field::new("steps", DataType::UInt32, false),
        Field::new("outcome", DataType::Utf8, false),
        Field::new("return", DataType::Float64, false),
        Field::new("feedback", DataType::UInt32, false),
        Field::new("instructions", DataType::UInt32, false),
    ]);
    Arc::new(Schema::new(fields))
}

/// The configuration columns for `rows` rows: `config_index`, then the recorded configuration
/// ([`Point::recorded_config`]), null where its model ignores a parameter.
fn config_columns(point: &Point, rows: usize) -> Vec<Column> {
    let config = point.recorded_config();
    let mut columns = vec![Column::from_values(std::iter::repeat_n(
        point.config_index,
        rows,
    ))];
    columns.extend(
        config_parameters()
            .into_iter()
            .map(|p| parameter_column(p, &config, rows)),
    );
    columns
}

/// The column of parameter `p` in `config`, `rows` times its value: null when the model ignores
/// it or the configuration leaves it unset.
fn parameter_column(p: &Parameter, config: &Config, rows: usize) -> Column {
    let value = config.uses(p.relevance).then(|| p.get(config)).flatten();
    use std::iter::repeat_n as repeat;
    match (p.kind, value) {
        (ValueKind::Text, Some(Value::Text(text))) => {
            Column::from_values(repeat(text.as_str(), rows))
        }
        (ValueKind::Float, Some(Value::Float(x))) => Column::from_values(repeat(x, rows)),
        (ValueKind::Int, Some(Value::Int(x))) => Column::from_values(repeat(x, rows)),
        (ValueKind::Seed, Some(Value::Seed(x))) => Column::from_values(repeat(x, rows)),
        (ValueKind::Text, _) => Column::from_options(repeat(None::<&str>, rows)),
        (ValueKind::Float, _) => Column::from_options(repeat(None::<f64>, rows)),
        (ValueKind::Int, _) => Column::from_options(repeat(None::<u32>, rows)),
        (ValueKind::Seed, _) => Column::from_options(repeat(None::<u64>, rows)),
    }
}

pub(super) fn table_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::dataset(path, format!("cannot build the Parquet data: {e}"))
}

/// The sessions table of one configuration: sessions in order, criteria in the domain's
/// order within each session.
pub fn sessions_batch(
    point: &Point,
    domain: &Domain,
    experiment: &Experiment,
) -> Result<Table, Error> {
    let criteria = &domain.criteria;
    let rows = experiment.sessions.len() * criteria.len();
    let mut columns = config_columns(point, rows);
    let each = |f: &dyn Fn(&crate::measure::SessionResult, usize) -> Option<u64>| {
        experiment
            .sessions
            .iter()
            .flat_map(|s| (0..criteria.len()).map(move |c| (s, c)))
            .map(|(s, c)| f(s, c))
            .collect::<Vec<_>>()
    };
    let u32s =
        |v: Vec<Option<u64>>| Column::from_options(v.into_iter().map(|x| x.map(|x| x as u32)));
    let u64s = |v: Vec<Option<u64>>| Column::from_options(v);
    columns.push(u32s(each(&|s, _| Some(u64::from(s.session)))));
    columns.push(Column::from_values(
        experiment
            .sessions
            .iter()
            .flat_map(|_| criteria.iter().map(|c| c.name.as_str())),
    ));
    columns.push(Column::from_values(
        each(&|s, c| Some(u64::from(s.convergence[c].is_some())))
            .into_iter()
            .map(|x| x == Some(1)),
    ));
    let recorded = point.recorded_config();
    columns.extend(measure_parameters().map(|p| parameter_column(p, &recorded, rows)));
    columns.push(u32s(each(&|s, c| {
        s.convergence[c].map(|k| u64::from(k.episode))
    })));
    columns.push(u64s(each(&|s, c| s.convergence[c].map(|k| k.steps))));
    columns.push(u64s(each(&|s, c| s.convergence[c].map(|k| k.feedback))));
    columns.push(u64s(each(&|s, _| Some(s.instructions_total))));
    columns.push(u64s(each(&|s, _| Some(s.feedback_total))));
    columns.push(u64s(each(&|s, _| Some(s.steps_total))));
    columns.push(u32s(each(&|s, _| Some(u64::from(s.episodes_cut)))));
    columns.push(Column::from_values(
        experiment
            .sessions
            .iter()
            .flat_map(|s| criteria.iter().map(|_| s.diverged)),
    ));
    columns.push(u64s(each(&|s, _| s.behaviour.negative_feedback_total)));
    columns.push(u32s(each(&|s, _| {
        s.behaviour.states_visited.map(u64::from)
    })));
    columns.push(u32s(each(&|s, _| {
        s.behaviour.undesired_states_visited.map(u64::from)
    })));
    columns.push(u64s(each(&|s, _| s.behaviour.undesired_steps)));
    columns.push(u32s(each(&|s, _| {
        s.behaviour.values_learned.map(u64::from)
    })));
    Table::new(sessions_schema(), columns).map_err(|e| table_error(Path::new(""), e))
}

/// The footer key under which a part's curves file keeps its per-episode histograms
/// ([`CurveAccumulator::encode`]), so that parts merge into the whole run's curves.
pub const CURVE_HISTOGRAM: &str = "tics.curve_histogram";

/// A part's curves as footer metadata ([`CURVE_HISTOGRAM`]).
pub fn histogram_metadata(curves: &CurveAccumulator) -> KeyValue {
    KeyValue::new(CURVE_HISTOGRAM.to_string(), curves.encode())
}

/// The learning curves of one configuration, one row per episode.
pub fn curves_batch(point: &Point, experiment: &Experiment) -> Result<Table, Error> {
    curves_batch_of(point, &experiment.curves)
}

/// The rows of `accumulator`'s curves.
fn curves_batch_of(point: &Point, accumulator: &CurveAccumulator) -> Result<Table, Error> {
    let curves = accumulator.curves();
    let rows = curves.len();
    let mut columns = config_columns(point, rows);
    let recorded = point.recorded_config();
    columns.extend(measure_parameters().map(|p| parameter_column(p, &recorded, rows)));
    columns.push(Column::from_values(curves.iter().map(|c| c.episode)));
    columns.extend(curve_statistics(&curves));
    Table::new(curves_schema(), columns).map_err(|e| table_error(Path::new(""), e))
}

/// The statistics columns of a curves file, the last [`CURVE_STATISTICS`] of
/// [`curves_schema`], from `curves` (one point per episode).
pub fn curve_statistics(curves: &[crate::measure::CurvePoint]) -> Vec<Column> {
    let stats: [fn(&crate::measure::CurvePoint) -> f64; CURVE_STATISTICS] = [
        |c| c.median,
        |c| c.min,
        |c| c.max,
        |c| c.p10,
        |c| c.p90,
        |c| c.mean,
        |c| c.mean_feedback,
        |c| c.mean_instructions,
    ];
    stats
        .into_iter()
        .map(|stat| Column::from_values(curves.iter().map(stat)))
        .collect()
}

/// How many statistics a curves file has per episode.
pub const CURVE_STATISTICS: usize = 8;

/// The episodes of one configuration, one row per (session, episode) in that order, as
/// tables (batches of rows) of whole sessions of about `rows_per_batch` rows each, made one at a time, so
/// that writing 10^6 rows never holds a second copy of them.
pub fn episodes_batches<'a>(
    point: &'a Point,
    experiment: &'a Experiment,
    rows_per_batch: usize,
) -> impl Iterator<Item = Result<Table, Error>> + 'a {
    let episodes = experiment.episodes.first().map_or(1, SessionEpisodes::len);
    let sessions_per_batch = (rows_per_batch / episodes.max(1)).max(1);
    let recorded = point.recorded_config();
    experiment
        .episodes
        .chunks(sessions_per_batch)
        .map(move |sessions| episodes_batch(point, &recorded, sessions))
}

/// The rows of `sessions`, episodes in order within each.
fn episodes_batch(
    point: &Point,
    recorded: &Config,
    sessions: &[SessionEpisodes],
) -> Result<Table, Error> {
    let rows = sessions.iter().map(SessionEpisodes::len).sum();
    let mut columns = config_columns(point, rows);
    columns.extend(measure_parameters().map(|p| parameter_column(p, recorded, rows)));
    let u32s = |column: fn(&SessionEpisodes) -> &[u32]| {
        Column::from_values(sessions.iter().flat_map(|s| column(s).iter().copied()))
    };
    columns.push(Column::from_values(
        sessions
            .iter()
            .flat_map(|s| std::iter::repeat_n(s.session, s.len())),
    ));
    columns.push(Column::from_values(
        sessions.iter().flat_map(|s| 0..s.len() as u32),
    ));
    columns.push(u32s(|s| &s.steps));
    columns.push(Column::from_values(
        sessions
            .iter()
            .flat_map(|s| s.outcome.iter().map(|o| o.name())),
    ));
    columns.push(Column::from_values(
        sessions.iter().flat_map(|s| s.return_.iter().copied()),
    ));
    columns.push(u32s(|s| &s.feedback));
    columns.push(u32s(|s| &s.instructions));
    Table::new(episodes_schema(), columns).map_err(|e| table_error(Path::new(""), e))
}

/// Which of a configuration's files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// `DIR/sessions`: a row per (session, criterion).
    Sessions,
    /// `DIR/curves`: a row per episode.
    Curves,
    /// `DIR/episodes`: a row per (session, episode), only for experiments that record them.
    Episodes,
    /// `DIR/snapshots`: a row per entry of the snapshotted sessions' tables, only for
    /// experiments that snapshot them (SPEC §5.1).
    Snapshots,
}

impl Kind {
    /// The files every configuration has.
    pub const BOTH: [Kind; 2] = [Kind::Sessions, Kind::Curves];

    pub const ALL: [Kind; 4] = [
        Kind::Sessions,
        Kind::Curves,
        Kind::Episodes,
        Kind::Snapshots,
    ];

    /// The files `point` has: the episodes too when its experiment records them, the
    /// snapshots when it snapshots.
    pub fn of(point: &Point) -> &'static [Kind] {
        match (point.record_episodes, point.snapshot.is_some()) {
            (false, false) => &Kind::BOTH,
            (true, false) => &[Kind::Sessions, Kind::Curves, Kind::Episodes],
            (false, true) => &[Kind::Sessions, Kind::Curves, Kind::Snapshots],
            (true, true) => &Kind::ALL,
        }
    }

    /// The dataset's directory under the results directory.
    pub fn dir(self) -> &'static str {
        match self {
            Kind::Sessions => "sessions",
            Kind::Curves => "curves",
            Kind::Episodes => "episodes",
            Kind::Snapshots => "snapshots",
        }
    }

    pub fn schema(self) -> SchemaRef {
        match self {
            Kind::Sessions => sessions_schema(),
            Kind::Curves => curves_schema(),
            Kind::Episodes => episodes_schema(),
            Kind::Snapshots => snapshots_schema(),
        }
    }
}
