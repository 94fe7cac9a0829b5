//! The snapshots dataset, `DIR/snapshots` (SPEC §5.1): the tables of the snapshotted sessions
//! at each chosen episode's end, long (a row per entry), with the grid and the action names
//! in the footer so that a picture can be drawn from the file alone; and the size of its rows,
//! which the memory estimate counts before a run starts.

use std::mem::size_of;
use std::path::Path;
use std::sync::Arc;

use crate::config::Config;
use crate::domain::Domain;
use crate::engine::snapshot::{self, SessionSnapshot, SnapshotSpec};
use crate::shell::sweep::Point;
use crate::shell::table::{Column, DataType, Field, Schema, SchemaRef, Table};
use crate::Error;

use super::{
    config_columns, config_fields, measure_parameters, parameter_column, parameter_field,
    table_error,
};
use parquet::file::metadata::KeyValue;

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
