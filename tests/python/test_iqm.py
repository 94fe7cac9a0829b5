"""The report's IQM is rliable's: `scipy.stats.trim_mean(x, 0.25)` of the converged sessions'
steps to convergence, whatever their count.

A real `tics sweep` gives cells of 5 to 16 sessions with sparse instructions, long enough
that most sessions converge, after many different numbers of steps, so that the converged
counts take every residue modulo 4; `tics report --ci 95 --format csv` prints each
cell's IQM (2 decimals), which must be scipy's on the sessions the dataset holds.
"""

import csv
import io

import pyarrow.dataset as ds
import pytest
from scipy import stats

from conftest import run

SIZES = range(5, 17)
SWEEP = """\
name = "iqm"
seed = 3
[defaults]
domain = "sorting"
model = "FB+PU"
episodes = 100
stable-episodes = 3
max-steps = 60
instruction-rate = 0.5
""" + "".join(f'[[experiment]]\nname = "n{n:02}"\nsessions = {n}\n' for n in SIZES)

# The CSV prints the IQM with 2 decimals: within half a unit of the last one, and above float
# rounding.
TOLERANCE = 0.005 + 1e-9


def interpolated_iqm(values):
    """The IQM this project computed before: the middle half by rank, the values straddling
    ranks n/4 and 3n/4 weighed by the share inside. Kept here only to show that the test
    tells the two apart."""
    xs, n = sorted(values), len(values)
    lo, hi = n / 4, 3 * n / 4
    total = sum(x * max(0.0, min(hi, i + 1) - max(lo, i)) for i, x in enumerate(xs))
    return total / (hi - lo)


@pytest.fixture(scope="module")
def cells(tics, tmp_path_factory):
    """{(experiment, criterion): (the report's IQM text, the converged steps)}."""
    folder = tmp_path_factory.mktemp("iqm")
    (folder / "sweep.toml").write_text(SWEEP)
    out = folder / "out"
    run(tics, "sweep", folder / "sweep.toml", "--out", out)
    table = ds.dataset(out / "sessions", format="parquet", partitioning="hive").to_table(
        columns=["experiment", "criterion", "converged", "steps_to_convergence"])
    steps = {}
    for row in table.to_pylist():
        key = (str(row["experiment"]), row["criterion"])
        steps.setdefault(key, [])
        if row["converged"]:
            steps[key].append(row["steps_to_convergence"])
    report = run(tics, "report", out, "--ci", "95", "--format", "csv")
    iqms = {}
    for row in csv.DictReader(io.StringIO(report)):
        iqms.setdefault((row["experiment"], row["criterion"]), row["iqm"])
    assert set(iqms) == set(steps), (sorted(iqms), sorted(steps))
    return {key: (iqms[key], steps[key]) for key in steps}


def test_the_sample_has_every_count_modulo_4(cells):
    counts = {len(s) for _, s in cells.values() if len(s) >= 5}
    assert {n % 4 for n in counts} == {0, 1, 2, 3}, sorted(counts)


def test_the_report_iqm_is_scipys_trim_mean(cells):
    told_apart = 0
    for key, (text, steps) in sorted(cells.items()):
        if not steps:
            assert text == "", key
            continue
        expected = stats.trim_mean(steps, 0.25)
        assert abs(float(text) - expected) <= TOLERANCE, (key, text, expected, sorted(steps))
        told_apart += abs(interpolated_iqm(steps) - expected) > 2 * TOLERANCE
    # The old definition would fail here: most counts that are not a multiple of 4 give it
    # another figure.
    assert told_apart >= 5, told_apart
