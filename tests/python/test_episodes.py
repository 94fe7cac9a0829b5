"""The episodes dataset of `tics sweep` (`record-episodes = true`): the README's polars snippet
recomputes steps to convergence from it, which must give the sessions dataset's figures under
the configuration's own `stable_episodes`, and `tics run --stable-episodes W`'s under another."""

import json
import re

import numpy as np
import polars as pl
import pytest

from conftest import ANALYSIS, run

SWEEP = """\
name = "episodes"
seed = 11
[defaults]
sessions = 12
episodes = 60
stable-episodes = 8
record-episodes = true
[[experiment]]
name = "learners"
domain = ["sorting", "maze"]
model = ["FB+PU", "FB", "RL"]
"""
SESSIONS, STABLE = 12, 8

# The README's snippet, marked ```python episodes so that test_readme.py, which runs the
# other snippets against the synthetic dataset (it has no episodes), leaves it to this file.
SNIPPET = re.search(r"```python episodes\n(.*?)```", (ANALYSIS / "README.md").read_text(),
                    re.S).group(1)


@pytest.fixture(scope="module")
def swept(tics, tmp_path_factory):
    folder = tmp_path_factory.mktemp("episodes")
    (folder / "sweep.toml").write_text(SWEEP)
    out = folder / "out"
    run(tics, "sweep", folder / "sweep.toml", "--out", out)
    return out


def snippet(out, capsys):
    """Runs the README's snippet on `out`; returns its namespace and what it printed."""
    assert 'DIR = "out"\n' in SNIPPET
    namespace = {}
    exec(SNIPPET.replace('DIR = "out"', f'DIR = "{out}"'), namespace)
    return namespace, capsys.readouterr().out


def test_the_dataset_has_a_row_per_session_and_episode(swept):
    episodes = pl.read_parquet(f"{swept}/episodes/**/*.parquet", hive_partitioning=True)
    assert episodes.height == 6 * SESSIONS * 60
    assert set(episodes["outcome"].unique()) <= {"success", "failure", "goal", "cut"}
    per_session = episodes.group_by("config_index", "session").agg(
        pl.col("steps").sum().alias("steps"), pl.len().alias("episodes"))
    sessions = pl.read_parquet(f"{swept}/sessions/**/*.parquet", hive_partitioning=True)
    totals = sessions.group_by("config_index", "session").agg(pl.col("steps_total").first())
    joined = per_session.join(totals, on=["config_index", "session"])
    assert joined.height == 6 * SESSIONS
    assert (joined["steps"] == joined["steps_total"]).all()
    assert (joined["episodes"] == 60).all()
    # Sorting's returns: −0.1 per step but the last, which gives ±1 (or −0.1 when cut).
    sorting = episodes.filter(pl.col("domain") == "sorting")
    last = sorting["outcome"].replace_strict(
        {"success": 1.0, "failure": -1.0, "cut": -0.1}, return_dtype=pl.Float64)
    expected = (sorting["steps"] - 1).cast(pl.Float64) * -0.1 + last
    assert np.allclose(sorting["return"].to_numpy(), expected.to_numpy(), atol=1e-6)


def test_the_snippet_recomputes_the_sessions_dataset(swept, capsys):
    namespace, printed = snippet(swept, capsys)
    assert printed.strip()
    recompute = namespace["steps_to_convergence"]
    episodes = pl.scan_parquet(f"{swept}/episodes/**/*.parquet", hive_partitioning=True)
    sessions = pl.read_parquet(f"{swept}/sessions/**/*.parquet", hive_partitioning=True)
    keys = ["experiment", "config_index", "session", "criterion"]
    mine = pl.concat([recompute(episodes, c, STABLE).collect()
                      for c in ("sort4", "sort5", "horizon")])
    mine = mine.join(sessions.select(keys), on=keys, how="semi")
    expected = sessions.select(*keys, "convergence_episode", "steps_to_convergence").sort(keys)
    got = mine.select(*keys, "convergence_episode", "steps_to_convergence").sort(keys)
    assert got.height == expected.height == 6 * SESSIONS + 3 * SESSIONS
    assert got["convergence_episode"].to_list() == expected["convergence_episode"].to_list()
    assert got["steps_to_convergence"].to_list() == expected["steps_to_convergence"].to_list()
    # Not vacuous: some sessions converged, some after their first episode, some never.
    converged = expected["convergence_episode"].drop_nulls()
    assert converged.len() > 10 and (converged > 0).sum() > 5
    assert expected["convergence_episode"].null_count() > 0


@pytest.mark.parametrize("window", [1, 3, 20])
def test_another_window_gives_what_tics_run_gives(swept, tics, capsys, window):
    namespace, _ = snippet(swept, capsys)
    episodes = pl.scan_parquet(f"{swept}/episodes/**/*.parquet", hive_partitioning=True)
    configs = pl.read_parquet(f"{swept}/sessions/**/*.parquet", hive_partitioning=True) \
        .select("config_index", "domain", "model").unique().sort("config_index")
    for config_index, domain, model in configs.iter_rows():
        report = json.loads(run(tics, "run", "--domain", domain, "--model", model,
                                "--sessions", SESSIONS, "--episodes", 60, "--seed", 11,
                                "--stable-episodes", window, "--json"))
        for expected in report["criteria"]:
            mine = namespace["steps_to_convergence"](episodes, expected["criterion"], window) \
                .filter(pl.col("config_index") == config_index).collect()
            assert mine.height == SESSIONS
            steps = mine["steps_to_convergence"].drop_nulls().to_numpy().astype(float)
            assert mine["steps_to_convergence"].null_count() == expected["not_converged"]
            for p in (50, 90, 99):
                # numpy's linear interpolation, as tics's, up to the rounding of the last bit.
                value = pytest.approx(np.percentile(steps, p), rel=1e-12) if steps.size else None
                assert expected[f"p{p}"] == value, (domain, model, expected["criterion"], p)
