"""sweeps/ray_sweep.py on a local Ray cluster (2 CPUs on loopback, one for the module): the
dataset it assembles from the tasks' returned bytes equals one `tics sweep` process's, row for
row — whole configurations, split ones, after a killed task, and after a unit that failed twice
and a rerun."""

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from cluster_common import assert_same_dataset, plan_files, rows, unit_files
from conftest import REPO, SWEEP_TOML, run

SCRIPT = REPO / "sweeps" / "ray_sweep.py"
# The `ray` command pip installed for this interpreter (PATH may lead to another Python's).
SIBLING = Path(sys.executable).with_name("ray")
RAY = str(SIBLING) if SIBLING.is_file() else shutil.which("ray") or "ray"
QUICK = REPO / "sweeps" / "quick.toml"


@pytest.fixture(scope="module")
def auth_token(tmp_path_factory):
    """Token authentication for the module's cluster and every driver the tests start, as Ray
    (2.52 and later) documents it for clusters not started by `ray.init()`: a token made before
    the cluster, in the file RAY_AUTH_TOKEN_PATH names, with RAY_AUTH_MODE=token. Newer Rays
    refuse to `ray start` without one; older ones ignore both variables."""
    path = tmp_path_factory.mktemp("ray-auth") / "token"
    path.write_text(secrets.token_hex(32))
    path.chmod(0o600)
    names = ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN_PATH", "RAY_AUTH_TOKEN")
    saved = {name: os.environ.get(name) for name in names}
    os.environ.pop("RAY_AUTH_TOKEN", None)  # it would take precedence over the file
    os.environ.update(RAY_AUTH_MODE="token", RAY_AUTH_TOKEN_PATH=str(path))
    yield path
    for name, value in saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, auth_token):
    """`ray start --head --block` on 127.0.0.1 with 2 CPUs, in a process group of its own that
    teardown ends (only the processes this fixture started). It and the tests' drivers share
    `auth_token` through the environment."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    log = tmp_path_factory.mktemp("ray") / "head.log"
    with open(log, "w") as sink:
        head = subprocess.Popen(
            [RAY, "start", "--head", "--block", "--node-ip-address=127.0.0.1",
             f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
             "--disable-usage-stats"],
            stdout=sink, stderr=subprocess.STDOUT, start_new_session=True)
    address = f"127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while "Ray runtime started" not in log.read_text():
        if head.poll() is not None or time.monotonic() > deadline:
            signal_group(head.pid, signal.SIGKILL)
            pytest.fail(f"`ray start --head` did not come up:\n{log.read_text()}")
        time.sleep(0.2)
    yield address
    # `ray start --block` stops its cluster within seconds on SIGINT (on SIGTERM it takes 30 s).
    signal_group(head.pid, signal.SIGINT)
    try:
        head.wait(timeout=30)
    except subprocess.TimeoutExpired:
        pass
    signal_group(head.pid, signal.SIGKILL)


def signal_group(pid, signum):
    try:
        os.killpg(pid, signum)
    except ProcessLookupError:
        pass


def ray_sweep(cluster, file, out, *flags, tics):
    """Run the script against the module's cluster; return the CompletedProcess."""
    command = [sys.executable, SCRIPT, file, "--out", out, "--address", cluster,
               "--tics", tics, *flags]
    return subprocess.run([str(c) for c in command], capture_output=True, text=True,
                          timeout=600)


def ok(result):
    assert result.returncode == 0, f"exit {result.returncode}:\n{result.stderr}"
    return result


@pytest.fixture(scope="module")
def small(tmp_path_factory, tics):
    """conftest's small sweep and one process's dataset of it."""
    folder = tmp_path_factory.mktemp("small")
    sweep = folder / "small.toml"
    sweep.write_text(SWEEP_TOML)
    reference = folder / "reference"
    run(tics, "sweep", sweep, "--out", reference, "--no-report")
    return sweep, reference


def plan(tics, file, out, workers, tmp_path):
    path = tmp_path / f"plan-{workers}.json"
    run(tics, "sweep", file, "--plan", "--workers", workers, "--out", out, "--plan-out", path)
    return json.loads(path.read_text())


def test_quick_sweep_equals_one_process(cluster, tics, quick_results, tmp_path):
    out = tmp_path / "out"
    result = ok(ray_sweep(cluster, QUICK, out, tics=tics))
    assert_same_dataset(tics, out, quick_results)
    # The script ends with the report of what it wrote.
    assert result.stdout == run(tics, "report", quick_results)
    assert not list(tmp_path.glob(".out.ray-staging-*")), "a staging directory was left"


def test_a_split_configuration_equals_one_process(cluster, tics, quick_results, tmp_path):
    out = tmp_path / "out"
    workers = 24
    units = plan(tics, QUICK, out, workers, tmp_path)["units"]
    parts = {}
    for unit in units:
        parts.setdefault(unit["config_index"], []).append(unit)
    split = {index: us for index, us in parts.items() if len(us) > 1}
    assert split, f"a plan for {workers} workers splits no configuration of quick.toml"
    assert any(len(us) == 3 for us in split.values()), \
        f"no configuration in 3 parts: {sorted((i, len(us)) for i, us in split.items())}"
    ok(ray_sweep(cluster, QUICK, out, "--split-workers", workers, tics=tics))
    assert unit_files(out) == plan_files(units)
    assert_same_dataset(tics, out, quick_results)


def parent(pid):
    with open(f"/proc/{pid}/stat") as stat:
        return int(stat.read().rsplit(")", 1)[1].split()[1])


def alive(pid):
    """Running, not gone nor a zombie waiting to be reaped."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("target", ["tics", "worker"])
def test_a_killed_task_is_retried(cluster, tics, quick_results, tmp_path, target):
    """SIGKILL to a running task's `tics`, or to the Ray worker running it (a lost worker, whose
    `tics` must die with it): the unit runs again and the dataset is whole."""
    # A name no other test's tasks have, to find this run's `tics` children by.
    sweep = tmp_path / f"quick-{uuid.uuid4().hex}.toml"
    sweep.write_bytes(QUICK.read_bytes())
    out = tmp_path / "out"
    command = [sys.executable, SCRIPT, sweep, "--out", out, "--address", cluster,
               "--tics", tics]
    driver = subprocess.Popen([str(c) for c in command], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    child = victim = None
    deadline = time.monotonic() + 120
    while victim is None and driver.poll() is None and time.monotonic() < deadline:
        found = subprocess.run(["pgrep", "-f", f"sweep .*{sweep.name} --configs"],
                               capture_output=True, text=True).stdout.split()
        if found:
            child = int(found[0])
            try:
                victim = child if target == "tics" else parent(child)
                os.kill(victim, signal.SIGKILL)
            except (FileNotFoundError, ProcessLookupError):
                # It ended between pgrep and here: wait for the next one.
                child = victim = None
        time.sleep(0.02)
    if target == "worker" and child is not None:
        # The first units are the most expensive (over a second): one still running after this
        # was orphaned, not killed with its worker.
        end = time.monotonic() + 0.5
        while alive(child) and time.monotonic() < end:
            time.sleep(0.05)
        assert not alive(child), "the tics of a killed Ray worker went on running"
    stdout, stderr = driver.communicate(timeout=600)
    assert victim is not None, f"no task's tics was seen running:\n{stderr}"
    assert driver.returncode == 0, stderr
    assert stderr.count("failed, retrying") == 1, stderr
    if target == "tics":
        assert "killed by signal 9" in stderr, stderr
    assert_same_dataset(tics, out, quick_results)


def test_a_unit_failing_twice_is_named_and_a_rerun_finishes_it(cluster, tics, small, tmp_path):
    sweep, reference = small
    wrapper = tmp_path / "tics-failing"
    wrapper.write_text(
        "#!/bin/sh\n"
        "case \" $* \" in *\" --configs 3 \"*) echo 'disk on fire' >&2; exit 1;; esac\n"
        f"exec '{tics}' \"$@\"\n")
    wrapper.chmod(0o755)
    out = tmp_path / "out"
    failed = ray_sweep(cluster, sweep, out, tics=wrapper)
    assert failed.returncode == 1, failed.stderr
    assert "config 3 (ideal, all sessions)" in failed.stderr, failed.stderr
    assert "disk on fire" in failed.stderr and "exit status 1" in failed.stderr
    assert failed.stderr.count("failed, retrying") == 1, failed.stderr
    assert (3, None) not in unit_files(out)
    assert unit_files(out) == unit_files(reference) - {(3, None)}

    rerun = ok(ray_sweep(cluster, sweep, out, tics=tics))
    assert f"{len(unit_files(reference)) - 1} already in {out}, 1 to run" in rerun.stderr, \
        rerun.stderr
    assert_same_dataset(tics, out, reference)


@pytest.mark.parametrize("route", [["--shared-fs"], ["--ship-tics"]])
def test_the_other_routes_write_the_same_dataset(cluster, tics, small, tmp_path, route):
    sweep, reference = small
    out = tmp_path / "out"
    ok(ray_sweep(cluster, sweep, out, *route, tics=tics))
    assert_same_dataset(tics, out, reference)


def test_maps_named_by_the_sweep_reach_the_tasks(cluster, tics, tmp_path):
    """Without a shared filesystem the tasks get the sweep's maze maps from the driver, at the
    same paths relative to the sweep file, `..` and all."""
    (tmp_path / "maps").mkdir()
    (tmp_path / "sweeps" / "local").mkdir(parents=True)
    (tmp_path / "maps" / "wide.map").write_text("#######\n#....G#\n#.....#\n#######\n")
    (tmp_path / "sweeps" / "local" / "small.map").write_text("#####\n#..G#\n#...#\n#####\n")
    sweep = tmp_path / "sweeps" / "mazes.toml"
    sweep.write_text(
        'name = "mazes"\nseed = 5\n[defaults]\nsessions = 6\nepisodes = 20\n'
        'stable-episodes = 4\n[[experiment]]\nname = "maps"\ndomain = "maze"\n'
        'map = ["../maps/wide.map", "local/../local/small.map"]\nmodel = ["FB", "FB+PU"]\n')
    reference = tmp_path / "reference"
    run(tics, "sweep", sweep, "--out", reference, "--no-report")
    out = tmp_path / "out"
    ok(ray_sweep(cluster, sweep, out, tics=tics))
    assert_same_dataset(tics, out, reference)
    maps = set(rows(out, "sessions").column("map").to_pylist())
    assert maps == {"../maps/wide.map", "local/small.map"}


def test_a_finished_directory_runs_nothing(cluster, tics, small, tmp_path):
    sweep, reference = small
    out = tmp_path / "out"
    ok(ray_sweep(cluster, sweep, out, tics=tics))
    again = ok(ray_sweep(cluster, sweep, out, tics=tics))
    assert ", 0 to run" in again.stderr, again.stderr
    assert_same_dataset(tics, out, reference)


@pytest.mark.parametrize("problem, flags, message", [
    ("missing", [], "no such sweep file"),
    ("toml", [], "not a TOML sweep file"),
    ("ok", ["--cpus-per-task", "0"], "--cpus-per-task must be at least 1"),
    ("ok", ["--tics", "/nonexistent/tics"], "no executable there"),
    ("out-is-a-file", [], "a file, not a directory"),
])
def test_bad_input_exits_2_before_any_work(tmp_path, tics, problem, flags, message):
    sweep = tmp_path / "sweep.toml"
    if problem != "missing":
        sweep.write_text("name = [" if problem == "toml" else SWEEP_TOML)
    out = tmp_path / "out"
    if problem == "out-is-a-file":
        out.write_text("")
    # A `ray` that records its import: the script must refuse before it reaches Ray. No
    # --address and no RAY_ADDRESS either: had the real one been imported, it would start a
    # cluster.
    stub = tmp_path / "stub" / "ray"
    stub.mkdir(parents=True)
    imported = tmp_path / "ray-imported"
    (stub / "__init__.py").write_text(
        f"import pathlib\npathlib.Path({str(imported)!r}).touch()\nraise SystemExit(3)\n")
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env["PYTHONPATH"] = str(stub.parent)
    command = [sys.executable, SCRIPT, sweep, "--out", out, "--tics", tics, *flags]
    result = subprocess.run([str(c) for c in command], capture_output=True, text=True, env=env)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert not imported.exists(), "the script imported ray before it refused the input"
    assert not out.is_dir()


def test_a_sweep_tics_refuses_exits_2(cluster, tics, tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP_TOML.replace("episodes = 30", "episodes = 30\nepisods = 3"))
    result = ray_sweep(cluster, sweep, tmp_path / "out", tics=tics)
    assert result.returncode == 2, result.stderr
    assert "episods" in result.stderr
