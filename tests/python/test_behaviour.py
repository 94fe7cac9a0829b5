"""`tics report --behaviour --format csv` against the sessions dataset read with pyarrow: each
configuration's mean, median and percentile of every measure of what the sessions did,
computed here from the rows with numpy, equal the binary's."""

import csv
import io

import numpy as np
import pyarrow.dataset as ds
import pytest

from conftest import run

COLUMNS = {
    "steps": "steps_total",
    "feedback": "feedback_total",
    "negative feedback": "negative_feedback_total",
    "instructions": "instructions_total",
    "states visited": "states_visited",
    "undesired states visited": "undesired_states_visited",
    "steps in undesired states": "undesired_steps",
    "values learned": "values_learned",
}


@pytest.mark.parametrize("percentile", ["99", "90"])
def test_behaviour_csv_equals_the_rows(tics, tics_dataset, percentile):
    text = run(tics, "report", tics_dataset.path, "--behaviour", "--format", "csv",
               "--percentile", percentile)
    rows = list(csv.DictReader(io.StringIO(text)))
    table = ds.dataset(tics_dataset.path / "sessions", format="parquet",
                       partitioning="hive").to_table()
    frame = table.to_pandas()
    configs = frame.groupby(["experiment", "config_index"])
    assert len(rows) == configs.ngroups * len(COLUMNS)
    for row in rows:
        group = configs.get_group((row["experiment"], int(row["config_index"])))
        # A session's measures repeat on each of its criterion rows: one row per session.
        first = group[group["criterion"] == group["criterion"].iloc[0]]
        values = first[COLUMNS[row["measure"]]].dropna().to_numpy(dtype=float)
        assert int(row["sessions"]) == len(values)
        if len(values) == 0:
            assert row["mean"] == row["p50"] == row[f"p{percentile}"] == ""
            continue
        assert float(row["mean"]) == pytest.approx(values.mean(), rel=1e-12)
        assert float(row["p50"]) == pytest.approx(np.percentile(values, 50), rel=1e-12)
        assert float(row[f"p{percentile}"]) == pytest.approx(
            np.percentile(values, float(percentile)), rel=1e-12)
    # Sorting and the maze name no undesired state; the per-step counts are there only where
    # the experiment asked for them (behaviour = "on": `ideal`, not `sparse`).
    undesired = {"undesired states visited", "steps in undesired states"}
    counted = {"negative feedback", "states visited", "values learned"}
    for experiment, off in [("ideal", set()), ("sparse", counted)]:
        measured = {row["measure"] for row in rows
                    if row["experiment"] == experiment and row["mean"] != ""}
        assert measured == set(COLUMNS) - undesired - off, experiment
