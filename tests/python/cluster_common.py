"""What the cluster tests (test_cluster.py, test_slurm.py) share: a dataset's rows, compared
across runs, and the unit files a plan says a run writes."""

import re
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from conftest import run

KINDS = ("sessions", "curves")
# config-0003.parquet, or config-0003.part-000000-250000.parquet for a session range.
FILE_NAME = re.compile(r"config-(\d+)(?:\.part-(\d+)-(\d+))?\.parquet")


def unit_files(out, kind="sessions"):
    """{(config_index, (start, end) or None)} of the files in `out/kind`."""
    found = set()
    for path in (Path(out) / kind).rglob("*.parquet"):
        match = FILE_NAME.fullmatch(path.name)
        assert match, f"unexpected file {path}"
        index, start, end = match.groups()
        found.add((int(index), None if start is None else (int(start), int(end))))
    return found


def plan_files(units):
    """What `unit_files` finds once `units` (of a plan) are written."""
    return {(u["config_index"], None if u["whole"] else tuple(u["sessions"])) for u in units}


def rows(out, kind):
    """Every row of `out/kind`, all files together, in a canonical order: the dataset as a
    reader sees it, whatever files its rows came in (the files' metadata, which holds the wall
    time, is not part of it)."""
    files = sorted((Path(out) / kind).rglob("*.parquet"))
    assert files, f"no {kind} files in {out}"
    table = pa.concat_tables(pq.read_table(f, partitioning=None) for f in files)
    return table.sort_by([(name, "ascending") for name in table.column_names])


def assert_same_sessions(ours, theirs):
    for kind in ("sessions",):
        a, b = rows(ours, kind), rows(theirs, kind)
        assert a.num_rows == b.num_rows, f"{kind}: {a.num_rows} rows, expected {b.num_rows}"
        assert a.equals(b), f"{kind}: the rows differ from one process's"


def merged_curves(tics, out):
    """Every configuration's curves in `out`, split ones merged (`tics report --curves`), in a
    canonical order."""
    target = Path(out).parent / f"{Path(out).name}.curves.parquet"
    run(tics, "report", out, "--curves", target)
    table = pq.read_table(target)
    target.unlink()
    return table.sort_by([(name, "ascending") for name in table.column_names])


def assert_same_dataset(tics, ours, theirs):
    """`ours` holds the same data as `theirs` (one `tics sweep` process): the same units' sessions
    rows, the same curves rows when neither is split, the same curves per configuration however
    it was split (its parts merged), and the same report (which merges parts)."""
    assert_same_sessions(ours, theirs)
    if unit_files(ours) == unit_files(theirs):
        a, b = rows(ours, "curves"), rows(theirs, "curves")
        assert a.equals(b), "curves: the rows differ from one process's"
    a, b = merged_curves(tics, ours), merged_curves(tics, theirs)
    assert a.num_rows == b.num_rows and a.equals(b), \
        "merged curves: a configuration's curves differ from one process's"
    for form in ("csv", "table"):
        assert run(tics, "report", ours, "--format", form) == \
            run(tics, "report", theirs, "--format", form)
