"""tables.py against the real binary: its CSV equals `tics report --format csv` byte for byte
on a dataset written by `tics sweep`."""

import sys

import pytest

from conftest import ANALYSIS, run


@pytest.mark.parametrize("percentile", [None, "90", "99.5", "50"])
def test_csv_equals_tics_report(tics, tics_dataset, percentile):
    option = [] if percentile is None else ["--percentile", percentile]
    ours = run(sys.executable, ANALYSIS / "tables.py", tics_dataset.path, "--format", "csv",
               *option)
    theirs = run(tics, "report", tics_dataset.path, "--format", "csv", *option)
    assert ours.splitlines()[0] == theirs.splitlines()[0]
    assert ours == theirs


def test_report_covers_every_configuration(tics_dataset):
    lines = run(sys.executable, ANALYSIS / "tables.py", tics_dataset.path,
                "--format", "csv").splitlines()
    # ideal: 2 sorting configurations x 2 criteria + 2 maze x 1; sparse: 3 sorting x 2.
    assert len(lines) == 1 + 6 + 6
    assert sorted({line.split(",")[5] for line in lines[1:]}) == ["", "instruction_rate"]


def test_markdown_on_real_dataset(tics_dataset):
    text = run(sys.executable, ANALYSIS / "tables.py", tics_dataset.path, "--format", "markdown")
    assert "## ideal" in text and "## sparse — instruction_rate" in text
    assert "| domain | criterion | decision | model | 1 | 0.5 | 0 |" in text
