"""analysis/explain.py on snapshots written by the real `tics sweep` (SPEC §5.1): the numbers
behind each picture, computed here again from the recorded tables with numpy, and the
pictures drawn from them.
"""

import subprocess
import sys

import matplotlib
import numpy as np
import polars as pl
import pytest

import explain
from conftest import ANALYSIS, run

EXPLAIN = ANALYSIS / "explain.py"
EPISODES = 120
SNAPSHOTS = [1, 10, 120]

# A 3 × 3 lake in the Gymnasium converter's naming: start top left, a hole in the middle,
# the goal bottom right (absorbing: its own steps fail, as the converter writes them).
LAKE = """\
tics-task = 1
name = "lake3"
actions = ["Left", "Down", "Right", "Up"]
states = 9
state-names = ["r0c0", "r0c1", "r0c2", "r1c0", "r1c1", "r1c2", "r2c0", "r2c1", "r2c2"]
starts = [0]
criteria = [{ name = "optimal", slack = 0 }]
next = [
  [0, 3, 1, 0], [0, 4, 2, 1], [1, 5, 2, 2],
  [3, 6, 4, 0], [4, 4, 4, 4], [4, 8, 5, 2],
  [6, 6, 7, 3], [6, 7, 8, 4], [8, 8, 8, 8],
]
reward = [
  [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0],
  [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0],
  [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0],
]
outcome = ["cccc", "cfcc", "cccc", "ccfc", "ffff", "fscc", "cccc", "ccsf", "ffff"]
"""

SWEEP = f"""\
name = "explained"
seed = 5
[defaults]
sessions = 8
episodes = {EPISODES}
stable-episodes = 5
max-steps = 200
snapshot-episodes = {SNAPSHOTS}
snapshot-sessions = 3
[[experiment]]
name = "maze"
domain = "maze"
model = ["RL+FB+PU", "RL"]
[[experiment]]
name = "sorting"
domain = "sorting"
model = "FB+RU"
signals-per-action = 2
[[experiment]]
name = "lake"
domain = "task"
task = "lake3.toml"
model = "FB+PU"
"""


@pytest.fixture(scope="session")
def snapshot_results(tics, tmp_path_factory):
    """`tics sweep` of SWEEP: maze RL+FB+PU and RL, sorting FB+RU with two signals per action,
    and a 3 × 3 lake task file, each with snapshots of 3 sessions."""
    folder = tmp_path_factory.mktemp("explained")
    (folder / "lake3.toml").write_text(LAKE)
    (folder / "sweep.toml").write_text(SWEEP)
    out = folder / "out"
    run(tics, "sweep", folder / "sweep.toml", "--out", out)
    return out


@pytest.fixture(scope="session")
def snaps(snapshot_results):
    return explain.load(snapshot_results)


def key_of(snaps, experiment, model):
    for key in snaps.keys():
        if key[0] == experiment and snaps.select(*key)[1]["model"][0] == model:
            return key
    raise AssertionError(f"no {experiment} {model}")


def recorded(snaps, key, table, session, episode):
    """A table straight from the rows, as a dict (index, action) -> value."""
    _, frame = snaps.select(*key, session)
    frame = frame.filter((pl.col("table") == table) & (pl.col("episode") == episode))
    return {(r["index"], r["action"]): r["value"] for r in frame.iter_rows(named=True)}


def as_matrix(entries):
    rows = 1 + max(i for i, _ in entries)
    cols = 1 + max(a for _, a in entries)
    m = np.full((rows, cols), np.nan)
    for (i, a), v in entries.items():
        m[i, a] = v
    assert not np.isnan(m).any()
    return m


def test_load_reads_every_snapshotted_configuration(snaps):
    assert len(snaps.keys()) == 4
    for key in snaps.keys():
        _, frame = snaps.select(*key)
        assert sorted(frame["session"].unique().to_list()) == [0, 1, 2]
        episodes = frame.filter(pl.col("table") == "preference")["episode"].unique().sort()
        assert episodes.to_list() == [k - 1 for k in SNAPSHOTS]
        assert snaps.configs[key]["spec"] == "episodes=1,10,120;sessions=3"
    assert snaps.configs[key_of(snaps, "maze", "RL")]["actions"] == [
        "North", "East", "South", "West"]


def test_greedy_actions_and_confidence_follow_the_spec():
    prefs = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 1.0], [0.2, 0.9, -0.3]])
    greedy, kappa = explain.greedy_actions(prefs)
    assert greedy.tolist() == [-1, -1, 1]
    z = np.exp([0.2, 0.9, -0.3])
    pi = np.sort(z / z.sum())
    assert kappa[:2].tolist() == [0.0, 0.0]
    assert kappa[2] == pytest.approx(pi[-1] - pi[-2])


def test_greedy_actions_of_the_recorded_preferences(snaps):
    for key in snaps.keys():
        for session in range(3):
            for episode in [k - 1 for k in SNAPSHOTS]:
                m = as_matrix(recorded(snaps, key, "preference", session, episode))
                greedy, kappa = explain.greedy_actions(
                    explain.table(snaps, "preference", *key, session, episode))
                for s, row in enumerate(m):
                    best = np.flatnonzero(row == row.max())
                    want = best[0] if len(best) == 1 else -1
                    assert greedy[s] == want, (key, session, episode, s, row)
                    e = np.exp(row - row.max())
                    top = np.sort(e / e.sum())
                    assert kappa[s] == pytest.approx(0.0 if want < 0 else top[-1] - top[-2])


def test_the_maze_learner_ends_up_near_the_teacher(snaps):
    """RL+FB+PU on the maze learns: at the last snapshot most states' greedy action is one
    the teacher would take (π_T*), far more than at the first."""
    key = key_of(snaps, "maze", "RL+FB+PU")
    teacher = explain.teacher_actions(snaps, *key, 0)
    agree = []
    for episode in (0, EPISODES - 1):
        greedy, _ = explain.greedy_actions(explain.table(snaps, "preference", *key, 0, episode))
        agree.append(np.mean(greedy == teacher))
    assert agree[1] > 0.6 and agree[1] > agree[0] + 0.3, agree


def test_meaning_matrix_is_the_softmax_of_the_recorded_signal_preferences(snaps):
    for experiment, model in [("maze", "RL+FB+PU"), ("sorting", "FB+RU"), ("lake", "FB+PU")]:
        key = key_of(snaps, experiment, model)
        for episode in [k - 1 for k in SNAPSHOTS]:
            p = as_matrix(recorded(snaps, key, "signal_preference", 1, episode))
            e = np.exp(p - p.max(axis=1, keepdims=True))
            want = e / e.sum(axis=1, keepdims=True)
            got = explain.meaning_matrix(
                explain.table(snaps, "signal_preference", *key, 1, episode))
            np.testing.assert_allclose(got, want, rtol=1e-12)
            np.testing.assert_allclose(got.sum(axis=1), 1.0)
    # Two signals per action in sorting: 16 signals, each action meant by two.
    key = key_of(snaps, "sorting", "FB+RU")
    truth = explain.signal_meanings(snaps, *key, 0)
    assert sorted(truth.tolist()) == sorted(list(range(8)) * 2)
    # The maze learner has understood every signal by the end.
    key = key_of(snaps, "maze", "RL+FB+PU")
    final = explain.meaning_matrix(explain.table(snaps, "signal_preference", *key, 0))
    assert final.argmax(axis=1).tolist() == explain.signal_meanings(snaps, *key, 0).tolist()


def test_arbitration_share_is_the_recorded_share_per_episode(snaps, snapshot_results):
    key = key_of(snaps, "maze", "RL+FB+PU")
    shares = explain.arbitration_share(snaps, *key)
    assert shares.height == 3 * EPISODES
    assert shares["im_share"].min() >= 0.0 and shares["im_share"].max() <= 1.0
    # The first episode starts with both models at 0: the Task Model decides its first step.
    first = shares.filter(pl.col("episode") == 0)["im_share"]
    assert (first < 1.0).all()
    assert shares["im_share"].mean() > 0.3
    rl = explain.arbitration_share(snaps, *key_of(snaps, "maze", "RL"))
    assert rl.height == 3 * EPISODES and rl["im_share"].max() == 0.0


def _arrows(ax):
    return [p for p in ax.patches if isinstance(p, matplotlib.patches.FancyArrow)]


def test_policy_figure_draws_an_arrow_per_untied_cell(snaps):
    key = key_of(snaps, "maze", "RL+FB+PU")
    fig = explain.policy_figure(snaps, *key, 2)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == len(SNAPSHOTS) + 1
    grid = snaps.configs[key]["grid"]
    skip = set(grid["goals"]) | set(grid["failures"])
    for ax, episode in zip(panels, [k - 1 for k in SNAPSHOTS]):
        greedy, _ = explain.greedy_actions(explain.table(snaps, "preference", *key, 2, episode))
        want = sum(1 for s, a in enumerate(greedy) if a >= 0 and s not in skip)
        assert len(_arrows(ax)) == want
    assert len(_arrows(panels[-1])) == len(grid["cells"]) - len(skip)
    matplotlib.pyplot.close(fig)


def test_the_task_files_grid_comes_from_its_state_names(snaps):
    key = key_of(snaps, "lake", "FB+PU")
    grid = snaps.configs[key]["grid"]
    assert (grid["rows"], grid["cols"]) == (3, 3)
    assert grid["cells"] == [[r, c] for r in range(3) for c in range(3)]
    assert grid["walls"] == []
    assert grid["goals"] == [8] and grid["failures"] == [4]
    fig = explain.policy_figure(snaps, *key)
    matplotlib.pyplot.close(fig)
    assert snaps.configs[key_of(snaps, "sorting", "FB+RU")]["grid"] is None


def test_meaning_figure_shows_the_matrix_in_the_teachers_order(snaps):
    key = key_of(snaps, "sorting", "FB+RU")
    fig = explain.meaning_figure(snaps, *key, 1)
    images = [ax.images[0] for ax in fig.axes if ax.images]
    assert len(images) == len(SNAPSHOTS)
    truth = explain.signal_meanings(snaps, *key, 1)
    order = np.argsort(truth, kind="stable")
    for image, episode in zip(images, [k - 1 for k in SNAPSHOTS]):
        matrix = explain.meaning_matrix(
            explain.table(snaps, "signal_preference", *key, 1, episode))
        np.testing.assert_allclose(np.asarray(image.get_array()), matrix[order])
    matplotlib.pyplot.close(fig)


def test_arbitration_figure_plots_each_session_and_the_mean(snaps):
    key = key_of(snaps, "lake", "FB+PU")
    fig = explain.arbitration_figure(snaps, *key)
    lines = fig.axes[0].get_lines()
    assert len(lines) == 4
    shares = explain.arbitration_share(snaps, *key)
    mean = shares.group_by("episode").agg(pl.col("im_share").mean()).sort("episode")
    np.testing.assert_allclose(lines[-1].get_ydata(), mean["im_share"].to_numpy())
    matplotlib.pyplot.close(fig)


def test_pictures_that_a_configuration_cannot_have_are_refused(snaps):
    with pytest.raises(ValueError, match="no grid"):
        explain.policy_figure(snaps, *key_of(snaps, "sorting", "FB+RU"))
    with pytest.raises(ValueError, match="no Instruction Model"):
        explain.meaning_figure(snaps, *key_of(snaps, "maze", "RL"))
    with pytest.raises(ValueError, match="not snapshotted"):
        explain.policy_figure(snaps, *key_of(snaps, "maze", "RL"), 5)


def test_the_cli_writes_the_pictures_and_refuses_a_directory_without_snapshots(
        snapshot_results, tmp_path):
    out = tmp_path / "figures"
    printed = run(sys.executable, EXPLAIN, snapshot_results, "--out", out).split()
    names = sorted(p.rsplit("/", 1)[-1] for p in printed)
    # maze RL+FB+PU: policy, meaning, arbitration; maze RL: policy; sorting FB+RU: meaning,
    # arbitration; lake FB+PU: all three.
    assert len(names) == 9, names
    assert sum(n.startswith("policy-") for n in names) == 3
    assert all((out / n).stat().st_size > 5_000 for n in names)
    empty = tmp_path / "empty"
    empty.mkdir()
    result = subprocess.run([sys.executable, EXPLAIN, empty, "--out", out],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "snapshot-episodes" in result.stderr


def test_a_module_run_gives_the_same_snapshots_as_tics_run(tics, tmp_path):
    """`tics.run(snapshot_episodes=…)` hands back the table `tics run --snapshot-episodes`
    writes, and explain draws from either."""
    tics_module = pytest.importorskip("tics")
    args = dict(domain="maze", model="RL+PU", sessions=6, episodes=40, stable_episodes=5,
                seed=4)
    result = tics_module.run(**args, record_episodes=True, snapshot_episodes=[1, 40],
                             snapshot_sessions=2, progress=False)
    assert result.episodes.num_rows == 6 * 40
    out = tmp_path / "run"
    run(tics, "run", "--domain", "maze", "--model", "RL+PU", "--sessions", "6", "--episodes",
        "40", "--stable-episodes", "5", "--seed", "4", "--snapshot-episodes", "1,40",
        "--snapshot-sessions", "2", "--snapshots-out", out)
    from_module, from_cli = explain.load(result), explain.load(out)
    columns = ["session", "episode", "table", "index", "action", "value"]
    assert from_module.rows.select(columns).equals(from_cli.rows.select(columns))
    assert from_module.configs == from_cli.configs
    fig = explain.policy_figure(from_module)
    matplotlib.pyplot.close(fig)
    with pytest.raises(ValueError, match="counted from 1"):
        tics_module.run(**args, snapshot_episodes=[0])
    with pytest.raises(ValueError, match="no snapshot_episodes"):
        tics_module.run(**args, snapshot_sessions=2)
    assert tics_module.run(**args, progress=False).snapshots is None
