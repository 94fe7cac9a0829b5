"""Figures in the paper's style from a `tics sweep` dataset, written as PNG files.

    python analysis/plots.py DIR --out FIGDIR [--window 100]

* `curves-EXPERIMENT-DOMAIN.png`: learning curves, one panel per value of the experiment's
  swept parameter; per configuration the median steps per episode with a min-max band over
  sessions, both smoothed with a moving average over `--window` episodes; one colour per
  model, dashed for `im-only` decision; log y axis when the curves span more than a decade.
* `cdf-EXPERIMENT-DOMAIN-CRITERION.png`: cumulative distribution of steps to convergence per
  model, as a fraction of all sessions (so a curve that stops below 1 shows the sessions that
  did not converge), same panels and colours.
* `profile-EXPERIMENT-DOMAIN-CRITERION.png`: performance profiles — the same fraction of all
  sessions converged by step x, with a pointwise bootstrap band (`profiles` holds the data),
  on a log x axis; same panels and colours.
* with `--compare CSV` (the output of `tics compare A B --format csv`; DIR is then optional):
  `forest-EXPERIMENT.png`, a forest plot of the ratios B / A, one row per cell, one panel per
  statistic (`forest_rows` holds the data).

The bootstrap of the profiles and the forest plot's reading of `tics compare` are described
in analysis/README.md, "Pictures and the HTML report" (the measures are SPEC §5's).
"""

import argparse
import math
import re
import zlib
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402
import polars as pl  # noqa: E402

from tables import (  # noqa: E402
    PARAMETERS, format_value, scan_curves, scan_sessions, swept_parameters,
)

PANEL_COLUMNS = 4
LINESTYLE = {"arbitrate": "-", "im-only": "--"}
# Use a log axis when the plotted values span more than this ratio.
LOG_RATIO = 10.0


def model_colours(frame):
    """One colour per model, fixed over the whole dataset so figures can be compared."""
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    models = sorted(frame["model"].unique().to_list())
    return {m: cycle[i % len(cycle)] for i, m in enumerate(models)}


def _file_part(name):
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


def _panels(frame, swept):
    """Split a frame into (title, sub-frame) panels by the first swept parameter."""
    if not swept:
        return [("", frame)]
    parameter = swept[0]
    values = list(dict.fromkeys(frame.sort("config_index")[parameter].to_list()))
    return [(f"{parameter} = {format_value(v)}", frame.filter(pl.col(parameter) == v))
            for v in values]


def _label(config, swept):
    """`model (decision)`, plus any further swept parameters that tell configurations apart.

    A model without PU or RU has no decision (null, SPEC §6): its label is the model alone.
    """
    extra = ", ".join(f"{p} = {format_value(config[p])}" for p in swept[1:]
                      if config[p] is not None)
    decision = f" ({config['decision']})" if config["decision"] is not None else ""
    return f"{config['model']}{decision}" + (f", {extra}" if extra else "")


# The panels' margins and gaps, in inches. They are set by hand rather than by matplotlib's
# constrained layout, which measures every text of a figure twice before drawing it and so
# doubles what saving a figure costs, most of the HTML report's time. Each is a little more
# than constrained layout left there in the report of sweeps/quick.toml.
SUPTITLE_GAP = 0.05
MARGIN = {"right": 0.15, "bottom": 0.55, "top": 0.32, "titles": 0.22, "columns": 0.28,
          "rows": 0.75, "pad": 0.06}


def _figure(n_panels, title, sharex=False):
    cols = min(n_panels, PANEL_COLUMNS)
    rows = math.ceil(n_panels / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.8 * cols, 3.6 * rows), squeeze=False,
                             sharex=sharex, sharey=True)
    for i, ax in enumerate(axes.flat[n_panels:], start=n_panels):
        ax.set_visible(False)
        # A shared x axis labels its ticks in the bottom row only: the panel above an empty
        # slot is the bottom of its column.
        if sharex and i >= cols:
            axes.flat[i - cols].xaxis.set_tick_params(which="both", labelbottom=True)
    fig.suptitle(title, y=1 - SUPTITLE_GAP / fig.get_figheight())
    return fig, axes.flat


def _place(fig):
    """Lay out the panels of `_figure` once the axes are drawn on.

    Only the y axis's labels change width from one figure to the next (a log axis that spans
    less than a decade labels its minor ticks, `2 × 10^1`), so the left margin is measured on
    the first panel's y axis, the only one with tick labels and a label in its row.
    """
    width, height = fig.get_size_inches()
    first = fig.axes[0]
    rows, cols = first.get_subplotspec().get_gridspec().get_geometry()
    top = MARGIN["top"] + (MARGIN["titles"] if any(ax.get_title() for ax in fig.axes) else 0.0)
    panel_height = (height - top - MARGIN["bottom"] - (rows - 1) * MARGIN["rows"]) / rows

    def adjust(left):
        panel_width = (width - left - MARGIN["right"] - (cols - 1) * MARGIN["columns"]) / cols
        fig.subplots_adjust(left=left / width, right=1 - MARGIN["right"] / width,
                            bottom=MARGIN["bottom"] / height, top=1 - top / height,
                            wspace=MARGIN["columns"] / panel_width,
                            hspace=MARGIN["rows"] / panel_height)

    # The y ticks depend on the panels' height, which the left margin does not change.
    adjust(MARGIN["pad"])
    labels = first.yaxis.get_tightbbox(fig.canvas.get_renderer())
    adjust((first.get_window_extent().x0 - labels.x0) / fig.dpi + MARGIN["pad"])


def _wide(low, high):
    return low > 0 and high / low > LOG_RATIO


def smooth(config, window):
    """One configuration's curve in episode order, its median, min and max replaced by their
    trailing moving average over `window` episodes (fewer at the start)."""
    return config.sort("episode").with_columns(
        pl.col(c).rolling_mean(window, min_samples=1)
        for c in ("steps_median", "steps_min", "steps_max")
    )


def learning_curves(curves, out, window=100, colours=None):
    """Write one learning-curve PNG per experiment x domain; return their paths.

    `colours` maps models to colours, by default `model_colours(curves)`; pass the whole
    dataset's when drawing a part of it, so that a model keeps its colour.
    """
    colours = colours or model_colours(curves)
    swept_of = swept_parameters(curves)
    paths = []
    for (experiment, domain), frame in curves.group_by("experiment", "domain",
                                                       maintain_order=True):
        swept = swept_of[experiment]
        panels = _panels(frame, swept)
        fig, axes = _figure(len(panels), f"{experiment} — {domain}: learning curves")
        low, high = math.inf, 0.0
        for ax, (title, panel) in zip(axes, panels):
            for (_,), config in panel.group_by("config_index", maintain_order=True):
                config = smooth(config, window)
                first = config.row(0, named=True)
                colour = colours[first["model"]]
                episode = config["episode"].to_numpy()
                ax.fill_between(episode, config["steps_min"].to_numpy(),
                                config["steps_max"].to_numpy(), color=colour, alpha=0.15,
                                linewidth=0)
                ax.plot(episode, config["steps_median"].to_numpy(), color=colour,
                        linestyle=LINESTYLE.get(first["decision"], ":"),
                        label=_label(first, swept))
                low = min(low, config["steps_min"].min())
                high = max(high, config["steps_max"].max())
            ax.set_title(title)
            ax.set_xlabel("episode")
            ax.legend(fontsize="small")
        axes[0].set_ylabel(f"steps: median, min–max\n({window}-episode moving average)")
        if _wide(low, high):
            axes[0].set_yscale("log")
        _place(fig)
        paths.append(_save(fig, out / f"curves-{_file_part(experiment)}-{_file_part(domain)}.png"))
    return paths


def convergence_cdfs(sessions, out):
    """Write one CDF PNG per experiment x domain x criterion; return their paths."""
    colours = model_colours(sessions)
    swept_of = swept_parameters(sessions)
    paths = []
    for (experiment, domain, criterion), frame in sessions.group_by(
            "experiment", "domain", "criterion", maintain_order=True):
        swept = swept_of[experiment]
        panels = _panels(frame, swept)
        fig, axes = _figure(len(panels),
                            f"{experiment} — {domain}, {criterion}: steps to convergence",
                            sharex=True)
        converged = frame.filter(pl.col("converged"))["steps_to_convergence"]
        for ax, (title, panel) in zip(axes, panels):
            for (_,), config in panel.group_by("config_index", maintain_order=True):
                first = config.row(0, named=True)
                steps = config.filter(pl.col("converged"))["steps_to_convergence"].sort()
                fraction = [(i + 1) / config.height for i in range(len(steps))]
                label = _label(first, swept)
                if len(steps) == 0:
                    label += ": none converged"
                ax.step([0, *steps.to_list()], [0.0, *fraction], where="post",
                        color=colours[first["model"]],
                        linestyle=LINESTYLE.get(first["decision"], ":"), label=label)
            ax.set_title(title)
            ax.set_xlabel("steps to convergence")
            ax.set_ylim(0, 1.05)
            ax.legend(fontsize="small", loc="upper left")
        # symlog rather than log: a session can converge from its first episode (0 steps).
        if len(converged) and _wide(max(converged.min(), 1), converged.max()):
            axes[0].set_xscale("symlog", linthresh=1)
        axes[0].set_xlim(left=0)
        axes[0].set_ylabel("fraction of sessions converged")
        _place(fig)
        name = f"cdf-{_file_part(experiment)}-{_file_part(domain)}-{_file_part(criterion)}.png"
        paths.append(_save(fig, out / name))
    return paths


# Resamples and seed of the profiles' bootstrap: fixed, so that a figure is a function of the
# dataset alone. With 1000 resamples a band's 2.5 % tail rests on 25 curves: a Monte Carlo
# error of about sqrt(0.025 x 0.975 / 1000) = 0.5 percentage points of coverage.
PROFILE_RESAMPLES = 1000
PROFILE_SEED = 0
PROFILE_KEY = ["experiment", "domain", "criterion", "config_index", "model", "decision",
               *PARAMETERS]


def _profile_stream(seed, experiment, config_index, criterion):
    """A configuration's own random stream, so its band does not depend on what else the
    dataset holds or on the order configurations are read in."""
    key = zlib.crc32(f"{experiment}\0{config_index}\0{criterion}".encode())
    return np.random.default_rng([seed, key])


def profile_band(steps, sessions, rng, level=95, resamples=PROFILE_RESAMPLES):
    """The profile of one configuration and criterion with its pointwise bootstrap band.

    `steps` are the converged sessions' steps to convergence, `sessions` counts all of them.
    Returns `(x, fraction, lo, hi)`: `x` the distinct values of `steps`, ascending, and the
    fraction of ALL sessions with steps to convergence <= x, with the `level` % percentile
    band of that fraction over `resamples` resamples of the sessions with replacement.
    """
    x, counts = np.unique(np.asarray(steps), return_counts=True)
    fraction = np.cumsum(counts) / sessions
    # Resampling n sessions with replacement draws, for each distinct value (and for "not
    # converged"), how many resampled sessions have it: a multinomial with the observed
    # shares. Drawing those counts costs resamples x (distinct values), not x sessions.
    shares = np.append(counts, sessions - counts.sum()) / sessions
    draws = rng.multinomial(sessions, shares, size=resamples)[:, :-1]
    curves = np.cumsum(draws, axis=1) / sessions
    tail = (100.0 - level) / 2
    lo, hi = np.percentile(curves, [tail, 100.0 - tail], axis=0)
    return x, fraction, lo, hi


def profiles(sessions, level=95, resamples=PROFILE_RESAMPLES, seed=PROFILE_SEED):
    """Performance profiles of every configuration and criterion, as a polars DataFrame.

    One row per (configuration, criterion, distinct steps to convergence x) with the
    configuration columns of `PROFILE_KEY`, `sessions` (all of them), `converged`, `steps`
    (x), `fraction` (of all sessions converged within x steps, so it ends at converged /
    sessions, below 1 when some did not converge), `lo` and `hi` (the band, see
    `profile_band`). A configuration where nothing converged has one row with `steps` null
    and fraction, lo and hi 0.
    """
    if not 0.0 < level < 100.0:
        raise ValueError(f"the band's level must be within (0, 100) percent, got {level}")
    if resamples < 1:
        raise ValueError(f"the band needs at least one resample, got {resamples}")
    rows = []
    for _, config in sessions.group_by("experiment", "config_index", "criterion",
                                       maintain_order=True):
        first = config.row(0, named=True)
        key = {k: first[k] for k in PROFILE_KEY}
        steps = config.filter(pl.col("converged"))["steps_to_convergence"].to_numpy()
        counts = {"sessions": config.height, "converged": len(steps)}
        if len(steps) == 0:
            rows.append({**key, **counts, "steps": None, "fraction": 0.0, "lo": 0.0, "hi": 0.0})
            continue
        rng = _profile_stream(seed, first["experiment"], first["config_index"],
                              first["criterion"])
        for x, f, lo, hi in zip(*profile_band(steps, config.height, rng, level, resamples)):
            rows.append({**key, **counts, "steps": int(x), "fraction": float(f),
                         "lo": float(lo), "hi": float(hi)})
    schema = {**{k: sessions.schema[k] for k in PROFILE_KEY}, "sessions": pl.UInt32,
              "converged": pl.UInt32, "steps": pl.UInt64, "fraction": pl.Float64,
              "lo": pl.Float64, "hi": pl.Float64}
    return pl.DataFrame(rows, schema=schema, orient="row")


def draw_profiles(frame, swept, colours, title, level=95):
    """One figure of profiles (rows of `profiles` for one experiment x domain x criterion).

    The x axis is logarithmic from 1 step on, with a linear stretch between 0 and 1 (matplotlib's
    symlog) because a session that meets its criterion from the first episode converges in 0
    steps, which a plain log axis cannot show.
    """
    panels = _panels(frame, swept)
    fig, axes = _figure(len(panels), title, sharex=True)
    steps = frame["steps"].drop_nulls()
    right = 1.5 * max(steps.max() if len(steps) else 1, 1)
    for ax, (panel_title, panel) in zip(axes, panels):
        for (_,), config in panel.group_by("config_index", maintain_order=True):
            first = config.row(0, named=True)
            colour = colours[first["model"]]
            label = _label(first, swept)
            # From 0 steps (nothing converged yet) to the right edge, where the curve holds its
            # last level: the share that converged at all.
            if first["converged"] == 0:
                label += ": none converged"
                x, ys = [0, right], {c: [0.0, 0.0] for c in ("fraction", "lo", "hi")}
            else:
                x = [0, *config["steps"].to_list(), right]
                ys = {c: [0.0, *config[c].to_list(), config[c][-1]]
                      for c in ("fraction", "lo", "hi")}
            ax.fill_between(x, ys["lo"], ys["hi"], step="post", color=colour, alpha=0.2,
                            linewidth=0)
            ax.step(x, ys["fraction"], where="post", color=colour,
                    linestyle=LINESTYLE.get(first["decision"], ":"), label=label)
        ax.set_title(panel_title)
        ax.set_xlabel("steps to convergence")
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize="small", loc="best")
    axes[0].set_xscale("symlog", linthresh=1, linscale=0.3)
    axes[0].set_xlim(0, right)
    axes[0].set_ylabel(f"fraction of sessions converged\n({format_value(level)} % bootstrap band)")
    _place(fig)
    return fig


def performance_profiles(sessions, out, level=95, resamples=PROFILE_RESAMPLES,
                         seed=PROFILE_SEED, colours=None):
    """Write one profile PNG per experiment x domain x criterion; return their paths.

    `colours` as for `learning_curves`.
    """
    colours = colours or model_colours(sessions)
    swept_of = swept_parameters(sessions)
    data = profiles(sessions, level, resamples, seed)
    paths = []
    for (experiment, domain, criterion), frame in data.group_by(
            "experiment", "domain", "criterion", maintain_order=True):
        fig = draw_profiles(frame, swept_of[experiment], colours,
                            f"{experiment} — {domain}, {criterion}: performance profiles",
                            level)
        name = (f"profile-{_file_part(experiment)}-{_file_part(domain)}"
                f"-{_file_part(criterion)}.png")
        paths.append(_save(fig, out / name))
    return paths


# What `tics compare A B --format csv` writes besides the columns that name a cell: the
# contract the forest plot needs, then what it does not draw.
COMPARE_VALUES = ["statistic", "a", "a_lo", "a_hi", "b", "b_lo", "b_hi",
                  "ratio", "ratio_lo", "ratio_hi", "differs"]
COMPARE_UNDRAWN = ["experiment_b", "ci", "sessions_a", "not_converged_a", "sessions_b",
                   "not_converged_b", "diff_lo", "diff_hi"]
STATISTICS = ["p50", "p90", "p99", "iqm"]
# Cell columns printed bare in a row's label; any other is printed as `name = value`.
BARE = ["domain", "criterion", "decision", "model"]


def read_compare(path):
    """The CSV of `tics compare A B --format csv`, every column as text (empty cells null)."""
    return pl.read_csv(path, infer_schema=False)


def forest_rows(compare):
    """The forest plot's data from `read_compare`'s frame, cells in the CSV's order.

    Columns: `experiment`, `cell` (a label made of every column that names the cell, empty
    ones left out), `statistic`, `ratio`, `ratio_lo`, `ratio_hi` (Float64, null where the
    CSV has NA, `inf` kept) and `differs` (Boolean).
    """
    missing = [c for c in ["experiment", *COMPARE_VALUES] if c not in compare.columns]
    if missing:
        raise ValueError(f"not the CSV of `tics compare --format csv`: no column "
                         f"{', '.join(missing)}; write it with `tics compare A B --format csv`")
    bad = compare.filter(~pl.col("differs").is_in(["true", "false"]))
    if bad.height:
        raise ValueError(f"`differs` must be `true` or `false`, got {bad['differs'][0]!r} in "
                         f"row {compare['differs'].to_list().index(bad['differs'][0]) + 2}")
    names = [c for c in compare.columns
             if c not in COMPARE_VALUES + COMPARE_UNDRAWN + ["experiment", "value"]]
    parts = [
        # `tics compare` names the swept parameter in `parameter` and its value in `value`.
        pl.format("{} = {}", pl.col("parameter"), pl.col("value"))
        if c == "parameter" and "value" in compare.columns
        else pl.col(c) if c in BARE + ["other"]
        else pl.format(f"{c} = {{}}", pl.col(c))
        for c in names
    ]
    return compare.select(
        "experiment",
        pl.concat_str(parts, separator=", ", ignore_nulls=True).alias("cell"),
        "statistic",
        *(pl.col(c).cast(pl.Float64) for c in ("ratio", "ratio_lo", "ratio_hi")),
        (pl.col("differs") == "true").alias("differs"),
    )


DIFFERS_COLOUR, SAME_COLOUR = "tab:red", "0.35"


def _forest_limits(rows):
    values = np.array(rows.select("ratio", "ratio_lo", "ratio_hi").to_numpy(), dtype=float)
    values = values[np.isfinite(values) & (values > 0)]
    low = min(values.min(initial=1.0), 1.0) / 1.5
    high = max(values.max(initial=1.0), 1.0) * 1.5
    return low, high


def draw_forest(rows, title):
    """A forest plot of one experiment's `forest_rows`: a panel per statistic, a row per cell.

    Each row shows the ratio B / A and its interval on a log axis with a line at 1; the cells
    whose difference excludes zero are red and filled, the others grey and hollow. An
    interval that leaves the axis (open, 0 or infinite) ends in an arrow head at the edge; a
    ratio that is NA is written as such.
    """
    statistics = list(dict.fromkeys(rows["statistic"].to_list()))
    statistics.sort(key=lambda s: STATISTICS.index(s) if s in STATISTICS else len(STATISTICS))
    cells = list(dict.fromkeys(rows["cell"].to_list()))
    y_of = {cell: len(cells) - 1 - i for i, cell in enumerate(cells)}
    low, high = _forest_limits(rows)
    fig, axes = plt.subplots(1, len(statistics), sharey=True, squeeze=False,
                             figsize=(2.2 + 2.6 * len(statistics), 1.2 + 0.24 * len(cells)),
                             layout="constrained")
    fig.suptitle(title)
    for ax, statistic in zip(axes.flat, statistics):
        for r in rows.filter(pl.col("statistic") == statistic).iter_rows(named=True):
            y = y_of[r["cell"]]
            if r["ratio"] is None:
                ax.text(1.0, y, "NA", ha="center", va="center", fontsize="small",
                        bbox={"facecolor": "white", "edgecolor": "none", "pad": 1})
                continue
            colour = DIFFERS_COLOUR if r["differs"] else SAME_COLOUR
            point = min(max(r["ratio"], low), high)
            left = low if r["ratio_lo"] is None else min(max(r["ratio_lo"], low), high)
            right = high if r["ratio_hi"] is None else min(max(r["ratio_hi"], low), high)
            ax.plot([left, right], [y, y], color=colour, linewidth=1.2)
            for edge, marker in ((left, "<"), (right, ">")):
                if edge in (low, high):
                    ax.plot([edge], [y], marker=marker, color=colour, markersize=5)
            ax.plot([point], [y], marker="o", color=colour, markersize=5,
                    markerfacecolor=colour if r["differs"] else "white", linestyle="none")
        ax.axvline(1.0, color="black", linewidth=0.8, linestyle="--")
        ax.set_xscale("log")
        ax.set_xlim(low, high)
        # Ratios near 1 span less than a decade: label 1-2-5 steps in plain numbers, as
        # log axes otherwise label only powers of ten or crowd `4 x 10^-1` at every minor tick.
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_title(statistic)
        ax.set_xlabel("ratio B / A")
        ax.grid(axis="x", which="major", alpha=0.3)
    first = axes.flat[0]
    first.set_yticks(range(len(cells)), list(reversed(cells)), fontsize="small")
    first.set_ylim(-0.7, len(cells) - 0.3)
    first.plot([], [], marker="o", color=DIFFERS_COLOUR, linestyle="none",
               label="interval of the difference excludes 0")
    first.plot([], [], marker="o", color=SAME_COLOUR, markerfacecolor="white",
               linestyle="none", label="consistent with no difference")
    fig.legend(loc="outside lower center", ncols=2, fontsize="small")
    return fig


def forest_plots(compare, out):
    """Write one forest PNG per experiment of a `tics compare` CSV; return their paths."""
    rows = forest_rows(compare)
    paths = []
    for (experiment,), frame in rows.group_by("experiment", maintain_order=True):
        fig = draw_forest(frame, f"{experiment}: B / A with its interval")
        paths.append(_save(fig, out / f"forest-{_file_part(experiment)}.png"))
    return paths


def _save(fig, path):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, nargs="?",
                        help="dataset written by `tics sweep --out DIR`")
    parser.add_argument("--out", type=Path, required=True, help="folder for the PNG files")
    parser.add_argument("--window", type=int, default=100,
                        help="moving-average window in episodes (default 100)")
    parser.add_argument("--compare", type=Path, metavar="CSV",
                        help="also draw forest plots of `tics compare A B --format csv`")
    args = parser.parse_args(argv)
    if args.dir is None and args.compare is None:
        parser.error("give a dataset DIR, a --compare CSV, or both")
    args.out.mkdir(parents=True, exist_ok=True)
    paths = []
    if args.dir is not None:
        sessions = scan_sessions(args.dir).collect()
        paths += learning_curves(scan_curves(args.dir).collect(), args.out, args.window)
        paths += convergence_cdfs(sessions, args.out)
        paths += performance_profiles(sessions, args.out)
    if args.compare is not None:
        try:
            paths += forest_plots(read_compare(args.compare), args.out)
        except ValueError as error:
            parser.exit(2, f"{parser.prog}: {args.compare}: {error}\n")
    for path in paths:
        print(path)


if __name__ == "__main__":
    main()
