"""Figures in the paper's style from a `tics sweep` dataset, written as PNG files.

    python analysis/plots.py DIR --out FIGDIR [--window 100]

* `curves-EXPERIMENT-DOMAIN.png`: learning curves, one panel per value of the experiment's
  swept parameter; per configuration the median steps per episode with a min-max band over
  sessions, both smoothed with a moving average over `--window` episodes; one colour per
  model, dashed for `im-only` decision; log y axis when the curves span more than a decade.
* `cdf-EXPERIMENT-DOMAIN-CRITERION.png`: cumulative distribution of steps to convergence per
  model, as a fraction of all sessions (so a curve that stops below 1 shows the sessions that
  did not converge), same panels and colours.
"""

import argparse
import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import polars as pl  # noqa: E402

from tables import format_value, scan_curves, scan_sessions, swept_parameters  # noqa: E402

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
    """`model (decision)`, plus any further swept parameters that tell configurations apart."""
    extra = ", ".join(f"{p} = {format_value(config[p])}" for p in swept[1:])
    return f"{config['model']} ({config['decision']})" + (f", {extra}" if extra else "")


def _figure(n_panels, title, sharex=False):
    cols = min(n_panels, PANEL_COLUMNS)
    rows = math.ceil(n_panels / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.8 * cols, 3.6 * rows), squeeze=False,
                             sharex=sharex, sharey=True, layout="constrained")
    for ax in axes.flat[n_panels:]:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig, axes.flat


def _wide(low, high):
    return low > 0 and high / low > LOG_RATIO


def smooth(config, window):
    """One configuration's curve in episode order, its median, min and max replaced by their
    trailing moving average over `window` episodes (fewer at the start)."""
    return config.sort("episode").with_columns(
        pl.col(c).rolling_mean(window, min_samples=1)
        for c in ("steps_median", "steps_min", "steps_max")
    )


def learning_curves(curves, out, window=100):
    """Write one learning-curve PNG per experiment x domain; return their paths."""
    colours = model_colours(curves)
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
        name = f"cdf-{_file_part(experiment)}-{_file_part(domain)}-{_file_part(criterion)}.png"
        paths.append(_save(fig, out / name))
    return paths


def _save(fig, path):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="dataset written by `tics sweep --out DIR`")
    parser.add_argument("--out", type=Path, required=True, help="folder for the PNG files")
    parser.add_argument("--window", type=int, default=100,
                        help="moving-average window in episodes (default 100)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    paths = learning_curves(scan_curves(args.dir).collect(), args.out, args.window)
    paths += convergence_cdfs(scan_sessions(args.dir).collect(), args.out)
    for path in paths:
        print(path)


if __name__ == "__main__":
    main()
