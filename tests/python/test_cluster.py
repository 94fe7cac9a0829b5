"""sweeps/ray_sweep.py on a local Ray cluster of two nodes (one CPU each, on loopback, each with
its own directories; one cluster for the module): the dataset it assembles from the tasks'
returned bytes equals one `tics sweep` process's, row for row — whole configurations, split
ones, small ones grouped into tasks, after a killed task, and after a unit that failed twice and
a rerun; `tics` shipped reaches both nodes; and nothing of the cluster listens beyond
127.0.0.1."""

import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from types import SimpleNamespace

import pytest

from cluster_common import assert_same_dataset, plan_files, rows, unit_files
from conftest import REPO, SWEEP_TOML, run

SCRIPT = REPO / "sweeps" / "ray_sweep.py"
# The `ray` command pip installed for this interpreter (PATH may lead to another Python's).
SIBLING = Path(sys.executable).with_name("ray")
RAY = str(SIBLING) if SIBLING.is_file() else shutil.which("ray") or "ray"
QUICK = REPO / "sweeps" / "quick.toml"
# The only address test servers and clusters may listen on.
LOOPBACK = "127.0.0.1"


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
def cluster(auth_token):
    """Two nodes of one CPU each on 127.0.0.1 (`ray.cluster_utils.Cluster`, in this process),
    each with a directory of its own for its session, logs and runtime environments (where
    `--ship-tics` unpacks the binary, as on two machines without a shared filesystem). Yields
    its address and the nodes' directories. Teardown stops only these nodes' processes. The
    nodes and the tests' drivers share `auth_token` through the environment."""
    # Short: Ray's socket paths live under it and must fit in 107 bytes.
    root = Path(tempfile.mkdtemp(prefix="tics-ray-"))
    dirs = [root / f"node{n}" for n in (1, 2)]
    with pytest.MonkeyPatch.context() as env:
        # Ray 2.61 rewrites 127.0.0.1 in a driver's address into the machine's outward IP
        # unless this is set (`ray_constants.ENABLE_RAY_CLUSTER`), and the nodes listen on
        # loopback only. The drivers inherit it; ray_sweep.py sets it itself for a loopback
        # address too.
        env.setenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        # Cluster writes the head's address into RAY_TMPDIR/ray/ray_current_cluster (for
        # `ray.init("auto")`), whatever the nodes' temp_dir: here in our own directory, since
        # /tmp/ray is absent on a machine that never ran Ray (the write fails), and another
        # cluster's address there is not ours to overwrite.
        (root / "ray").mkdir()
        env.setenv("RAY_TMPDIR", str(root))
        from ray.cluster_utils import Cluster

        nodes = Cluster(enable_token_auth=True, shutdown_at_exit=True)
        try:
            for n, folder in enumerate(dirs):
                folder.mkdir()
                # Every port chosen free, none of Ray's fixed defaults (another cluster on
                # the machine may hold them); Cluster already does so but for the head's
                # agent.
                nodes.add_node(num_cpus=1, node_ip_address=LOOPBACK, include_dashboard=False,
                               temp_dir=str(folder),
                               **({} if n else {"dashboard_agent_listen_port": 0}))
            nodes.wait_for_nodes()
            yield SimpleNamespace(address=nodes.address, dirs=dirs)
        finally:
            nodes.shutdown()
            shutil.rmtree(root, ignore_errors=True)


def ray_sweep(cluster, file, out, *flags, tics):
    """Run the script against the module's cluster; return the CompletedProcess."""
    command = [sys.executable, SCRIPT, file, "--out", out, "--address", cluster.address,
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
    # By default the small configurations ran in groups (`--configs I,J,K`).
    assert re.search(r"221 units in \d+ tasks", result.stderr), result.stderr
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
    command = [sys.executable, SCRIPT, sweep, "--out", out, "--address", cluster.address,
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


@pytest.mark.parametrize("grouped", [True, False])
def test_a_unit_failing_twice_is_named_and_a_rerun_finishes_it(cluster, tics, small, tmp_path,
                                                                grouped):
    """Grouped (the small sweep's seven configurations are one task by default), the failed
    task runs again as its seven units, and only config 3 fails again; one task per unit
    (`--min-task-steps 0`), config 3 alone is retried."""
    sweep, reference = small
    flags = [] if grouped else ["--min-task-steps", "0"]
    wrapper = tmp_path / "tics-failing"
    # Fails whenever config 3 is among those of --configs (a group of small ones, or alone).
    wrapper.write_text(
        "#!/bin/sh\n"
        "configs= previous=\n"
        "for arg in \"$@\"; do\n"
        "  [ \"$previous\" = --configs ] && configs=$arg\n"
        "  previous=$arg\n"
        "done\n"
        "case \",$configs,\" in *,3,*) echo 'disk on fire' >&2; exit 1;; esac\n"
        f"exec '{tics}' \"$@\"\n")
    wrapper.chmod(0o755)
    out = tmp_path / "out"
    failed = ray_sweep(cluster, sweep, out, *flags, tics=wrapper)
    assert failed.returncode == 1, failed.stderr
    assert "config 3 (ideal, all sessions)" in failed.stderr, failed.stderr
    assert "disk on fire" in failed.stderr and "exit status 1" in failed.stderr
    assert failed.stderr.count("failed, retrying") == 1, failed.stderr
    retried = ("configs 0,1,2,3,4,5,6 (all sessions) failed, retrying its 7 units one by one"
               if grouped else "config 3 (ideal, all sessions) failed, retrying:")
    assert retried in failed.stderr, failed.stderr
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
    # One task per unit, so that both nodes run some.
    ok(ray_sweep(cluster, sweep, out, *route, "--min-task-steps", "0", tics=tics))
    assert_same_dataset(tics, out, reference)
    if route == ["--ship-tics"]:
        # Each node unpacked the job's working directory into its own runtime environments,
        # the shipped binary with it: the no-shared-filesystem route, across nodes.
        for folder in cluster.dirs:
            shipped = [p for p in folder.glob("session_*/runtime_resources/working_dir_files/*/tics")
                       if p.read_bytes() == Path(tics).read_bytes()]
            assert shipped, f"node {folder.name} has no shipped tics: {sorted(folder.rglob('*'))}"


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


def descendants(root):
    """The processes below `root` (its children, theirs, ...), by /proc."""
    children = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                children.setdefault(parent(int(entry)), []).append(int(entry))
            except (FileNotFoundError, ProcessLookupError):
                pass
    found, todo = [], [root]
    while todo:
        pid = todo.pop()
        found.append(pid)
        todo.extend(children.get(pid, []))
    return found


def listening(pids):
    """{(address, port, pid, command)} of the TCP sockets in LISTEN state that `pids` hold
    (IPv4 and IPv6), from /proc/net/tcp{,6} and the processes' descriptors."""
    owner = {}
    for pid in pids:
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
            with open(f"/proc/{pid}/comm") as comm:
                name = comm.read().strip()
        except OSError:  # gone meanwhile, or not ours to read
            continue
        for fd in fds:
            try:
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if link.startswith("socket:["):
                owner[int(link[len("socket:["):-1])] = (pid, name)
    found = set()
    for table, family in (("tcp", socket.AF_INET), ("tcp6", socket.AF_INET6)):
        with open(f"/proc/net/{table}") as lines:
            next(lines)
            for line in lines:
                fields = line.split()
                local, state, inode = fields[1], fields[3], int(fields[9])
                if state != "0A" or inode not in owner:  # 0A: LISTEN
                    continue
                address, port = local.split(":")
                raw = bytes.fromhex(address)
                # Each 32-bit word is in the host's (little-endian) order.
                raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
                address = socket.inet_ntop(family, raw)
                # An IPv6 socket bound to an IPv4 address (gRPC's way) is that address.
                address = address.removeprefix("::ffff:") if "." in address else address
                found.add((address, int(port, 16), *owner[inode]))
    return found


@pytest.mark.parametrize("which", ["fixture", "script"])
def test_every_socket_of_a_cluster_listens_on_loopback(cluster, tics, small, tmp_path, which):
    """The project's rule: test clusters listen on 127.0.0.1 only. While a sweep runs on the
    module's cluster (`fixture`: its two nodes, their workers and agents, the driver) or on the
    local cluster the script starts itself (`script`, without --address), every TCP socket their
    processes listen on is sampled, and each must be on 127.0.0.1."""
    sweep, reference = small
    command = [sys.executable, SCRIPT, sweep, "--out", tmp_path / "out", "--tics", tics,
               "--ship-tics", "--min-task-steps", "0"]
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    if which == "fixture":
        command += ["--address", cluster.address]
    else:
        command += ["--num-cpus", "2"]
    driver = subprocess.Popen([str(c) for c in command], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env)
    root = os.getpid() if which == "fixture" else driver.pid
    seen = set()
    while driver.poll() is None:
        seen |= listening(descendants(root))
        time.sleep(0.05)
    _, stderr = driver.communicate()
    assert driver.returncode == 0, stderr
    assert_same_dataset(tics, tmp_path / "out", reference)
    commands = {name for _, _, _, name in seen}
    # The sampling saw the cluster: its GCS and raylets, and workers that ran the tasks.
    assert {"gcs_server", "raylet"} <= commands, sorted(seen)
    if which == "fixture":
        assert int(cluster.address.rsplit(":", 1)[1]) in {port for _, port, _, _ in seen}
    outside = sorted(s for s in seen if s[0] != LOOPBACK)
    assert not outside, "listening beyond 127.0.0.1 (address, port, pid, command):\n" + \
        "\n".join(map(str, outside))


def test_small_units_are_grouped_into_tasks_of_at_least_the_threshold():
    """`group_units`: a split configuration's parts and the large whole ones alone, the small
    whole ones together, largest first, in tasks of at least the threshold but the last; the
    tasks by estimated cost, largest first."""
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        import ray_sweep
    finally:
        sys.path.remove(str(SCRIPT.parent))

    def unit(index, steps, whole=True):
        return {"config_index": index, "estimated_steps": steps, "estimated_cost": 2 * steps,
                "whole": whole, "sessions": [0, 10], "experiment": "e"}

    units = [unit(0, 500, whole=False), unit(1, 120), unit(2, 90), unit(3, 60), unit(4, 50),
             unit(5, 30), unit(6, 20, whole=False), unit(7, 5)]
    tasks = ray_sweep.group_units(units, 100)
    assert [[u["config_index"] for u in task] for task in tasks] == \
        [[0], [2, 3], [1], [4, 5, 7], [6]]
    # Threshold 0: one task per unit, in the plan's order.
    assert [[u["config_index"] for u in t] for t in ray_sweep.group_units(units, 0)] == \
        [[u["config_index"]] for u in units]
    assert ray_sweep.describe_task(tasks[3]) == "configs 4,5,7 (all sessions)"
