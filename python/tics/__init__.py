"""The tics simulator of the TICS interactive-learning framework, from Python.

``tics.run`` runs one configuration, as ``tics run`` does, and returns its sessions, learning
curves and summary as ``pyarrow`` tables; ``tics.sweep`` and ``tics.report`` are ``tics
sweep`` and ``tics report``; ``tics.read`` opens a results directory as polars lazy frames.
Every function calls the same library code as the command line, so the numbers are the same
bits and the error messages the same words (``ValueError`` where the CLI exits 2).

    >>> import tics
    >>> result = tics.run(domain="sorting", model="FB+PU", sessions=1000)
    >>> result.summary.to_pylist()[0]["p99"]

The simulation releases the GIL and runs on the crate's worker threads; Ctrl-C stops it
within a fraction of a second (``KeyboardInterrupt``); runs longer than a second show a tqdm
progress bar when tqdm is installed.
"""

from __future__ import annotations

import inspect
import os
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any, NamedTuple, Optional, Union

import pyarrow as pa
import pyarrow.parquet as pq

from . import _tics

__all__ = ["run", "sweep", "report", "read", "Result", "Frames", "Results", "PARAMETERS"]
__version__ = _tics.__version__

#: The table of parameters (``src/config/parameters.rs``), one dict per parameter: its
#: ``keyword`` for ``run``, its ``tics run`` ``name``, ``kind``, ``default``, ``help`` and
#: ``choices``.
PARAMETERS: list[dict[str, Any]] = _tics.parameters()

#: Runs shorter than this show no progress bar, as on the command line.
_QUIET_SECONDS = 1.0


class Result:
    """One configuration's results, as ``tics run`` computes them.

    Attributes:
        sessions: a row per (session, criterion), the columns of a sweep's ``sessions``
            dataset (``analysis/README.md``, "The dataset"), ``config_index`` 0.
        curves: a row per episode, the columns of a sweep's ``curves`` dataset.
        summary: the ``tics run`` table, a row per criterion (``p50``, ``p90``, ``p99``,
            counts; with ``ci``, the intervals, open upper ends being ``inf``).
        session_steps, wall_seconds, session_steps_per_second, lane_utilisation, engine,
        threads, diverged: as ``tics run --json`` prints them.
    """

    sessions: pa.Table
    curves: pa.Table
    summary: pa.Table

    def __init__(self, raw: dict[str, Any]):
        self.sessions = _table(raw["sessions"])
        self.curves = _table(raw["curves"])
        self.summary = _table(raw["summary"])
        self.domain: str = raw["domain"]
        self.session_steps: int = raw["session_steps"]
        self.wall_seconds: float = raw["wall_seconds"]
        self.session_steps_per_second: float = raw["session_steps_per_second"]
        self.lane_utilisation: float = raw["lane_utilisation"]
        self.engine: str = raw["engine"]
        self.threads: int = raw["threads"]
        self.diverged: int = raw["diverged"]
        self.ci: Optional[float] = raw["ci"]

    def to_polars(self) -> "Frames":
        """The three tables as polars DataFrames (``sessions``, ``curves``, ``summary``),
        sharing the Arrow buffers."""
        import polars as pl

        return Frames(
            pl.from_arrow(self.sessions),
            pl.from_arrow(self.curves),
            pl.from_arrow(self.summary),
        )

    def __repr__(self) -> str:
        return (
            f"<tics.Result {self.domain}: {self.sessions.num_rows} session rows, "
            f"{self.curves.num_rows} episodes, {self.session_steps} session-steps "
            f"in {self.wall_seconds:.2f} s>"
        )


def _table(parquet: bytes) -> pa.Table:
    """A table the compiled half hands over as a Parquet file in memory, with the dataset's
    column types (the writer of the results files wrote it). ``ParquetFile`` rather than
    ``read_table``, which imports ``pyarrow.dataset`` on its first call (over a second)."""
    return pq.ParquetFile(pa.BufferReader(parquet)).read()


class Frames(NamedTuple):
    """A run's tables as polars DataFrames."""

    sessions: Any
    curves: Any
    summary: Any


class Results(NamedTuple):
    """A results directory as polars lazy frames, Hive-partitioned by ``experiment``."""

    sessions: Any
    curves: Any


def _signature() -> inspect.Signature:
    """``run``'s signature: a keyword per parameter of the table, then the run's options."""
    kinds = {"str": str, "float": float, "int": int}
    parameters = [
        inspect.Parameter(
            p["keyword"],
            inspect.Parameter.KEYWORD_ONLY,
            default=p["default"],
            annotation=Optional[Union[str, os.PathLike]] if p["optional"] else kinds[p["kind"]],
        )
        for p in PARAMETERS
    ]
    parameters += [
        inspect.Parameter("engine", inspect.Parameter.KEYWORD_ONLY, default="batch", annotation=str),
        inspect.Parameter("threads", inspect.Parameter.KEYWORD_ONLY, default=0, annotation=int),
        inspect.Parameter("ci", inspect.Parameter.KEYWORD_ONLY, default=None, annotation=Optional[float]),
        inspect.Parameter("progress", inspect.Parameter.KEYWORD_ONLY, default=None, annotation=Optional[bool]),
    ]
    return inspect.Signature(parameters, return_annotation=Result)


def _docstring() -> str:
    lines = [
        "Runs one configuration, as ``tics run`` does, and returns its :class:`Result`.",
        "",
        "Every parameter of ``tics run`` is a keyword (``max_steps`` for ``--max-steps``),",
        "read as its flag's text would be and checked by the same code: a bad value raises",
        "``ValueError`` with the CLI's message. A parameter the model ignores (SPEC §6) is",
        "warned about, not refused.",
        "",
        "Parameters:",
    ]
    for p in PARAMETERS:
        choices = f" One of {', '.join(p['choices'])}." if p["choices"] else ""
        lines.append(f"    {p['keyword']}: {p['help']}.{choices}")
    lines += [
        "    engine: ``batch`` (SIMD lockstep, the fast path) or ``reference`` (one session at",
        "        a time, the readable oracle); the results are the same bits.",
        "    threads: worker threads (0: one per core).",
        "    ci: add confidence intervals at this level in percent (e.g. 95) to the summary.",
        "    progress: a tqdm bar for runs longer than a second; None: when tqdm is installed.",
        "",
        "Ctrl-C stops the run within a fraction of a second and raises KeyboardInterrupt.",
    ]
    return "\n".join(lines)


class _Bar:
    """A tqdm bar of session-steps, opened once the run has lasted a second."""

    def __init__(self, wanted: Optional[bool]):
        self.started = time.monotonic()
        self.bar = None
        self.tqdm = None
        if wanted is not False:
            try:
                from tqdm.auto import tqdm
            except ImportError:
                if wanted:
                    raise
            else:
                self.tqdm = tqdm

    def __call__(self, done: int, total: int) -> None:
        if self.tqdm is None:
            return
        if self.bar is None:
            if time.monotonic() - self.started < _QUIET_SECONDS:
                return
            self.bar = self.tqdm(total=total, unit=" steps", unit_scale=True, leave=False)
        # The total is an estimate: a run may end before it or go past it.
        self.bar.total = max(total, done)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(**kwargs: Any) -> Result:
    bound = run.__signature__.bind(**kwargs)
    options = {k: bound.arguments.pop(k) for k in ("engine", "threads", "ci", "progress") if k in bound.arguments}
    bar = _Bar(options.get("progress"))
    try:
        raw = _tics.run(
            bound.arguments,
            options.get("engine", "batch"),
            options.get("threads", 0),
            options.get("ci"),
            bar if bar.tqdm is not None else None,
        )
    finally:
        bar.close()
    for warning in raw["warnings"]:
        warnings.warn(warning, stacklevel=2)
    return Result(raw)


run.__signature__ = _signature()
run.__doc__ = _docstring()


def _warn(messages: list[str]) -> None:
    for message in messages:
        warnings.warn(message, stacklevel=3)


def sweep(
    path: Union[str, os.PathLike],
    out: Optional[Union[str, os.PathLike]] = None,
    shard: Optional[str] = None,
    *,
    threads: int = 0,
    force: bool = False,
) -> str:
    """Runs a sweep file into a results directory, as ``tics sweep`` does, and returns the
    report ``tics sweep`` prints.

    ``out`` defaults to ``results/<the sweep's name>``; a stopped sweep resumes where it
    stopped. ``shard`` is ``"K/N"``: only configurations ``i`` with ``i % N == K - 1``.
    ``force`` moves another sweep's results aside (nothing is deleted). Progress goes to
    stderr, as on the command line. Ctrl-C stops it: complete configurations are kept.
    """
    text, notes = _tics.sweep(os.fspath(path), None if out is None else os.fspath(out), shard, threads, force)
    _warn(notes)
    return text


def report(
    dir: Union[str, os.PathLike],
    format: str = "table",
    *,
    percentile: float = 99.0,
    skip_bad: bool = False,
    allow_mixed: bool = False,
    ci: Optional[float] = None,
    behaviour: bool = False,
) -> str:
    """The paper's tables from a results directory, as ``tics report`` prints them.

    ``format`` is ``table``, ``markdown`` or ``csv``; ``percentile`` the percentile of steps
    to convergence in the cells; ``skip_bad`` reports without files that cannot be trusted
    (each named in a warning); ``allow_mixed`` merges files of different results versions;
    ``ci`` adds confidence intervals at this level in percent; ``behaviour`` adds the table of
    what the sessions did (``tics report --behaviour``; with ``csv``, that table's CSV instead).
    """
    text, notes = _tics.report(
        os.fspath(dir), format, percentile, skip_bad, allow_mixed, ci, behaviour
    )
    _warn(notes)
    return text


def read(dir: Union[str, os.PathLike], *, allow_mixed: bool = False) -> Results:
    """A results directory as polars lazy frames, ``sessions`` and ``curves``, with the
    ``experiment`` column from the Hive paths.

    The directory is checked first as ``tics report`` checks it (every sessions file against
    the directory's sweep): files that cannot be trusted raise ``ValueError``, naming them;
    files of several results versions too, unless ``allow_mixed``. A configuration split
    into parts (``--session-range``) has one set of curves, its parts' merged, as
    ``tics report DIR --curves FILE`` writes them.
    """
    import polars as pl

    root = Path(dir)
    _warn(_tics.check(os.fspath(root), allow_mixed))

    def scan(kind: str):
        return pl.scan_parquet(root / kind / "**" / "*.parquet", hive_partitioning=True)

    # A configuration split into parts has a curves file per part, each of its own sessions:
    # its curves are the parts' histograms merged, which `_tics.write_curves` computes.
    if any((root / "curves").glob("experiment=*/*.part-*.parquet")):
        merged = Path(tempfile.mkdtemp(prefix="tics-curves-")) / "curves.parquet"
        _warn(_tics.write_curves(os.fspath(root), os.fspath(merged)))
        curves = pl.scan_parquet(merged)
    else:
        curves = scan("curves")
    return Results(scan("sessions"), curves)
