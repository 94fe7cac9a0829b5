"""The tics simulator of the TICS interactive-learning framework, from Python.

``tics.run`` runs one configuration, as ``tics run`` does, and returns its sessions, learning
curves and summary as ``pyarrow`` tables; ``tics.sweep`` runs a sweep file as ``tics sweep``
does, under one progress bar, and returns its results; ``tics.report`` is ``tics report``;
``tics.read`` opens a results directory as polars lazy frames.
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
import sys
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
        episodes: with ``record_episodes=True``, a row per (session, episode), the columns
            of a sweep's ``episodes`` dataset; else None.
        snapshots: with ``snapshot_episodes``, the snapshotted sessions' tables, a row per
            entry, the columns of a sweep's ``snapshots`` dataset (SPEC §5.1), its schema
            metadata the file's footer (``tics.actions``, ``tics.grid``); ``analysis/
            explain.py``'s ``load`` takes it as it takes a directory. Else None.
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
        self.episodes: Optional[pa.Table] = _table(raw["episodes"]) if "episodes" in raw else None
        self.snapshots: Optional[pa.Table] = (
            _table(raw["snapshots"]) if "snapshots" in raw else None
        )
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
        inspect.Parameter("record_episodes", inspect.Parameter.KEYWORD_ONLY, default=False, annotation=bool),
        inspect.Parameter(
            "snapshot_episodes", inspect.Parameter.KEYWORD_ONLY, default=None, annotation=Optional[list[int]]
        ),
        inspect.Parameter("snapshot_sessions", inspect.Parameter.KEYWORD_ONLY, default=None, annotation=Optional[int]),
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
        "    record_episodes: also return every episode of every session (``Result.episodes``).",
        "    snapshot_episodes: episodes, counted from 1, at whose ends the first",
        "        ``snapshot_sessions`` sessions' tables are copied (``Result.snapshots``, SPEC §5.1).",
        "    snapshot_sessions: how many sessions to snapshot (default 4, at most ``sessions``).",
        "",
        "Ctrl-C stops the run within a fraction of a second and raises KeyboardInterrupt.",
    ]
    return "\n".join(lines)


def _tqdm(wanted: Optional[bool]):
    """``tqdm.auto.tqdm`` for a progress bar, or None: when ``wanted`` is False, or when tqdm
    is missing and the bar was not asked for explicitly (a dependency, but a module installed
    without its dependencies still runs)."""
    if wanted is False:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        if wanted:
            raise
        return None
    return tqdm


class _Bar:
    """A tqdm bar of session-steps, opened once the run has lasted a second."""

    def __init__(self, wanted: Optional[bool]):
        self.started = time.monotonic()
        self.bar = None
        self.tqdm = _tqdm(wanted)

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
    options = {
        k: bound.arguments.pop(k)
        for k in ("engine", "threads", "ci", "progress", "record_episodes", "snapshot_episodes", "snapshot_sessions")
        if k in bound.arguments
    }
    snapshot_episodes = options.get("snapshot_episodes")
    if snapshot_episodes is not None:
        if isinstance(snapshot_episodes, (str, bytes)) or not all(
            isinstance(k, int) and not isinstance(k, bool) for k in snapshot_episodes
        ):
            raise ValueError(
                "snapshot_episodes takes a list of episode numbers counted from 1, e.g. [1, 10, 100]"
            )
        snapshot_episodes = list(snapshot_episodes)
    bar = _Bar(options.get("progress"))
    try:
        raw = _tics.run(
            bound.arguments,
            options.get("engine", "batch"),
            options.get("threads", 0),
            options.get("ci"),
            bar if bar.tqdm is not None else None,
            bool(options.get("record_episodes", False)),
            snapshot_episodes,
            options.get("snapshot_sessions"),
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


class _SweepBar:
    """A sweep's progress as one tqdm bar of configurations (``tqdm.auto``: a widget in
    Jupyter, a text bar on a terminal), and the lines ``tics sweep`` prints, on stderr, but
    not its line per configuration: the bar counts those."""

    def __init__(self, wanted: Optional[bool]):
        self.bar = None
        self.tqdm = _tqdm(wanted)

    def __call__(self, done: int, total: int, session_steps: int, lines: list[str]) -> None:
        if self.bar is not None:
            self._update(done, session_steps)
        for line in lines:
            if self.bar is not None:
                self.bar.write(line, file=sys.stderr)
            else:
                print(line, file=sys.stderr, flush=True)
        # Opened once the sweep knows what it runs, after the lines that say so.
        if self.bar is None and self.tqdm is not None and total > 0:
            self.bar = self.tqdm(total=total, unit=" configurations", dynamic_ncols=True)
            self._update(done, session_steps)

    def _update(self, done: int, session_steps: int) -> None:
        elapsed = self.bar.format_dict["elapsed"]
        if elapsed > 0:
            rate = session_steps / elapsed / 1e6
            self.bar.set_postfix_str(f"{rate:.1f} M session-steps/s", refresh=False)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def sweep(
    path: Union[str, os.PathLike],
    out: Optional[Union[str, os.PathLike]] = None,
    shard: Optional[str] = None,
    *,
    threads: int = 0,
    force: bool = False,
    progress: Optional[bool] = None,
) -> Results:
    """Runs a sweep file into a results directory, as ``tics sweep`` does, and returns the
    results: what :func:`read` gives for the directory (``tics.report(out)`` renders the
    report ``tics sweep`` prints).

    ``out`` defaults to ``results/<the sweep's name>``; a stopped sweep resumes where it
    stopped. ``shard`` is ``"K/N"``: only configurations ``i`` with ``i % N == K - 1``.
    ``force`` moves another sweep's results aside (nothing is deleted). Progress is one tqdm
    bar of configurations (``tqdm.auto``: a widget in Jupyter, a text bar on a terminal),
    ``progress=False`` for none; what ``tics sweep`` says besides goes to stderr. Ctrl-C stops
    it: complete configurations are kept.
    """
    bar = _SweepBar(progress)
    try:
        out_dir = _tics.sweep(
            os.fspath(path), None if out is None else os.fspath(out), shard, threads, force, bar
        )
    finally:
        bar.close()
    return read(out_dir)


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
