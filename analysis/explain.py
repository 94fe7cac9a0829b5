"""Pictures of what the learner learned, from a results directory's snapshots (SPEC §5.1).

    python analysis/explain.py DIR --out FIGDIR [--experiment NAME] [--config N] [--session S]

`DIR` is written by `tics sweep` with `snapshot-episodes` in an experiment, or by
`tics run --snapshot-episodes 1,10,100 --snapshots-out DIR`. For each snapshotted
configuration (or the one chosen) it writes:

* `policy-EXPERIMENT-config-NNNN-session-S.png` — on grid tasks (maze maps, FrozenLake,
  CliffWalking): one map per snapshot episode with the Task Model's greedy action per cell as
  an arrow, shaded by its confidence κ (SPEC §4.4), a dot where the greedy choice is tied,
  and beside them the teacher's preferred action π_T* (SPEC §2.3);
* `meaning-...png` — for models with PU or RU: the Instruction Model's meaning matrix,
  signal × action, softmax of p_I, one heatmap per snapshot episode, signals ordered by the
  action the teacher means by them, that action boxed (a learner that has understood shows a
  boxed diagonal);
* `arbitration-EXPERIMENT-config-NNNN.png` — per episode, the share of steps in which the
  Instruction Model decided, one line per snapshotted session.

The numbers behind each picture are plain functions, importable as the figures are:
`load(dir)` (or `load(tics.run(..., snapshot_episodes=[1, 10, 100]))`), `greedy_actions(preferences)`, `meaning_matrix(signal_preferences)`,
`arbitration_share(snapshots, ...)`; the figures are `policy_figure`, `meaning_figure` and
`arbitration_figure`, each returning a matplotlib Figure. The columns are documented in
analysis/README.md, "The dataset".
"""

import argparse
import json
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402
import polars as pl  # noqa: E402
import pyarrow as pa  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

# An action's arrow by its name: (dx, dy) with y up; unknown names get no arrow.
DIRECTIONS = {
    "north": (0, 1), "up": (0, 1),
    "south": (0, -1), "down": (0, -1),
    "east": (1, 0), "right": (1, 0),
    "west": (-1, 0), "left": (-1, 0),
}
PANEL_COLUMNS = 5


@dataclass
class Snapshots:
    """A directory's snapshots: the rows of every file, and per configuration what its
    footer says (action names, grid, what the snapshots were made with)."""

    rows: pl.DataFrame
    # (experiment, config_index) -> {"actions": [...], "grid": dict or None, "spec": str}
    configs: dict = field(default_factory=dict)

    def keys(self):
        """The snapshotted configurations, as (experiment, config_index), in order."""
        return sorted(self.configs)

    def select(self, experiment=None, config_index=None, session=None):
        """The rows of one configuration (the first when not given) and session (all when
        not given), with the configuration's key."""
        key = _key(self, experiment, config_index)
        frame = self.rows.filter((pl.col("experiment") == key[0])
                                 & (pl.col("config_index") == key[1]))
        if session is not None:
            frame = frame.filter(pl.col("session") == session)
            if frame.is_empty():
                sessions = sorted(self.rows.filter(
                    (pl.col("experiment") == key[0]) & (pl.col("config_index") == key[1])
                )["session"].unique().to_list())
                raise ValueError(f"session {session} of {key[0]}/config-{key[1]:04d} was not "
                                 f"snapshotted; its snapshotted sessions are {sessions}")
        return key, frame


def _key(snapshots, experiment, config_index):
    keys = [k for k in snapshots.keys()
            if (experiment is None or k[0] == experiment)
            and (config_index is None or k[1] == config_index)]
    if not keys:
        raise ValueError(f"no snapshots of experiment {experiment!r}, config_index "
                         f"{config_index!r}; there are {snapshots.keys()}")
    return keys[0]


def _config_of(meta):
    grid = meta.get("tics.grid")
    return {
        "actions": json.loads(meta.get("tics.actions", "[]")),
        "grid": json.loads(grid) if grid else None,
        "spec": meta.get("tics.snapshot", ""),
    }


def load(source):
    """The snapshots of a results directory (`DIR/snapshots/experiment=NAME/*.parquet`), or of
    a `tics.run(..., snapshot_episodes=[...])` result (or its `snapshots` table), taken as
    experiment `run`."""
    table = getattr(source, "snapshots", source)
    if isinstance(table, pa.Table):
        meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
        if table.num_rows == 0 or "tics.snapshot" not in meta:
            raise ValueError("this table holds no snapshots: run tics.run with "
                             "snapshot_episodes=[1, 10, 100]")
        frame = pl.from_arrow(table).with_columns(pl.lit("run").alias("experiment"))
        return Snapshots(frame, {("run", int(meta.get("tics.config_index", "0"))):
                                 _config_of(meta)})
    if table is None:
        raise ValueError("this result holds no snapshots: run tics.run with "
                         "snapshot_episodes=[1, 10, 100]")
    directory = source
    root = Path(directory) / "snapshots"
    files = sorted(root.glob("experiment=*/*.parquet"))
    if not files:
        raise FileNotFoundError(
            f"{directory} has no snapshots ({root}/experiment=NAME/*.parquet): add "
            "`snapshot-episodes = [1, 10, 100]` to an experiment of the sweep, or run "
            "`tics run --snapshot-episodes 1,10,100 --snapshots-out DIR`")
    frames, configs = [], {}
    for path in files:
        experiment = path.parent.name.removeprefix("experiment=")
        table = pq.read_table(path)
        meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
        frame = pl.from_arrow(table).with_columns(pl.lit(experiment).alias("experiment"))
        frames.append(frame)
        configs[(experiment, int(meta.get("tics.config_index", "0")))] = _config_of(meta)
    return Snapshots(pl.concat(frames, how="diagonal_relaxed"), configs)


def softmax(preferences):
    """Row-wise softmax of a 2-D array of preferences, in float64."""
    x = np.asarray(preferences, dtype=np.float64)
    z = np.exp(x - x.max(axis=1, keepdims=True))
    return z / z.sum(axis=1, keepdims=True)


def greedy_actions(preferences):
    """Per row of `preferences` (states × actions), the greedy action and the confidence κ.

    κ = top1 − top2 of the softmax policy (SPEC §4.4), 0 when tied. The greedy action is
    the one with the largest preference; where several share it the SPEC breaks the tie
    uniformly at random at each step, so no one action is the learner's: it is -1 there.
    """
    x = np.asarray(preferences, dtype=np.float64)
    policy = softmax(x)
    top = np.sort(policy, axis=1)
    kappa = top[:, -1] - top[:, -2]
    best = x.max(axis=1, keepdims=True)
    tied = (x == best).sum(axis=1) > 1
    greedy = np.where(tied, -1, x.argmax(axis=1))
    return greedy, np.where(tied, 0.0, kappa)


def meaning_matrix(signal_preferences):
    """The Instruction Model's meaning matrix, signal × action: softmax of p_I per signal."""
    return softmax(signal_preferences)


def table(snapshots, name, experiment=None, config_index=None, session=0, episode=None):
    """One snapshotted table as a 2-D array (rows × actions; a value table as one column),
    at `episode` (0-based; the last snapshot when not given)."""
    _, frame = snapshots.select(experiment, config_index, session)
    frame = frame.filter(pl.col("table") == name)
    if frame.is_empty():
        raise ValueError(f"no table {name!r} in these snapshots (the model has none)")
    if episode is None:
        episode = frame["episode"].max()
    frame = frame.filter(pl.col("episode") == episode).sort(["index", "action"])
    if frame["action"].null_count() == frame.height:
        return frame["value"].to_numpy()[:, None]
    n = frame["action"].max() + 1
    return frame["value"].to_numpy().reshape(-1, n)


def snapshot_episodes(snapshots, experiment=None, config_index=None, session=0):
    """The episodes (0-based) at whose ends the tables were copied, in order."""
    _, frame = snapshots.select(experiment, config_index, session)
    frame = frame.filter(pl.col("table") == "preference")
    return sorted(frame["episode"].unique().to_list())


def teacher_actions(snapshots, experiment=None, config_index=None, session=0):
    """π_T*(s) per environment state."""
    _, frame = snapshots.select(experiment, config_index, session)
    return frame.filter(pl.col("table") == "teacher").sort("index")["action"].to_numpy()


def signal_meanings(snapshots, experiment=None, config_index=None, session=0):
    """Per signal, the action the teacher means by it (drawn per session, SPEC §3)."""
    _, frame = snapshots.select(experiment, config_index, session)
    return frame.filter(pl.col("table") == "meaning").sort("index")["action"].to_numpy()


def arbitration_share(snapshots, experiment=None, config_index=None):
    """Per snapshotted session and episode (0-based), the share of the episode's steps in
    which the Instruction Model decided: columns `session`, `episode`, `im_share`."""
    _, frame = snapshots.select(experiment, config_index)
    return (frame.filter(pl.col("table") == "im_share")
            .select("session", "episode", pl.col("value").alias("im_share"))
            .sort(["session", "episode"]))


def _title(snapshots, key, session=None):
    frame = snapshots.rows.filter((pl.col("experiment") == key[0])
                                  & (pl.col("config_index") == key[1]))
    first = frame.row(0, named=True)
    decision = f" ({first['decision']})" if first.get("decision") else ""
    where = f", session {session}" if session is not None else ""
    return f"{first['domain']} {first['model']}{decision} — {key[0]}/config-{key[1]:04d}{where}"


def _grid_axes(ax, grid):
    rows, cols = grid["rows"], grid["cols"]
    ax.set_xlim(-0.5, cols - 0.5)
    ax.set_ylim(rows - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for r, c in grid["walls"]:
        ax.add_patch(plt.Rectangle((c - 0.5, r - 0.5), 1, 1, color="#444"))
    cells = grid["cells"]
    for s in grid.get("goals", []):
        r, c = cells[s]
        ax.add_patch(plt.Rectangle((c - 0.5, r - 0.5), 1, 1, color="#9bd89b"))
        ax.text(c, r, "G", ha="center", va="center", fontsize=8, color="#1a5e1a")
    for s in grid.get("failures", []):
        r, c = cells[s]
        ax.add_patch(plt.Rectangle((c - 0.5, r - 0.5), 1, 1, color="#e8a0a0"))


def _arrows(ax, grid, actions, greedy, shade, cmap, skip=()):
    """An arrow per cell for `greedy` (dots where -1), coloured by `shade` in [0, 1]."""
    colours = plt.get_cmap(cmap)
    for s, (r, c) in enumerate(grid["cells"]):
        if s in skip:
            continue
        a = int(greedy[s])
        colour = colours(0.25 + 0.75 * float(np.clip(shade[s], 0.0, 1.0)))
        direction = DIRECTIONS.get(actions[a].lower()) if a >= 0 and a < len(actions) else None
        if a < 0:
            ax.plot(c, r, ".", color="#888", markersize=3)
        elif direction is None:
            ax.text(c, r, actions[a][:2], ha="center", va="center", fontsize=6, color=colour)
        else:
            dx, dy = direction
            ax.arrow(c - 0.3 * dx, r + 0.3 * dy, 0.6 * dx, -0.6 * dy, width=0.06,
                     head_width=0.3, head_length=0.25, length_includes_head=True,
                     color=colour)


def policy_figure(snapshots, experiment=None, config_index=None, session=0):
    """The Task Model's greedy action per cell at each snapshot episode, shaded by κ, and
    the teacher's preferred action π_T*; for grid tasks only (ValueError otherwise)."""
    key, _ = snapshots.select(experiment, config_index, session)
    about = snapshots.configs[key]
    grid = about["grid"]
    if grid is None:
        raise ValueError(f"{key[0]}/config-{key[1]:04d}: the task lies on no grid (a maze map, "
                         "or a task file whose states are named rRcC), so it has no map to draw")
    episodes = snapshot_episodes(snapshots, *key, session)
    teacher = teacher_actions(snapshots, *key, session)
    # A step into a goal or a failure ends the episode: no one acts there.
    skip = set(grid.get("failures", [])) | set(grid.get("goals", []))
    panels = len(episodes) + 1
    cols = min(panels, PANEL_COLUMNS)
    rows = -(-panels // cols)
    aspect = grid["rows"] / max(grid["cols"], 1)
    fig, axes = plt.subplots(rows, cols, figsize=(2.8 * cols, 2.8 * rows * aspect + 0.9),
                             squeeze=False, layout="constrained")
    for ax in axes.flat[panels:]:
        ax.set_visible(False)
    for ax, episode in zip(axes.flat, episodes):
        greedy, kappa = greedy_actions(table(snapshots, "preference", *key, session, episode))
        _grid_axes(ax, grid)
        _arrows(ax, grid, about["actions"], greedy, kappa, "Blues", skip)
        ax.set_title(f"after episode {episode + 1}", fontsize=9)
    ax = axes.flat[len(episodes)]
    _grid_axes(ax, grid)
    _arrows(ax, grid, about["actions"], teacher, np.ones(len(teacher)), "Greys", skip)
    ax.set_title("teacher's π_T*", fontsize=9)
    fig.suptitle(_title(snapshots, key, session) + "\nTask Model's greedy action, darker = "
                 "more confident (κ); dot: tied", fontsize=9)
    return fig


def meaning_figure(snapshots, experiment=None, config_index=None, session=0):
    """The meaning matrix (softmax of p_I, signal × action) at each snapshot episode, signals
    ordered by the action the teacher means by them, that action boxed; for models with PU
    or RU only (ValueError otherwise)."""
    key, frame = snapshots.select(experiment, config_index, session)
    if frame.filter(pl.col("table") == "signal_preference").is_empty():
        raise ValueError(f"{key[0]}/config-{key[1]:04d}: the model has no Instruction Model "
                         "(PU or RU), so no meaning matrix")
    actions = snapshots.configs[key]["actions"]
    truth = signal_meanings(snapshots, *key, session)
    order = np.argsort(truth, kind="stable")
    episodes = snapshot_episodes(snapshots, *key, session)
    cols = min(len(episodes), PANEL_COLUMNS)
    rows = -(-len(episodes) // cols)
    n_signals = len(truth)
    height = max(2.4, 0.25 * n_signals) + 1.2
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols + 1.2, height * rows + 0.6),
                             squeeze=False, layout="constrained")
    for ax in axes.flat[len(episodes):]:
        ax.set_visible(False)
    image = None
    for ax, episode in zip(axes.flat, episodes):
        matrix = meaning_matrix(table(snapshots, "signal_preference", *key, session, episode))
        image = ax.imshow(matrix[order], vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
        for row, signal in enumerate(order):
            ax.add_patch(plt.Rectangle((truth[signal] - 0.5, row - 0.5), 1, 1, fill=False,
                                       edgecolor="red", linewidth=1.5))
        ax.set_xticks(range(len(actions)))
        ax.set_xticklabels(actions, rotation=60, fontsize=6)
        ax.set_yticks(range(n_signals))
        ax.set_yticklabels([f"i{s}" for s in order], fontsize=6)
        ax.set_title(f"after episode {episode + 1}", fontsize=9)
    fig.colorbar(image, ax=axes, shrink=0.8, label="π_I(i, a)")
    fig.suptitle(_title(snapshots, key, session) + "\nmeaning of each signal (softmax of p_I); "
                 "red box: the action the teacher means", fontsize=9)
    return fig


def arbitration_figure(snapshots, experiment=None, config_index=None):
    """Per episode, the share of steps in which the Instruction Model decided, one line per
    snapshotted session and their mean."""
    key, _ = snapshots.select(experiment, config_index)
    shares = arbitration_share(snapshots, *key)
    fig, ax = plt.subplots(figsize=(6.4, 3.4), layout="constrained")
    sessions = shares["session"].unique().sort().to_list()
    for s in sessions:
        mine = shares.filter(pl.col("session") == s)
        ax.plot(mine["episode"] + 1, mine["im_share"], linewidth=0.8, alpha=0.6,
                label=f"session {s}")
    mean = shares.group_by("episode").agg(pl.col("im_share").mean()).sort("episode")
    ax.plot(mean["episode"] + 1, mean["im_share"], color="black", linewidth=1.6,
            label="mean")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("episode")
    ax.set_ylabel("share of steps")
    if shares["episode"].max() >= 20:
        ax.set_xscale("log")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(_title(snapshots, key) + "\nsteps in which the Instruction Model decided",
                 fontsize=9)
    return fig


def _file_part(name):
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


def pictures(snapshots, key, session=0):
    """The pictures of configuration `key` = (experiment, config_index): a list of
    (file name, caption, draw), `draw()` returning the Figure. The policy map needs a grid,
    the meaning matrix and the arbitration share an Instruction Model (without one the share
    is 0 in every episode, nothing to look at)."""
    stem = f"{_file_part(key[0])}-config-{key[1]:04d}"
    _, frame = snapshots.select(*key)
    interprets = not frame.filter(pl.col("table") == "meaning").is_empty()
    out = []
    if snapshots.configs[key]["grid"] is not None:
        out.append((f"policy-{stem}-session-{session}.png",
                    f"{key[0]}/config-{key[1]:04d}, session {session}: the Task Model's greedy "
                    "action per cell at each snapshot, shaded by its confidence κ, beside the "
                    "teacher's preferred action",
                    lambda: policy_figure(snapshots, *key, session)))
    if interprets:
        out.append((f"meaning-{stem}-session-{session}.png",
                    f"{key[0]}/config-{key[1]:04d}, session {session}: the Instruction Model's "
                    "meaning matrix (softmax of p_I, signal × action) at each snapshot; red "
                    "boxes: the action the teacher means by each signal",
                    lambda: meaning_figure(snapshots, *key, session)))
        out.append((f"arbitration-{stem}.png",
                    f"{key[0]}/config-{key[1]:04d}: per episode, the share of steps in which "
                    "the Instruction Model decided, per snapshotted session",
                    lambda: arbitration_figure(snapshots, *key)))
    return out


def write_figures(snapshots, out, experiment=None, config_index=None, session=0):
    """Every picture of the chosen configurations (all when not given) as PNG files in
    `out`; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for key in snapshots.keys():
        if (experiment is not None and key[0] != experiment) or (
                config_index is not None and key[1] != config_index):
            continue
        for name, _, draw in pictures(snapshots, key, session):
            fig = draw()
            fig.savefig(out / name, dpi=110)
            plt.close(fig)
            paths.append(out / name)
    return paths


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="results directory with snapshots")
    parser.add_argument("--out", type=Path, required=True, help="folder for the PNG files")
    parser.add_argument("--experiment", help="only this experiment's configurations")
    parser.add_argument("--config", type=int, metavar="N",
                        help="only the configuration of this config_index")
    parser.add_argument("--session", type=int, default=0,
                        help="the snapshotted session to draw (default 0)")
    args = parser.parse_args(argv)
    try:
        snapshots = load(args.dir)
        paths = write_figures(snapshots, args.out, args.experiment, args.config, args.session)
    except (FileNotFoundError, ValueError) as error:
        print(f"{parser.prog}: error: {error}", file=sys.stderr)
        return 2
    if not paths:
        print(f"{parser.prog}: error: no snapshotted configuration matches --experiment "
              f"{args.experiment} --config {args.config}; there are {snapshots.keys()}",
              file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
