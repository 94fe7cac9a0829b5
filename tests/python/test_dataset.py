"""pyarrow, polars and DuckDB read the dataset with its `experiment` partition, the contract's
types and the right row counts; on the synthetic data and on the real `tics sweep` output."""

import json

import duckdb
import polars as pl
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest

import tables
from synthetic import CURVES_SCHEMA, INERT_UNLESS, SESSIONS_SCHEMA

SCHEMAS = {"sessions": SESSIONS_SCHEMA, "curves": CURVES_SCHEMA}
# Optional parameters (null when unset) and the measures of a session that did not converge.
NULLABLE = {"map", "horizon", "convergence_episode", "steps_to_convergence",
            "feedback_to_convergence"}
# The variants' parameters that the configuration's own choice can rule out (Config::uses):
# null unless the protocol is `ask`, unless there are several signals per action, unless the
# domain is robot-sorting, unless the learner is q-robot.
RULED_OUT = {"ask_below", "signal_choice", "representation", "q_rate", "shaping_rate", "ties"}
# Null where the domain names no undesired state, as sorting and the maze do.
UNDESIRED = {"undesired_states_visited", "undesired_steps"}
# Counted per step only under behaviour = on, null otherwise.
COUNTED = {"negative_feedback_total", "states_visited", "values_learned"}
# Parameters a model ignores are null (SPEC §6), and only those.
METADATA_KEYS = ["tics.version", "tics.sweep", "tics.sweep_name", "tics.seed", "tics.config",
                 "tics.wall_seconds"]
POLARS_TYPES = {
    pa.uint32(): pl.UInt32, pa.uint64(): pl.UInt64, pa.float64(): pl.Float64,
    pa.string(): pl.String, pa.bool_(): pl.Boolean,
}
DUCKDB_TYPES = {
    pa.uint32(): "UINTEGER", pa.uint64(): "UBIGINT", pa.float64(): "DOUBLE",
    pa.string(): "VARCHAR", pa.bool_(): "BOOLEAN",
}


def plain(t):
    """`domain` is dictionary-encoded; readers may hand it back as a dictionary or a string."""
    return t.value_type if pa.types.is_dictionary(t) else t


def read_pyarrow(dataset, table):
    return ds.dataset(dataset.path / table, format="parquet", partitioning="hive").to_table()


@pytest.mark.parametrize("table", ["sessions", "curves"])
def test_pyarrow_reads_partitions_and_types(dataset, table):
    data = read_pyarrow(dataset, table)
    assert data.schema.field("experiment").type == pa.string()
    for field in SCHEMAS[table]:
        assert plain(data.schema.field(field.name).type) == plain(field.type), field.name
    counts = data.group_by("experiment").aggregate([([], "count_all")]).to_pylist()
    assert {r["experiment"]: r["count_all"] for r in counts} == getattr(dataset, f"{table}_rows")


def test_sessions_nulls_where_not_converged(dataset):
    data = pl.from_arrow(read_pyarrow(dataset, "sessions"))
    for column in data.columns:
        if column in INERT_UNLESS:
            uses = data["model"].map_elements(
                lambda m, needs=INERT_UNLESS[column]: any(p in m.split("+") for p in needs),
                return_dtype=pl.Boolean)
            assert (data[column].is_null() == ~uses).all(), column
        elif column in UNDESIRED:
            assert data[column].is_null().all(), column
        elif column in COUNTED:
            assert (data[column].is_null() == (data["behaviour"] == "off")).all(), column
        elif column not in NULLABLE | RULED_OUT:
            assert data[column].null_count() == 0, column
    for column in NULLABLE - {"map", "horizon"}:
        assert (data[column].is_null() == ~data["converged"]).all(), column
    asks = data["protocol"].fill_null("") == "ask"
    assert (data["ask_below"].is_null() == ~asks).all()
    several = data["signals_per_action"].fill_null(1) > 1
    assert (data["signal_choice"].is_null() == ~several).all()
    robot = data["domain"].cast(pl.String) == "robot-sorting"
    assert (data["representation"].is_null() == ~robot).all()
    q_robot = data["learner"] == "q-robot"
    for column in ["q_rate", "ties"]:
        assert (data[column].is_null() == ~q_robot).all(), column


def test_curves_cover_every_episode(dataset):
    data = tables.scan_curves(dataset.path).collect()
    per_config = data.group_by("experiment", "config_index").agg(
        pl.len(), pl.col("episodes").first(), pl.col("episode").min().alias("first"),
        pl.col("episode").max().alias("last"))
    assert (per_config["len"] == per_config["episodes"]).all()
    assert (per_config["first"] == 0).all()
    assert (per_config["last"] == per_config["episodes"] - 1).all()


@pytest.mark.parametrize("table", ["sessions", "curves"])
def test_polars_reads_partitions_and_types(dataset, table):
    data = tables.scan(dataset.path, table).collect()
    for field in SCHEMAS[table]:
        assert data.schema[field.name] == POLARS_TYPES[plain(field.type)], field.name
    counts = data.group_by("experiment").len()
    assert dict(counts.iter_rows()) == getattr(dataset, f"{table}_rows")


@pytest.mark.parametrize("table", ["sessions", "curves"])
def test_duckdb_reads_partitions_and_types(dataset, table):
    source = f"read_parquet('{dataset.path}/{table}/*/*.parquet', hive_partitioning = true)"
    types = {row[0]: row[1] for row in duckdb.sql(f"DESCRIBE SELECT * FROM {source}").fetchall()}
    assert types["experiment"] == "VARCHAR"
    for field in SCHEMAS[table]:
        assert types[field.name] == DUCKDB_TYPES[plain(field.type)], field.name
    counts = duckdb.sql(f"SELECT experiment, count(*) FROM {source} GROUP BY experiment")
    assert dict(counts.fetchall()) == getattr(dataset, f"{table}_rows")


def test_duckdb_quantile_cont_matches_tables(dataset):
    rows = duckdb.sql(f"""
        SELECT experiment, config_index, criterion,
               quantile_cont(steps_to_convergence, 0.9) FILTER (WHERE converged) AS steps
        FROM read_parquet('{dataset.path}/sessions/*/*.parquet', hive_partitioning = true)
        GROUP BY ALL
    """).pl()
    ours = tables.summary(tables.scan_sessions(dataset.path), 90)
    joined = ours.join(rows, on=["experiment", "config_index", "criterion"], suffix="_duckdb")
    assert joined.height == ours.height == rows.height
    for ours_steps, duckdb_steps in joined.select("steps", "steps_duckdb").iter_rows():
        if ours_steps is None:
            assert duckdb_steps is None
        else:
            assert ours_steps == pytest.approx(duckdb_steps, rel=1e-12)


@pytest.mark.parametrize("table", ["sessions", "curves"])
def test_provenance_metadata(dataset, table):
    files = sorted((dataset.path / table).glob("experiment=*/config-*.parquet"))
    assert files
    for file in files:
        meta = {k.decode(): v.decode() for k, v in pq.read_schema(file).metadata.items()}
        for key in METADATA_KEYS:
            assert key in meta, (file, key)
        assert meta["tics.sweep_name"] == dataset.sweep_name
        assert meta["tics.seed"] == dataset.seed
        json.loads(meta["tics.config"])
        float(meta["tics.wall_seconds"])
        assert pq.ParquetFile(file).metadata.row_group(0).column(0).compression == "ZSTD"
