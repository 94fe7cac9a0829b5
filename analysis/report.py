"""One self-contained HTML page of a `tics sweep` results directory.

    python analysis/report.py DIR --html OUT.html [--ci 95] [--tics PATH] [--window 100]

The page holds, per experiment, the paper's tables with their intervals — the P-th percentile
of steps to convergence, the interquartile mean and the interaction load with the share of
sessions that did not converge (SPEC §5) — then the learning curves and the performance
profiles of `plots.py`; above them a header with the directory, the sweep's name, its seed
and the `tics` version. The figures are inline base64 PNG and the styles inline, so the page
needs no network and no other file.

An experiment that snapshots its learners (`snapshot-episodes`, SPEC §5.1) also shows what
they learned: for each of its first `MAX_EXPLAINED` snapshotted configurations, the pictures
of `explain.py` — on grid tasks the Task Model's greedy action per cell beside the teacher's,
for models with PU or RU the Instruction Model's meaning matrix and the share of steps in
which it decided — for the first snapshotted session.

The tables come from `tics report DIR --ci LEVEL --format csv`, so they are the binary's
own numbers and intervals, not a second implementation of them; the binary is `--tics PATH`,
else `$TICS_BIN`, else `target/release/tics` in this repository.

Exit status: 0 on success; 2 when the input must be fixed (DIR is not a results directory,
no binary at the given path, a level `tics` refuses); 1 when something failed while running
(the page could not be written, `tics` failed).
"""

import argparse
import base64
import csv
import html
import io
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import polars as pl
import pyarrow.parquet as pq

import explain
import plots
from tables import format_human, scan_curves, scan_sessions

REPO = Path(__file__).resolve().parents[1]
# The snapshotted configurations an experiment shows pictures of: a page, not a gallery.
MAX_EXPLAINED = 6
ROW_KEY = ["domain", "criterion", "decision", "model"]
# Columns `tics report --ci` adds to its CSV; without them the page would have no intervals.
CI_COLUMNS = ["ci", "lo", "hi", "iqm", "iqm_lo", "iqm_hi", "not_converged_lo",
              "not_converged_hi"]
STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em; color: #222; }
header dl { display: grid; grid-template-columns: max-content auto; gap: 0.2em 1em; }
header dt { font-weight: bold; }
.scroll { overflow-x: auto; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; }
th { background: #eee; }
td.figure { text-align: right; white-space: nowrap; font-variant-numeric: tabular-nums; }
figure { margin: 0.5em 0 1.5em; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; }
"""


class InputError(Exception):
    """Something the user must fix; exit status 2."""


class RunError(Exception):
    """Something that failed while running; exit status 1."""


def tics_binary(path=None):
    """The binary: the `--tics` argument, else `$TICS_BIN`, else this repository's build."""
    binary = Path(path or os.environ.get("TICS_BIN") or REPO / "target" / "release" / "tics")
    if not binary.is_file():
        raise InputError(f"no tics binary at {binary}: build it with `cargo build --release`, "
                         "or give its path with --tics PATH or $TICS_BIN")
    return binary


def check_results(directory):
    """Refuse, naming what is missing, a DIR that `tics sweep --out DIR` did not write."""
    if not directory.is_dir():
        raise InputError(f"{directory} is not a directory: give the results directory that "
                         "`tics sweep FILE --out DIR` wrote")
    for dataset in ("sessions", "curves"):
        if not any((directory / dataset).glob("experiment=*/*.parquet")):
            raise InputError(f"{directory} is not a results directory: it has no {dataset} "
                             f"dataset ({dataset}/experiment=NAME/*.parquet); run "
                             f"`tics sweep FILE --out {directory}` first")


def run_tics(binary, *args):
    """`binary args...`'s stdout; its refusals (exit 2) are input errors, other failures not."""
    command = [str(binary), *map(str, args)]
    try:
        result = subprocess.run(command, capture_output=True, text=True)
    except OSError as error:
        raise InputError(f"cannot run {binary}: {error}; give a tics binary with --tics PATH")
    if result.returncode != 0:
        message = f"`{' '.join(command)}` exited {result.returncode}: {result.stderr.strip()}"
        raise (InputError if result.returncode == 2 else RunError)(message)
    return result.stdout


def report_rows(text):
    """The rows of `tics report --ci --format csv`, as dicts of strings (empty = NA)."""
    reader = csv.DictReader(io.StringIO(text))
    missing = [c for c in ["experiment", *ROW_KEY, "parameter", "value", "sessions",
                           "not_converged", "percentile", "steps", "max_feedback",
                           "max_instructions", "max_signals", *CI_COLUMNS]
               if c not in (reader.fieldnames or [])]
    if missing:
        raise RunError(f"`tics report --ci --format csv` printed no column {', '.join(missing)}: "
                       "the binary is older than this script; rebuild it")
    return list(reader)


def provenance(directory):
    """The sweep's name and seed and the writer's versions, from one file's metadata."""
    first = min((directory / "sessions").glob("experiment=*/*.parquet"))
    metadata = pq.read_schema(first).metadata or {}
    return {k: metadata.get(f"tics.{k}".encode(), b"").decode()
            for k in ("sweep_name", "seed", "version", "results_version", "commit")}


def _interval(figure, lo, hi):
    """`94 [91, 94]`; an open upper end (too many resamples with nothing converged) is ∞."""
    def bound(x):
        return "∞" if x == "inf" else format_human(float(x))
    return f"{format_human(float(figure))} [{bound(lo)}, {bound(hi)}]"


def percentile_cell(row):
    """`p [lo, hi]`, with the sessions that did not converge in brackets; `NA` if none did."""
    if not row["steps"]:
        return "NA"
    figure = _interval(row["steps"], row["lo"], row["hi"])
    return figure + (f" ({row['not_converged']})" if row["not_converged"] != "0" else "")


def iqm_cell(row):
    return _interval(row["iqm"], row["iqm_lo"], row["iqm_hi"]) if row["iqm"] else "NA"


def not_converged_cell(row):
    """`73 [64 %, 81 %]`: the count with Wilson's interval of the share."""
    share = "{:.1f} %".format
    return (f"{row['not_converged']} [{share(100 * float(row['not_converged_lo']))}, "
            f"{share(100 * float(row['not_converged_hi']))}]")


def paper_layout(rows, cell):
    """The paper's layout of one experiment: rows domain x criterion x decision x model, a
    column per value of the swept parameter (one column without one).

    A model that ignores the parameter (empty `value`) fills every column with its one
    figure; when the experiment sweeps more parameters, a cell lists one figure per
    configuration, separated by ` / ` (as `tables.to_markdown` does).
    """
    parameter = rows[0]["parameter"]
    values = [v for v in dict.fromkeys(r["value"] for r in rows) if v] if parameter else [""]
    cells = {}
    for r in rows:
        key = tuple(r[k] or "-" for k in ROW_KEY)
        for v in (values if not r["value"] else [r["value"]]):
            cells.setdefault(key, {}).setdefault(v, []).append(cell(r))
    body = [list(key) + [" / ".join(by_value.get(v, ["-"])) for v in values]
            for key, by_value in cells.items()]
    return values, body


def _table(header, body, figures_from):
    """An HTML table; cells from column `figures_from` on are right-aligned figures."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    lines = [f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>']
    for row in body:
        tds = "".join(
            f'<td class="figure">{html.escape(c)}</td>' if i >= figures_from
            else f"<td>{html.escape(c)}</td>"
            for i, c in enumerate(row)
        )
        lines.append(f"<tr>{tds}</tr>")
    lines.append("</tbody></table></div>")
    return "\n".join(lines)


def experiment_tables(rows):
    """The three tables of one experiment as HTML, each under a heading."""
    parameter, percentile, level = rows[0]["parameter"], rows[0]["percentile"], rows[0]["ci"]
    values, percentiles = paper_layout(rows, percentile_cell)
    columns = [f"{parameter} = {v}" for v in values] if parameter else [f"p{percentile}"]
    _, iqms = paper_layout(rows, iqm_cell)
    iqm_columns = columns if parameter else ["IQM"]
    loads = [
        [r[k] or "-" for k in ROW_KEY] + ([r["value"] or "-"] if parameter else [])
        + [r["sessions"], not_converged_cell(r)]
        + [r[k] or "NA" for k in ("max_feedback", "max_instructions", "max_signals")]
        for r in rows
    ]
    load_header = ROW_KEY + ([parameter] if parameter else []) + [
        "sessions", f"not converged [{level} % interval of the share]", "max feedback",
        "max instructions", "max signals"]
    return "\n".join([
        f"<h3>Percentile {html.escape(percentile)} of steps to convergence</h3>",
        f"<p>Over converged sessions; [lo, hi]: the {html.escape(level)} % bootstrap interval "
        "over sessions; ∞: open above (too many resamples hold no converged session); "
        "(n): sessions that did not converge; NA: none converged.</p>",
        _table(ROW_KEY + columns, percentiles, len(ROW_KEY)),
        "<h3>Interquartile mean of steps to convergence</h3>",
        f"<p>Mean of the middle half of the converged sessions, with its {html.escape(level)} "
        "% bootstrap interval.</p>",
        _table(ROW_KEY + iqm_columns, iqms, len(ROW_KEY)),
        "<h3>Interaction load</h3>",
        "<p>Maxima over converged sessions; the share that did not converge with Wilson's "
        "interval.</p>",
        _table(load_header, loads, len(ROW_KEY) + (1 if parameter else 0)),
    ])


def _image(path, caption):
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def experiment_figures(sessions, curves, experiment, scratch, window, level, colours):
    """The learning curves and profiles of one experiment as HTML `<figure>`s."""
    folder = scratch / _anchor(experiment)
    folder.mkdir()
    mine = pl.col("experiment") == experiment
    curve_paths = plots.learning_curves(curves.filter(mine), folder, window, colours)
    profile_paths = plots.performance_profiles(sessions.filter(mine), folder, level,
                                               colours=colours)
    return "\n".join([
        "<h3>Learning curves</h3>",
        *(_image(p, f"Learning curves: median steps per episode with the min–max band, "
                    f"{window}-episode moving average ({p.name})") for p in curve_paths),
        "<h3>Performance profiles</h3>",
        *(_image(p, f"Fraction of all sessions converged by step x, with the pointwise "
                    f"{level:g} % bootstrap band over sessions ({p.name})")
          for p in profile_paths),
    ])


def experiment_snapshots(snapshots, experiment, scratch):
    """The pictures of what one experiment's learners learned, as HTML, or "" without
    snapshots."""
    if snapshots is None:
        return ""
    keys = [k for k in snapshots.keys() if k[0] == experiment]
    if not keys:
        return ""
    folder = scratch / (_anchor(experiment) + "-snapshots")
    folder.mkdir()
    parts = ["<h3>What the learner learned</h3>",
             "<p>Snapshots of the first sessions' tables at the ends of chosen episodes "
             "(SPEC §5.1); darker arrows: a more confident Task Model.</p>"]
    for key in keys[:MAX_EXPLAINED]:
        session = min(snapshots.select(*key)[1]["session"].to_list())
        for name, caption, draw in explain.pictures(snapshots, key, session):
            fig = draw()
            fig.savefig(folder / name, dpi=100)
            explain.plt.close(fig)
            parts.append(_image(folder / name, caption))
    if len(keys) > MAX_EXPLAINED:
        parts.append(f"<p>{len(keys) - MAX_EXPLAINED} more snapshotted configurations: "
                     "draw them with analysis/explain.py.</p>")
    return "\n".join(parts)


def render(directory, binary, level=95.0, window=100):
    """The page for `directory`, as a string."""
    check_results(directory)
    rows = report_rows(run_tics(binary, "report", directory, "--ci", f"{level:g}",
                                "--format", "csv"))
    version = run_tics(binary, "--version").strip()
    about = provenance(directory)
    sessions = scan_sessions(directory).collect()
    curves = scan_curves(directory).collect()
    colours = plots.model_colours(sessions)
    snapshots = (explain.load(directory)
                 if any((directory / "snapshots").glob("experiment=*/*.parquet")) else None)
    experiments = list(dict.fromkeys(r["experiment"] for r in rows))
    header = [
        ("directory", str(directory.resolve())),
        ("sweep", f"{about['sweep_name']} (seed {about['seed']}; its file is "
                  f"{directory / 'sweep.toml'})"),
        ("tics", f"{version} ({binary})"),
        ("written by", f"tics {about['version']}, results version {about['results_version']}"
                       + (f", commit {about['commit']}" if about["commit"] else "")),
    ]
    parts = [
        "<!doctype html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>tics results: {html.escape(directory.name)}</title>",
        f"<style>{STYLE}</style></head><body>",
        f"<header><h1>tics results: {html.escape(directory.name)}</h1><dl>",
        *(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in header),
        "</dl><nav><ul>",
        *(f'<li><a href="#{_anchor(e)}">{html.escape(e)}</a></li>' for e in experiments),
        "</ul></nav></header>",
    ]
    with tempfile.TemporaryDirectory() as scratch:
        for experiment in experiments:
            mine = [r for r in rows if r["experiment"] == experiment]
            parameter = mine[0]["parameter"]
            title = experiment + (f" — {parameter}" if parameter else "")
            parts += [
                f'<section id="{_anchor(experiment)}"><h2>{html.escape(title)}</h2>',
                experiment_tables(mine),
                experiment_figures(sessions, curves, experiment, Path(scratch), window, level,
                                   colours),
                experiment_snapshots(snapshots, experiment, Path(scratch)),
                "</section>",
            ]
    parts.append("</body></html>\n")
    return "\n".join(parts)


def _anchor(experiment):
    return "experiment-" + "".join(c if c.isalnum() or c in "-_" else "_" for c in experiment)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="results directory written by `tics sweep`")
    parser.add_argument("--html", type=Path, required=True, metavar="OUT.html",
                        help="the page to write")
    parser.add_argument("--ci", type=float, default=95.0, metavar="PERCENT",
                        help="level of the intervals and bands in percent (default 95)")
    parser.add_argument("--tics", metavar="PATH",
                        help="the tics binary (default $TICS_BIN, else target/release/tics)")
    parser.add_argument("--window", type=int, default=100,
                        help="moving-average window of the learning curves (default 100)")
    args = parser.parse_args(argv)
    try:
        if args.window < 1:
            raise InputError(f"--window must be at least 1 episode, got {args.window}")
        page = render(args.dir, tics_binary(args.tics), args.ci, args.window)
        try:
            args.html.write_text(page, encoding="utf-8")
        except OSError as error:
            raise RunError(f"cannot write {args.html}: {error}")
    except InputError as error:
        print(f"{parser.prog}: error: {error}", file=sys.stderr)
        return 2
    except RunError as error:
        print(f"{parser.prog}: error: {error}", file=sys.stderr)
        return 1
    print(args.html)
    return 0


if __name__ == "__main__":
    sys.exit(main())
