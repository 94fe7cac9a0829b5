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
//! Writing the files atomically and deciding which ones to trust is [`super::store`]'s job.

use std::mem::size_of;
use std::path::Path;
use std::sync::Arc;

use crate::config::{
    Column as ColumnKind, Config, Parameter, Relevance, Value, ValueKind, PARAMETERS,
};
use crate::domain::Domain;
use crate::engine::snapshot::{self, SessionSnapshot, SnapshotSpec};
use crate::engine::{Experiment, SessionEpisodes};
use crate::measure::CurveAccumulator;
use crate::shell::sweep::Point;
use crate::shell::table::{Column, DataType, Field, Schema, SchemaRef, Table};
use crate::Error;
use parquet::file::metadata::KeyValue;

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

/// The schema of `DIR/snapshots` (SPEC §5.1): long, one row per entry of a table, so that a
/// dataframe filters a table out by name and pivots it by `index` and `action`.
///
/// `table` is one of [`SNAPSHOT_TABLES`]; `index` is a learner state (`preference`,
/// `value`), a signal (`signal_preference`, `signal_value`, `meaning`) or an environment
/// state (`teacher`); `episode` is 0-based as in the episodes dataset, null for the rows that
/// hold for the whole session (`teacher`, `meaning`).
pub fn snapshots_schema() -> SchemaRef {
    let mut fields = config_fields();
    fields.extend(measure_parameters().map(parameter_field));
    fields.extend([
        Field::new("session", DataType::UInt32, false),
        Field::new("episode", DataType::UInt32, true),
        Field::new("table", DataType::Utf8, false),
        Field::new("index", DataType::UInt32, true),
        Field::new("action", DataType::UInt32, true),
        Field::new("value", DataType::Float64, true),
    ]);
    Arc::new(Schema::new(fields))
}

/// The tables of a snapshots file, in the order a session's rows give them.
pub const SNAPSHOT_TABLES: [&str; 7] = [
    "teacher",
    "meaning",
    "im_share",
    "preference",
    "value",
    "signal_preference",
    "signal_value",
];

/// The footer key of a snapshots file's [`SnapshotSpec::label`]: what it was made with.
pub const SNAPSHOT_SPEC: &str = "tics.snapshot";

/// The footer key of a snapshots file's grid (JSON), for tasks drawn on one ([`grid`]).
pub const SNAPSHOT_GRID: &str = "tics.grid";

/// The footer key of a snapshots file's action names (a JSON list).
pub const SNAPSHOT_ACTIONS: &str = "tics.actions";

/// The rows a snapshots file of `config` on `domain` has per snapshotted session: a
/// `teacher` row per state, a `meaning` row per signal (models with PU or RU), an `im_share`
/// row per episode, and each snapshot's tables entry by entry.
pub fn snapshot_rows_per_session(config: &Config, domain: &Domain, spec: &SnapshotSpec) -> u64 {
    let config = config.normalized();
    let tables: usize = snapshot::table_sizes(&config, domain).iter().sum();
    let meaning = if config.model.interprets() {
        snapshot::n_signals(&config, domain)
    } else {
        0
    };
    domain.n_states as u64
        + meaning as u64
        + u64::from(config.episodes)
        + (spec.episodes.len() * tables) as u64
}

/// The bytes the writer holds for one snapshotted session of `config` on `domain`: its rows,
/// listed before they are cut into row groups (the memory estimate's share of the shell).
pub fn snapshot_write_bytes(config: &Config, domain: &Domain, spec: &SnapshotSpec) -> u64 {
    snapshot_rows_per_session(config, domain, spec) * SnapshotRows::ROW_BYTES as u64
}

/// The snapshots of one configuration as batches of at most `rows_per_batch` rows, in
/// session order, made one at a time: a session's entries are listed once
/// ([`snapshot_write_bytes`]), and each batch's configuration columns only for its own rows.
pub fn snapshots_batches<'a>(
    point: &'a Point,
    domain: &'a Domain,
    snapshots: &'a [SessionSnapshot],
    rows_per_batch: usize,
) -> impl Iterator<Item = Result<Table, Error>> + 'a {
    let recorded = std::rc::Rc::new(point.recorded_config());
    let step = rows_per_batch.max(1);
    snapshots.iter().flat_map(move |s| {
        let rows = std::rc::Rc::new(snapshot_rows(&recorded, domain, s));
        let recorded = recorded.clone();
        let total = rows.table.len();
        (0..total.div_ceil(step)).map(move |c| {
            let range = c * step..((c + 1) * step).min(total);
            snapshot_batch(point, &recorded, s.session, &rows, range)
        })
    })
}

/// The last five columns of a snapshots file, filled row by row.
struct SnapshotRows {
    episode: Vec<Option<u32>>,
    table: Vec<&'static str>,
    index: Vec<Option<u32>>,
    action: Vec<Option<u32>>,
    value: Vec<Option<f64>>,
}

impl SnapshotRows {
    /// What one row takes in the five columns.
    const ROW_BYTES: usize =
        3 * size_of::<Option<u32>>() + size_of::<&'static str>() + size_of::<Option<f64>>();

    fn with_capacity(rows: usize) -> Self {
        SnapshotRows {
            episode: Vec::with_capacity(rows),
            table: Vec::with_capacity(rows),
            index: Vec::with_capacity(rows),
            action: Vec::with_capacity(rows),
            value: Vec::with_capacity(rows),
        }
    }

    fn push(
        &mut self,
        episode: Option<u32>,
        table: &'static str,
        index: Option<u32>,
        action: Option<u32>,
        value: Option<f64>,
    ) {
        self.episode.push(episode);
        self.table.push(table);
        self.index.push(index);
        self.action.push(action);
        self.value.push(value);
    }

    /// A table of `n` columns per row (`p`, `p_I`), entry by entry.
    fn matrix(&mut self, episode: u32, table: &'static str, values: &[f32], n: usize) {
        for (j, &x) in values.iter().enumerate() {
            let (row, column) = ((j / n) as u32, (j % n) as u32);
            self.push(
                Some(episode),
                table,
                Some(row),
                Some(column),
                Some(f64::from(x)),
            );
        }
    }

    /// A table of one value per row (`V`, `V_I`).
    fn vector(&mut self, episode: u32, table: &'static str, values: &[f32]) {
        for (j, &x) in values.iter().enumerate() {
            self.push(
                Some(episode),
                table,
                Some(j as u32),
                None,
                Some(f64::from(x)),
            );
        }
    }
}

/// The rows of one snapshotted session, in [`SNAPSHOT_TABLES`] order.
fn snapshot_rows(recorded: &Config, domain: &Domain, s: &SessionSnapshot) -> SnapshotRows {
    let n = domain.n_actions;
    let rows = domain.teacher.len()
        + s.signal_action.len()
        + s.im_steps.len()
        + s.tables
            .iter()
            .map(|t| t.p.len() + t.v.len() + t.p_signal.len() + t.v_signal.len())
            .sum::<usize>();
    // Exact: a session's rows are the largest thing the writer holds (SPEC §5.1).
    let mut r = SnapshotRows::with_capacity(rows);
    for (state, &a) in domain.teacher.iter().enumerate() {
        r.push(
            None,
            "teacher",
            Some(state as u32),
            Some(u32::from(a)),
            None,
        );
    }
    if recorded.model.interprets() {
        for (signal, &a) in s.signal_action.iter().enumerate() {
            r.push(
                None,
                "meaning",
                Some(signal as u32),
                Some(u32::from(a)),
                None,
            );
        }
    }
    for k in 0..s.im_steps.len() {
        r.push(Some(k as u32), "im_share", None, None, Some(s.im_share(k)));
    }
    for t in &s.tables {
        r.matrix(t.episode, "preference", &t.p, n);
        r.vector(t.episode, "value", &t.v);
        r.matrix(t.episode, "signal_preference", &t.p_signal, n);
        r.vector(t.episode, "signal_value", &t.v_signal);
    }
    r
}

/// Rows `range` of session `session`'s snapshot rows `r`, as a batch.
fn snapshot_batch(
    point: &Point,
    recorded: &Config,
    session: u32,
    r: &SnapshotRows,
    range: std::ops::Range<usize>,
) -> Result<Table, Error> {
    let rows = range.len();
    let mut columns = config_columns(point, rows);
    columns.extend(measure_parameters().map(|p| parameter_column(p, recorded, rows)));
    columns.push(Column::from_values(std::iter::repeat_n(session, rows)));
    columns.push(Column::from_options(
        r.episode[range.clone()].iter().copied(),
    ));
    columns.push(Column::from_values(r.table[range.clone()].iter().copied()));
    columns.push(Column::from_options(r.index[range.clone()].iter().copied()));
    columns.push(Column::from_options(
        r.action[range.clone()].iter().copied(),
    ));
    columns.push(Column::from_options(r.value[range].iter().copied()));
    Table::new(snapshots_schema(), columns).map_err(|e| table_error(Path::new(""), e))
}

/// A task drawn on a grid: its shape and each environment state's cell, `(row, column)`.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Grid {
    pub rows: u32,
    pub cols: u32,
    /// Per environment state, its cell.
    pub cells: Vec<(u32, u32)>,
    /// Cells that are no state (a maze's walls), for the picture.
    pub walls: Vec<(u32, u32)>,
    /// The states a step enters when it ends the episode with the domain's target (a maze's
    /// goal, FrozenLake's and CliffWalking's goal), and when it ends it in failure
    /// (FrozenLake's holes).
    pub goals: Vec<u32>,
    pub failures: Vec<u32>,
}

impl Grid {
    /// The grid with its goals and failures read from `domain`'s tables.
    fn marked(mut self, domain: &Domain) -> Grid {
        let entered = |want: &dyn Fn(crate::domain::Outcome) -> bool| {
            let mut states: Vec<u32> = domain
                .outcome
                .iter()
                .zip(&domain.next)
                .filter(|(&o, _)| want(o))
                .map(|(_, &to)| to)
                .collect();
            states.sort_unstable();
            states.dedup();
            states
        };
        self.goals = entered(&|o| o == domain.target);
        // An absorbing goal's own steps fail (a Gymnasium goal's, SPEC §10): it is a goal.
        let goals = self.goals.clone();
        self.failures = entered(&|o| o == crate::domain::Outcome::Failure);
        self.failures.retain(|s| goals.binary_search(s).is_err());
        self
    }
}

/// The grid `domain` lies on, when it lies on one: a maze's map (its free cells in reading
/// order are its states, SPEC §2.2), or a task file whose every state is named `rRcC` — as
/// the Gymnasium converter names FrozenLake's and CliffWalking's cells — read from the file
/// `task` (SPEC §10); `None` otherwise.
pub fn grid(domain: &Domain, task: Option<&Path>) -> Option<Grid> {
    if let Some(text) = domain.map_text() {
        let mut cells = Vec::new();
        let mut walls = Vec::new();
        let lines: Vec<&str> = text.lines().collect();
        for (r, line) in lines.iter().enumerate() {
            for (c, ch) in line.chars().enumerate() {
                if ch == '#' {
                    walls.push((r as u32, c as u32));
                } else {
                    cells.push((r as u32, c as u32));
                }
            }
        }
        let cols = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
        return (cells.len() == domain.n_states).then(|| {
            Grid {
                rows: lines.len() as u32,
                cols: cols as u32,
                cells,
                walls,
                goals: Vec::new(),
                failures: Vec::new(),
            }
            .marked(domain)
        });
    }
    let text = std::fs::read_to_string(task?).ok()?;
    let file: toml::Table = toml::from_str(&text).ok()?;
    let names = file.get("state-names")?.as_array()?;
    let cells = names
        .iter()
        .map(|name| cell_of(name.as_str()?))
        .collect::<Option<Vec<(u32, u32)>>>()?;
    if cells.len() != domain.n_states {
        return None;
    }
    let rows = cells.iter().map(|c| c.0 + 1).max()?;
    let cols = cells.iter().map(|c| c.1 + 1).max()?;
    let mut taken = vec![false; rows as usize * cols as usize];
    for &(r, c) in &cells {
        if std::mem::replace(&mut taken[(r * cols + c) as usize], true) {
            return None;
        }
    }
    let walls = (0..rows)
        .flat_map(|r| (0..cols).map(move |c| (r, c)))
        .filter(|&(r, c)| !taken[(r * cols + c) as usize])
        .collect();
    Some(
        Grid {
            rows,
            cols,
            cells,
            walls,
            goals: Vec::new(),
            failures: Vec::new(),
        }
        .marked(domain),
    )
}

/// `r3c11` as `(3, 11)`.
fn cell_of(name: &str) -> Option<(u32, u32)> {
    let rest = name.strip_prefix('r')?;
    let (row, col) = rest.split_once('c')?;
    let digits = |t: &str| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit());
    (digits(row) && digits(col)).then(|| Some((row.parse().ok()?, col.parse().ok()?)))?
}

/// The footer entries a snapshots file adds to the provenance: its spec, its action names
/// and, on a grid, the grid.
pub fn snapshot_metadata(
    spec: &SnapshotSpec,
    domain: &Domain,
    grid: Option<&Grid>,
) -> Vec<KeyValue> {
    let mut kv = vec![
        KeyValue::new(SNAPSHOT_SPEC.to_string(), spec.label()),
        KeyValue::new(
            SNAPSHOT_ACTIONS.to_string(),
            serde_json::to_string(&domain.action_names).unwrap_or_default(),
        ),
    ];
    if let Some(grid) = grid {
        kv.push(KeyValue::new(
            SNAPSHOT_GRID.to_string(),
            serde_json::to_string(grid).unwrap_or_default(),
        ));
    }
    kv
}

/// The snapshots of one configuration as one table, with the footer metadata a snapshots
/// file has ([`snapshot_metadata`]) and its configuration's index: what the Python module
/// hands over (`tics.run(snapshot_episodes=…)`).
pub fn snapshots_table(
    point: &Point,
    domain: &Domain,
    spec: &SnapshotSpec,
    snapshots: &[SessionSnapshot],
) -> Result<(Table, Vec<KeyValue>), Error> {
    let tables =
        snapshots_batches(point, domain, snapshots, usize::MAX).collect::<Result<Vec<_>, _>>()?;
    let grid = grid(domain, point.config.map.as_deref());
    let mut metadata = snapshot_metadata(spec, domain, grid.as_ref());
    metadata.push(KeyValue::new(
        "tics.config_index".to_string(),
        point.config_index.to_string(),
    ));
    let table =
        Table::concat(snapshots_schema(), &tables).map_err(|e| table_error(Path::new(""), e))?;
    Ok((table, metadata))
}
