"""sweeps/slurm_array.sh without Slurm: the array variables set by hand, `tics` given as $TICS.
Each task ID runs its shard of the plan (made by the first task, used by the others), for 0-
and 1-based arrays alike, and all IDs together write one process's dataset."""

import json
import os
import subprocess

import pytest

from cluster_common import assert_same_dataset, plan_files, unit_files
from conftest import REPO, SWEEP_TOML, run

SCRIPT = REPO / "sweeps" / "slurm_array.sh"
WORKERS = 3


def array_task(tics, sweep, out, task_id, first, count):
    """Run the script as Slurm runs array task `task_id` of `first`..`first + count - 1`."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("SLURM_")}
    env.update(TICS=str(tics), SLURM_ARRAY_TASK_ID=str(task_id),
               SLURM_ARRAY_TASK_MIN=str(first), SLURM_ARRAY_TASK_MAX=str(first + count - 1),
               SLURM_ARRAY_TASK_COUNT=str(count), SLURM_CPUS_PER_TASK="1")
    return subprocess.run(["bash", SCRIPT, sweep, out], capture_output=True, text=True, env=env)


def plan_path(out):
    """Where the script keeps the plan by default: beside the results directory."""
    return out.with_name(out.name + ".plan.json")


@pytest.fixture(scope="module")
def small(tmp_path_factory, tics):
    folder = tmp_path_factory.mktemp("slurm")
    sweep = folder / "small.toml"
    sweep.write_text(SWEEP_TOML)
    reference = folder / "reference"
    run(tics, "sweep", sweep, "--out", reference, "--no-report")
    return sweep, reference


@pytest.mark.parametrize("first", [0, 1])
def test_each_task_runs_its_shard_of_the_plan(tics, small, tmp_path, first):
    sweep, reference = small
    out = tmp_path / "out"
    done = set()
    plan = None
    for shard in range(1, WORKERS + 1):
        result = array_task(tics, sweep, out, first + shard - 1, first, WORKERS)
        assert result.returncode == 0, result.stderr
        assert f"shard {shard}/{WORKERS}" in result.stderr
        if plan is None:
            plan_text = plan_path(out).read_text()
            plan = json.loads(plan_text)
            assert plan["workers"] == WORKERS
        # Later tasks use the first one's plan as it is.
        assert plan_path(out).read_text() == plan_text
        done |= plan_files(u for u in plan["units"] if u["worker"] == shard)
        assert unit_files(out) == done, f"after task {shard}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "out.plan.json"], \
        "a task left its plan's temporary file"
    assert_same_dataset(tics, out, reference)


def test_a_plan_made_before_submission_is_used(tics, small, tmp_path):
    sweep, reference = small
    out = tmp_path / "out"
    run(tics, "sweep", sweep, "--plan", "--workers", 2, "--out", out,
        "--plan-out", plan_path(out))
    plan = json.loads(plan_path(out).read_text())
    for task_id in (1, 2):
        result = array_task(tics, sweep, out, task_id, 1, 2)
        assert result.returncode == 0, result.stderr
    assert unit_files(out) == plan_files(plan["units"])
    assert_same_dataset(tics, out, reference)


def test_a_resubmitted_array_runs_only_what_is_missing(tics, small, tmp_path):
    sweep, reference = small
    out = tmp_path / "out"
    assert array_task(tics, sweep, out, 1, 1, 2).returncode == 0
    first = {p: p.stat().st_mtime_ns for p in (out / "sessions").rglob("*.parquet")}
    for task_id in (1, 2):
        assert array_task(tics, sweep, out, task_id, 1, 2).returncode == 0
    # Task 1's files were complete: the resubmission left them as they were.
    assert {p: p.stat().st_mtime_ns for p in first} == first
    assert_same_dataset(tics, out, reference)


@pytest.mark.parametrize("variables, message", [
    ({"SLURM_ARRAY_TASK_ID": ""}, "submit with sbatch"),
    ({"SLURM_ARRAY_TASK_COUNT": "2"}, "one contiguous range"),
    ({"SLURM_ARRAY_TASK_STEP": "2"}, "one contiguous range"),
    ({"SLURM_ARRAY_TASK_MIN": "x"}, "not a number"),
    ({"TICS": "/nonexistent/tics"}, "no tics binary"),
])
def test_a_bad_environment_exits_2(tics, small, tmp_path, variables, message):
    sweep, _ = small
    out = tmp_path / "out"
    env = {k: v for k, v in os.environ.items() if not k.startswith("SLURM_")}
    env.update({"TICS": str(tics), "SLURM_CPUS_PER_TASK": "1", "SLURM_ARRAY_TASK_ID": "1",
                "SLURM_ARRAY_TASK_MIN": "1", "SLURM_ARRAY_TASK_MAX": "3",
                "SLURM_ARRAY_TASK_COUNT": "3", **variables})
    result = subprocess.run(["bash", SCRIPT, sweep, out], capture_output=True, text=True,
                            env=env)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert not out.exists()


def test_a_plan_for_another_array_size_is_refused(tics, small, tmp_path):
    sweep, _ = small
    out = tmp_path / "out"
    assert array_task(tics, sweep, out, 1, 1, 2).returncode == 0
    result = array_task(tics, sweep, out, 1, 1, 3)
    assert result.returncode == 2
    assert "out.plan.json is for 2 workers, this array has 3 tasks" in result.stderr
