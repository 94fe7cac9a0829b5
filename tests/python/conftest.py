"""Fixtures: the synthetic dataset, and a small dataset written by the real `tics sweep`.

The real binary is `$TICS_BIN`, by default `<repo>/target/release/tics` (what tests/run_all.sh
builds). Tests that need it fail, never skip, when it is missing or has no `sweep` subcommand.
"""

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ANALYSIS = REPO / "analysis"
sys.path.insert(0, str(ANALYSIS))
sys.path.insert(0, str(Path(__file__).parent))

import synthetic  # noqa: E402

SWEEP_TOML = """\
name = "pytest"
seed = 7
[defaults]
sessions = 6
episodes = 30
stable-episodes = 5
[[experiment]]
name = "ideal"
domain = ["sorting", "maze"]
model = ["FB+PU", "FB"]
behaviour = "on"
[[experiment]]
name = "sparse"
domain = "sorting"
model = ["FB+PU"]
instruction-rate = [1, 0.5, 0]
"""
SORTING_CRITERIA, MAZE_CRITERIA = 2, 1


@dataclass
class Dataset:
    """A dataset on disk and what it must contain."""
    path: Path
    sessions_rows: dict  # experiment -> rows in sessions/
    curves_rows: dict  # experiment -> rows in curves/
    sweep_name: str
    seed: str


def tics_bin():
    return Path(os.environ.get("TICS_BIN", REPO / "target" / "release" / "tics"))


def require_sweep(binary):
    """Fail unless `binary sweep --help` succeeds."""
    if not binary.is_file():
        pytest.fail(f"no tics binary at {binary}: run `cargo build --release` or set TICS_BIN")
    result = subprocess.run([binary, "sweep", "--help"], capture_output=True)
    if result.returncode != 0:
        pytest.fail(f"{binary} has no `sweep` subcommand (`tics sweep --help` exited "
                    f"{result.returncode}): build this checkout's with `cargo build --release` "
                    f"or point TICS_BIN at it")


def run(*command):
    """Run a command and return its stdout; fail the test with its stderr if it fails."""
    result = subprocess.run([str(c) for c in command], capture_output=True, text=True)
    if result.returncode != 0:
        pytest.fail(f"{' '.join(map(str, command))} exited {result.returncode}:\n"
                    f"{result.stderr}")
    return result.stdout


@pytest.fixture(scope="session")
def synthetic_dataset(tmp_path_factory):
    path = synthetic.write_dataset(tmp_path_factory.mktemp("synthetic"))
    sessions, curves = {}, {}
    for spec in synthetic.CONFIGS:
        e = spec["experiment"]
        sessions[e] = sessions.get(e, 0) + sum(len(r) for r in spec["results"].values())
        curves[e] = curves.get(e, 0) + synthetic.config_columns(spec)["episodes"]
    return Dataset(path, sessions, curves, "synthetic", "7")


@pytest.fixture(scope="session")
def tics():
    binary = tics_bin()
    require_sweep(binary)
    return binary


@pytest.fixture(scope="session")
def tics_dataset(tics, tmp_path_factory):
    """`tics sweep` over SWEEP_TOML: 6 sessions x 30 episodes per configuration."""
    folder = tmp_path_factory.mktemp("tics")
    sweep = folder / "sweep.toml"
    sweep.write_text(SWEEP_TOML)
    out = folder / "out"
    run(tics, "sweep", sweep, "--out", out)
    sessions, episodes = 6, 30
    sorting_rows, maze_rows = sessions * SORTING_CRITERIA, sessions * MAZE_CRITERIA
    return Dataset(
        out,
        sessions_rows={"ideal": 2 * sorting_rows + 2 * maze_rows, "sparse": 3 * sorting_rows},
        curves_rows={"ideal": 4 * episodes, "sparse": 3 * episodes},
        sweep_name="pytest",
        seed="7",
    )


@pytest.fixture(scope="session", params=["synthetic", "tics"])
def dataset(request):
    """Each dataset test runs on the synthetic data and on the real binary's output."""
    return request.getfixturevalue(f"{request.param}_dataset")


@pytest.fixture(scope="session")
def quick_results(tics, tmp_path_factory):
    """`tics sweep sweeps/quick.toml`: the shipped quick sweep (100 sessions x 300 episodes
    per configuration, about 15 s)."""
    out = tmp_path_factory.mktemp("quick") / "out"
    run(tics, "sweep", REPO / "sweeps" / "quick.toml", "--out", out)
    return out
