"""The report's tables, computed with polars from a `tics sweep` dataset.

    python analysis/tables.py DIR [--percentile 99] [--format csv|markdown]

`--format csv` prints exactly what `tics report DIR --format csv` prints: one row per
configuration x criterion with the P-th percentile of steps to convergence over the converged
sessions, the number of sessions that did not converge and the interaction load.
`--format markdown` prints the paper's layout: per experiment, rows domain x criterion x
decision x model, columns the swept parameter's values, cells like `2476 (716)`, then an
interaction-load table.

The computation lives in importable functions (`scan_sessions`, `summary`, `to_csv`,
`to_markdown`); the CLI is only the `__main__` block.
"""

import argparse
import csv
import io
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import polars as pl

# Candidates for an experiment's swept parameter, in the order the report tries them.
PARAMETERS = [
    "instruction_rate", "instruction_error", "feedback_rate", "feedback_error",
    "gamma", "alpha", "beta", "epsilon", "epsilon_decay", "ask_below",
    "q_rate", "shaping_rate",
    "episodes", "max_steps", "stable_episodes", "horizon", "signals_per_action",
    "convergence", "protocol", "signal_choice", "teacher_policy", "contingency",
    "feedback_update", "representation", "learner", "ties",
]
CRITERIA = ["sort4", "sort5", "horizon"]
CSV_COLUMNS = [
    "experiment", "domain", "criterion", "decision", "model", "parameter", "value",
    "sessions", "not_converged", "percentile", "steps",
    "max_feedback", "max_instructions", "max_signals",
]


def scan(directory, table):
    """Lazily scan `DIR/<table>/experiment=NAME/*.parquet`, with `experiment` from the path.

    `domain` is cast to a plain string whatever dictionary encoding the writer used.
    """
    return pl.scan_parquet(
        Path(directory) / table / "**" / "*.parquet",
        hive_partitioning=True,
        hive_schema={"experiment": pl.String},
    ).with_columns(pl.col("domain").cast(pl.String))


def scan_sessions(directory):
    """The sessions dataset: one row per (session, criterion)."""
    return scan(directory, "sessions")


def scan_curves(directory, tics=None):
    """The curves dataset: one row per (configuration, episode).

    A configuration split into parts (`tics sweep --session-range`) has a curves file per
    part, each the curves of its own sessions only; drawn side by side they would show one
    configuration as several. Its curves are its parts' histograms merged, which only `tics`
    can compute: when the directory holds parts, the curves come from
    `tics report DIR --curves FILE` (the binary `tics`, `$TICS_BIN` or on the PATH), which
    gives every configuration's curves, the split ones merged.
    """
    directory = Path(directory)
    if not any((directory / "curves").glob("experiment=*/*.part-*.parquet")):
        return scan(directory, "curves")
    binary = tics or os.environ.get("TICS_BIN") or shutil.which("tics")
    if binary is None:
        raise RuntimeError(
            f"{directory} holds configurations split into parts, whose curves must be merged "
            "by `tics report DIR --curves FILE`; put `tics` on the PATH or set TICS_BIN")
    out = Path(tempfile.mkdtemp(prefix="tics-curves-")) / "curves.parquet"
    subprocess.run([str(binary), "report", str(directory), "--curves", str(out)],
                   check=True, stdout=subprocess.DEVNULL)
    return (pl.scan_parquet(out)
            .with_columns(pl.col("domain").cast(pl.String)))


def format_value(x):
    """A number as Rust's `{}` prints an f64: shortest round-trip, no exponent, `1` not `1.0`."""
    return np.format_float_positional(float(x), trim="-")


def format_human(x):
    """A figure as the human report writes it: `503`, or `5.2e4` from 1e4 on."""
    if x < 1e4:
        return f"{x:.0f}"
    mantissa, exponent = f"{x:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def swept_parameters(frame):
    """Per experiment, the candidate parameters that take more than one value, in order.

    Works on either dataset (both carry the configuration columns). Nulls (a parameter the
    model ignores) do not count as a value.
    """
    counts = (
        frame.lazy()
        .group_by("experiment")
        # A model that ignores a parameter has it null: that is no value of its own.
        .agg(pl.col(PARAMETERS).drop_nulls().n_unique())
        .collect()
    )
    return {
        row["experiment"]: [p for p in PARAMETERS if row[p] > 1]
        for row in counts.iter_rows(named=True)
    }


def swept_parameter(frame):
    """Per experiment, the report's `parameter`: the first swept one, or "" if none."""
    return {e: (ps[0] if ps else "") for e, ps in swept_parameters(frame).items()}


def _percentile(sorted_list, n, percentile):
    """Linear interpolation between order statistics (numpy's default), as the contract has it:
    pos = P/100 * (n-1), x[floor] + (x[floor+1] - x[floor]) * frac. Null when n == 0."""
    pos = (percentile / 100.0) * (n - 1).cast(pl.Float64)
    lo = pos.floor()
    hi = pl.min_horizontal(lo + 1, n - 1)
    x_lo = sorted_list.list.get(lo.cast(pl.Int64), null_on_oob=True).cast(pl.Float64)
    x_hi = sorted_list.list.get(hi.cast(pl.Int64), null_on_oob=True).cast(pl.Float64)
    return pl.when(n > 0).then(x_lo + (x_hi - x_lo) * (pos - lo))


def summary(sessions, percentile=99.0):
    """One row per experiment x configuration x criterion, in the report's order.

    Columns are `config_index` and `CSV_COLUMNS` before formatting: `value` and `percentile`
    are floats, `steps` and the loads are null when no session converged.
    """
    if not 0.0 <= percentile <= 100.0:
        raise ValueError(f"percentile must be within [0, 100], got {percentile}")
    sessions = sessions.lazy()
    parameter_of = swept_parameter(sessions)
    converged = pl.col("converged")
    per_config = (
        sessions.group_by("experiment", "config_index", "criterion")
        .agg(
            pl.col("domain", "decision", "model", *PARAMETERS).first(),
            pl.col("session").n_unique().alias("sessions"),
            (~converged).sum().cast(pl.UInt32).alias("not_converged"),
            pl.col("steps_to_convergence").filter(converged).sort().alias("_sorted"),
            pl.col("feedback_to_convergence").filter(converged).max().alias("max_feedback"),
            pl.col("instructions_total").filter(converged).max().alias("max_instructions"),
            (pl.col("feedback_to_convergence") + pl.col("instructions_total"))
            .filter(converged).max().alias("max_signals"),
        )
        .with_columns(
            _percentile(pl.col("_sorted"), pl.col("_sorted").list.len(), percentile)
            .alias("steps"),
            pl.lit(float(percentile)).alias("percentile"),
            pl.col("experiment").replace_strict(parameter_of, return_dtype=pl.String)
            .alias("parameter"),
        )
        .collect()
    )
    value = pl.lit(None, dtype=pl.Float64)
    for p in {p for p in parameter_of.values() if p}:
        value = pl.when(pl.col("parameter") == p).then(pl.col(p).cast(pl.Float64)).otherwise(value)
    criterion_rank = pl.col("criterion").replace_strict(
        {c: i for i, c in enumerate(CRITERIA)}, default=len(CRITERIA), return_dtype=pl.UInt32
    )
    return (
        per_config.with_columns(value.alias("value"))
        .sort([pl.col("experiment"), pl.col("config_index"), criterion_rank, pl.col("criterion")])
        .select("experiment", "config_index", *CSV_COLUMNS[1:])
    )


def _blank(x, fmt=str):
    return "" if x is None else fmt(x)


def to_csv(table):
    """The summary as `tics report --format csv` prints it (LF line ends, trailing newline)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for r in table.iter_rows(named=True):
        writer.writerow([
            r["experiment"], r["domain"], r["criterion"], r["decision"], r["model"],
            r["parameter"], _blank(r["value"], format_value), r["sessions"], r["not_converged"],
            format_value(r["percentile"]), _blank(r["steps"], lambda x: f"{x:.2f}"),
            _blank(r["max_feedback"]), _blank(r["max_instructions"]), _blank(r["max_signals"]),
        ])
    return out.getvalue()


def _cell(row):
    """`p (not converged)`, `p` when all converged, `NA` when none did."""
    if row["steps"] is None:
        return "NA"
    figure = format_human(row["steps"])
    return f"{figure} ({row['not_converged']})" if row["not_converged"] else figure


def _markdown_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    # A null cell is a parameter the model ignores (the FB baseline has no decision): `-`,
    # as `tics report` writes it.
    lines += ["| " + " | ".join("-" if c is None else c for c in row) + " |" for row in rows]
    return "\n".join(lines)


ROW_KEY = ["domain", "criterion", "decision", "model"]


def to_markdown(table):
    """The paper's layout: per experiment a P-th percentile table and an interaction-load table.

    When an experiment sweeps more than one parameter, the parameter's values still make the
    columns and each cell lists one figure per configuration, separated by `/`.
    """
    sections = []
    for (experiment,), rows in table.group_by("experiment", maintain_order=True):
        parameter = rows["parameter"][0]
        percentile = format_value(rows["percentile"][0])
        # A null value is a model that ignores the parameter: its figure fills every column.
        values = [v for v in dict.fromkeys(rows["value"].to_list()) if v is not None]
        columns = [format_value(v) for v in values] if parameter else [f"p{percentile}"]
        cells = {}
        for r in rows.iter_rows(named=True):
            key = tuple(r[k] for k in ROW_KEY)
            for v in (values if r["value"] is None and parameter else [r["value"]]):
                cells.setdefault(key, {}).setdefault(v, []).append(_cell(r))
        figures = [
            list(key) + [" / ".join(by_value.get(v, ["-"])) for v in values]
            for key, by_value in cells.items()
        ]
        loads = [
            [r[k] for k in ROW_KEY]
            + ([_blank(r["value"], format_value) or "-"] if parameter else [])
            + [_blank(r[k]) or "NA" for k in ("max_feedback", "max_instructions", "max_signals")]
            for r in rows.iter_rows(named=True)
        ]
        title = f"## {experiment}" + (f" — {parameter}" if parameter else "")
        sections.append("\n\n".join([
            title,
            f"Percentile {percentile} of steps to convergence (sessions that did not converge"
            " in brackets):",
            _markdown_table(ROW_KEY + columns, figures),
            "Interaction load (maximum over converged sessions):",
            _markdown_table(
                ROW_KEY + ([parameter] if parameter else [])
                + ["feedback", "instructions", "signals"],
                loads,
            ),
        ]))
    return "\n\n".join(sections) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="dataset written by `tics sweep --out DIR`")
    parser.add_argument("--percentile", type=float, default=99.0)
    parser.add_argument("--format", choices=["csv", "markdown"], default="markdown")
    args = parser.parse_args(argv)
    table = summary(scan_sessions(args.dir), args.percentile)
    print(to_csv(table) if args.format == "csv" else to_markdown(table), end="")


if __name__ == "__main__":
    main()
