"""`python -m tics.gymnasium`: Gymnasium's toy-text environments as task files, compared
pair by pair with Gymnasium's own `P` (the reference here, not our code), and run by the real
binary."""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import gymnasium
import pytest

from conftest import run, tics_bin
from tics import gymnasium as convert


def newest(family):
    """The newest registered version of an environment: Gymnasium deprecates the older."""
    return max((k for k in gymnasium.envs.registry if k.startswith(f"{family}-v")),
               key=lambda k: int(k.rsplit("-v", 1)[1]))


# The environments of the toy-text suite with a deterministic variant, newest versions.
TAXI, CLIFF = newest("Taxi"), newest("CliffWalking")
ENVS = [
    (TAXI, {}),
    (CLIFF, {}),
    ("FrozenLake-v1", {"is_slippery": False}),
    ("FrozenLake-v1", {"is_slippery": False, "map_name": "8x8"}),
]


@pytest.mark.parametrize("env_id,options", ENVS)
def test_every_pair_is_gymnasiums(env_id, options):
    task = tomllib.loads(convert.convert(env_id, **options))
    env = gymnasium.make(env_id, **options)
    P = env.unwrapped.P
    assert task["states"] == len(P) and len(task["actions"]) == len(P[0])
    terminal = [r for s in P for a in P[s] for (_, _, r, done) in P[s][a] if done]
    pairs = 0
    for s in P:
        for a in P[s]:
            ((probability, to, reward, done),) = P[s][a]
            assert probability == 1.0
            assert task["next"][s][a] == to, (s, a)
            assert task["reward"][s][a] == reward, (s, a)
            letter = task["outcome"][s][a]
            assert (letter != "c") == done, (s, a)
            if done:
                assert (letter == "s") == (reward == max(terminal)), (s, a)
            pairs += 1
    distribution = env.unwrapped.initial_state_distrib
    assert task["starts"] == [s for s in range(len(P)) if distribution[s] > 0]
    assert pairs == {TAXI: 3000, CLIFF: 192}.get(env_id, len(P) * 4)
    print(f"{env_id} {options}: {pairs} pairs equal to Gymnasium's")


def test_a_stochastic_environment_is_refused():
    with pytest.raises(convert.NotDeterministic, match="stochastic"):
        convert.convert("FrozenLake-v1", is_slippery=True)
    result = subprocess.run([sys.executable, "-m", "tics.gymnasium", "FrozenLake-v1"],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert "is_slippery=False" in result.stderr


def test_the_converted_tasks_run(tmp_path):
    for env_id, options in ENVS[:2]:
        out = tmp_path / f"{env_id}.toml"
        args = [f"--option={k}={v!r}" for k, v in options.items()]
        subprocess.run([sys.executable, "-m", "tics.gymnasium", env_id, *args, "--out", out],
                       check=True)
        figures = json.loads(run(tics_bin(), "run", "--domain", "task", "--task", out,
                                 "--model", "FB+PU", "--sessions", "8", "--episodes", "40",
                                 "--stable-episodes", "5", "--json"))
        assert [c["criterion"] for c in figures["criteria"]] == ["optimal", "slack2"]
        assert figures["session_steps"] > 0


@pytest.mark.parametrize("env_id,file", [("Taxi-v4", "taxi-v4.toml"),
                                         ("CliffWalking-v1", "cliffwalking-v1.toml")])
def test_the_shipped_task_files_are_the_converters(env_id, file):
    """sweeps/gymnasium.toml runs the files of sweeps/tasks/: they are what the converter
    writes from the locked Gymnasium, so the README's table is Gymnasium's tasks."""
    shipped = (Path(__file__).parents[2] / "sweeps" / "tasks" / file).read_text()
    assert shipped == convert.convert(env_id)
