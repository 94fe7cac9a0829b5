"""tables.py on the hand-checkable synthetic dataset (see synthetic.CONFIGS)."""

import random
import sys

import numpy as np
import polars as pl
import pytest

import tables
from conftest import ANALYSIS, run

# Worked by hand from synthetic.CONFIGS: e.g. ideal/sort4 has steps [10, 2, 3, 4, 1], so
# P90 = 4 + (10 - 4) * 0.6 = 7.60; feedback = steps // 2, instructions = steps // 3 + 1.
EXPECTED_P90 = """\
experiment,domain,criterion,decision,model,parameter,value,sessions,not_converged,percentile,steps,max_feedback,max_instructions,max_signals
ideal,sorting,sort4,arbitrate,FB+PU,,,5,0,90,7.60,5,4,9
ideal,sorting,sort5,arbitrate,FB+PU,,,5,2,90,8.60,4,4,8
ideal,maze,horizon,,RL,,,5,5,90,,,,
long,maze-simplified,horizon,,FB,episodes,30,2,0,90,56000.00,30000,20001,50001
long,maze-simplified,horizon,,FB,episodes,40,2,0,90,190.00,100,67,167
sparse,sorting,sort4,arbitrate,FB+PU,instruction_rate,1,3,0,90,5.80,3,3,6
sparse,sorting,sort5,arbitrate,FB+PU,instruction_rate,1,3,0,90,2.80,1,2,3
sparse,sorting,sort4,arbitrate,FB+PU,instruction_rate,0.5,3,1,90,11.80,6,5,11
sparse,sorting,sort5,arbitrate,FB+PU,instruction_rate,0.5,3,1,90,8.90,4,4,8
sparse,sorting,sort4,arbitrate,FB+PU,instruction_rate,0,3,3,90,,,,
sparse,sorting,sort5,arbitrate,FB+PU,instruction_rate,0,3,3,90,,,,
"""


@pytest.fixture(scope="module")
def sessions(synthetic_dataset):
    return tables.scan_sessions(synthetic_dataset.path).collect()


def csv_of(sessions, percentile):
    return tables.to_csv(tables.summary(sessions, percentile))


def steps_row(sessions, percentile, experiment="ideal", criterion="sort4"):
    row = [line for line in csv_of(sessions, percentile).splitlines()
           if line.startswith(f"{experiment},") and f",{criterion}," in line][0]
    return row.split(",")[10]


def test_csv_worked_by_hand(sessions):
    assert csv_of(sessions, 90) == EXPECTED_P90


@pytest.mark.parametrize("percentile, steps", [
    (0, "1.00"), (50, "3.00"), (90, "7.60"), (99, "9.76"), (99.5, "9.88"), (100, "10.00"),
])
def test_percentile_interpolates_linearly(sessions, percentile, steps):
    assert steps_row(sessions, percentile) == steps


def test_percentile_column_printed_like_value(sessions):
    assert csv_of(sessions, 99.5).splitlines()[1].split(",")[9] == "99.5"
    assert csv_of(sessions, 99).splitlines()[1].split(",")[9] == "99"


def test_percentile_agrees_with_numpy():
    rng = random.Random(3)
    rows = []
    for config in range(20):
        for session in range(rng.randint(1, 12)):
            rows.append(dict(experiment="e", config_index=config, session=session,
                             steps_to_convergence=rng.randint(0, 10**6)))
    frame = pl.DataFrame(rows).with_columns(
        criterion=pl.lit("sort4"), converged=pl.lit(True), domain=pl.lit("sorting"),
        decision=pl.lit("arbitrate"), model=pl.lit("FB"),
        feedback_to_convergence=pl.lit(0), instructions_total=pl.lit(0),
        **{p: pl.lit(1.0) for p in tables.PARAMETERS},
    )
    for percentile in (10, 50, 90, 99, 99.9):
        got = tables.summary(frame, percentile)["steps"].to_list()
        want = [np.percentile(g["steps_to_convergence"].to_numpy(), percentile)
                for _, g in frame.sort("config_index").group_by("config_index",
                                                                maintain_order=True)]
        assert got == pytest.approx(want, rel=1e-12)


def test_none_converged_gives_empty_cells(sessions):
    row = next(line for line in csv_of(sessions, 99).splitlines()
               if line.startswith("ideal,maze,"))
    assert row == "ideal,maze,horizon,,RL,,,5,5,99,,,,"


def test_parameter_is_first_swept_column(sessions):
    assert tables.swept_parameter(sessions) == {
        "ideal": "", "sparse": "instruction_rate", "long": "episodes",
    }
    # gamma comes after feedback_rate in the report's order, whichever varies more.
    two = pl.concat([
        sessions.filter(pl.col("experiment") == "ideal").with_columns(
            feedback_rate=pl.lit(r), gamma=pl.lit(g))
        for r, g in [(1.0, 0.5), (0.5, 0.7), (0.5, 0.9)]
    ])
    assert tables.swept_parameters(two) == {"ideal": ["feedback_rate", "gamma"]}
    assert tables.swept_parameter(two) == {"ideal": "feedback_rate"}


@pytest.mark.parametrize("x, text", [
    (1.0, "1"), (0.0, "0"), (0.3, "0.3"), (0.5, "0.5"), (99.5, "99.5"), (30, "30"),
    (0.1 + 0.2, "0.30000000000000004"), (1e-7, "0.0000001"), (1e20, "100000000000000000000"),
])
def test_value_formatted_like_rust_display(x, text):
    assert tables.format_value(x) == text


@pytest.mark.parametrize("x, text", [
    (503, "503"), (2476.3, "2476"), (9999.4, "9999"), (1e4, "1.0e4"), (25000, "2.5e4"),
    (52000, "5.2e4"), (123456, "1.2e5"),
])
def test_human_figures(x, text):
    assert tables.format_human(x) == text


def test_rows_sorted_by_experiment_config_criterion(sessions):
    table = tables.summary(sessions)
    assert table["experiment"].to_list() == sorted(table["experiment"].to_list())
    order = {c: i for i, c in enumerate(tables.CRITERIA)}
    keys = [(e, c, order[k]) for e, c, k in
            table.select("experiment", "config_index", "criterion").iter_rows()]
    assert keys == sorted(keys)
    assert table.filter(pl.col("experiment") == "ideal")["criterion"].to_list() == [
        "sort4", "sort5", "horizon"]


def test_percentile_out_of_range(sessions):
    with pytest.raises(ValueError):
        tables.summary(sessions, 101)


def test_markdown_layout(sessions):
    text = tables.to_markdown(tables.summary(sessions))
    assert "| domain | criterion | decision | model | 1 | 0.5 | 0 |" in text
    assert "| sorting | sort4 | arbitrate | FB+PU | 6 | 12 (1) | NA |" in text
    assert "| maze-simplified | horizon | - | FB | 6.0e4 | 199 |" in text
    assert "| maze | horizon | - | RL | NA | NA | NA |" in text
    assert text.index("## ideal") < text.index("## long") < text.index("## sparse")


def test_cli_prints_csv(synthetic_dataset):
    out = run(sys.executable, ANALYSIS / "tables.py", synthetic_dataset.path,
              "--format", "csv", "--percentile", "90")
    assert out == EXPECTED_P90
