#!/usr/bin/env python3
"""Run a `tics` sweep on a Ray cluster: Ray tasks over the units of the balanced plan, one dataset.

    python3 sweeps/ray_sweep.py FILE --out DIR [--address ADDR] [--cpus-per-task C]
                                [--tics PATH] [--ship-tics] [--shared-fs] [--split-workers N]
                                [--min-task-steps N]

The driver (this script, on any machine that reaches the cluster) asks `tics sweep FILE --plan`
for the units of work (a configuration, or a session range of a large one; SPEC §6 makes session
k independent of the others, so the parts of a configuration are bit-identical to one run) with
their estimated session-steps and cost, and submits a task per unit not already complete in
DIR, costliest first — but whole configurations estimated below `--min-task-steps`
session-steps run together, in tasks of at least that many: a task costs tens of milliseconds
of its own whatever it runs (Ray's dispatch, a `tics` process, its files written, returned and
adopted), more than the quick sweep's median unit of 10 ms (sweeps/README.md, "Ray"). Each task reserves
`--cpus-per-task` CPUs and runs
`tics sweep FILE --configs I[,J,...] [--session-range A..B] --threads C --no-report`. Ray places
the tasks on free CPUs as they come, so the longest start first and the short ones fill the gaps
(the plan's `worker` field, which is for `--shard`, is not used here).

Where the results go
    Without a shared filesystem (the default) a task writes into a temporary directory on its
    node (in /dev/shm when it has room: what `tics` fsyncs there needs no disk) and returns
    the files' bytes. The driver writes what it receives into a staging
    directory next to DIR and hands it to `tics sweep FILE --out DIR --adopt STAGING`, which
    verifies every file and publishes it atomically with the rules of `tics sweep` (a valid equal
    file is kept, a foreign sweep is refused), so DIR is always a resumable results directory.
    Maze map files named by the sweep file are read on the driver and shipped with each task.
    `--shared-fs`: every node sees FILE, its maps and DIR at the same paths, and the tasks write
    into DIR themselves (`tics sweep` makes concurrent writers safe).

How `tics` reaches the workers (pick one)
    1. The same path on every node: `--tics /opt/tics/bin/tics` (an image or a shared
       filesystem). Without `--tics` the driver uses `tics` on its PATH, else
       `target/release/tics` of the repository this script is in, and the workers run that path.
    2. Shipped with the job's runtime environment: `--ship-tics` copies the driver's binary
       (the one above) into a directory passed as `runtime_env={"working_dir": ...}`; Ray
       uploads it once per job and each task runs it from its working directory. The nodes
       must run the platform the binary was built for.

Failures and resuming
    A task that fails (non-zero exit, a killed `tics`, a lost worker or node) is submitted once
    more; a group of units, as its units one by one, so that only the culprit fails again. A
    unit that fails twice does not stop the others: the script collects them, then exits
    1 naming each failed unit (configuration, session range) with the last lines of its error.
    Running the same command again plans again: the units already in DIR are marked done and
    skipped, so only what is missing runs. Ctrl-C cancels the tasks; what was adopted stays.

Exit status: 0 done (the report of `tics report DIR` is printed last), 2 bad flags, sweep file
or results directory (before any task runs), 1 a failure while running.

The cluster is `--address`, else `RAY_ADDRESS`, else a local one started for this run
(`--num-cpus` sizes it), on 127.0.0.1 only, whose start overlaps the plan's pilot. Workers W for the plan = the cluster's CPUs / C, or `--split-workers
N`: a plan for more workers than the cluster has CPUs cuts large configurations into more,
smaller session ranges (finer balancing, less work lost to a failure; the tests use it to force
a split). Progress goes to stderr: units done, session-steps done of the plan's estimate, ETA
(a tqdm bar when tqdm is installed).
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# How much of a failed `tics`'s stderr the final message quotes per unit.
ERROR_TAIL_LINES = 8
RETRIES = 1
# Each adoption is a `tics` process that verifies what it publishes; gathering the units that
# return within this many seconds into one bounds those processes, and a driver that dies loses
# at most this much finished work (the rerun redoes it).
ADOPT_EVERY_SECONDS = 2.0
PROGRESS_LINE_SECONDS = 10.0
# Parquet parts and the manifest are what a task returns; dot-files are a writer's temporaries.
RESULT_KINDS = ("sessions", "curves", "episodes")
# The room a task's scratch directory must find in shared memory: far more than a unit's files
# (a paper sweep's configuration writes a few megabytes), so that a task never fills it.
SCRATCH_BYTES = 1 << 30
# The variable by which Ray (`ray_constants.ENABLE_RAY_CLUSTER`) keeps a node's address on
# loopback; see `run`.
LOOPBACK_ONLY = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
# --min-task-steps' default; see sweeps/README.md ("Ray") for the measurement behind it.
MIN_TASK_STEPS = 20_000_000


class InputError(Exception):
    """A problem with the flags or files, found before any task runs: exit status 2."""


# ---------------------------------------------------------------------------------------------
# The task: runs on a worker node, so it imports nothing of this file but what it is given.
# ---------------------------------------------------------------------------------------------

def _die_with_parent():
    """A preexec_fn that makes the child get SIGKILL when the Ray worker running it dies
    (Linux), so a lost or cancelled task leaves no `tics` simulating for nobody; None elsewhere.
    (A `tics` printing progress dies anyway at its next write to the dead worker's pipe; one
    deep in a long configuration would not.) prctl is looked up here, before the fork: the
    child of a threaded process (a Ray worker) should do no more than call it."""
    try:
        import ctypes
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    pr_set_pdeathsig = 1
    return lambda: prctl(pr_set_pdeathsig, signal.SIGKILL)


def scratch_root(need):
    """Where a task's scratch directory goes: the node's shared memory (a tmpfs on Linux) when
    it has `need` bytes free, else the system's temporary directory. `tics` writes every file
    as it publishes one, with an fsync of the file and of its directory; in scratch that buys
    nothing (the files are returned and published again by the adoption), and on a busy disk
    each fsync can take tens to hundreds of milliseconds, more than a small unit's simulation
    (sweeps/README.md, "Ray")."""
    try:
        stat = os.statvfs("/dev/shm")
    except OSError:
        return None
    free = stat.f_bavail * stat.f_frsize
    return "/dev/shm" if free >= need and os.access("/dev/shm", os.W_OK) else None


def _started():
    """A task that does nothing: it has Ray start a worker for the job."""


def run_task(job, units):
    """Run units of the plan with one `tics sweep`; return their files' bytes (or nothing, with
    a shared filesystem). `units` is one unit, or several whole configurations (a group of
    small ones, `--configs I,J,K`); `job` is what all tasks share. Raises RuntimeError with the
    end of `tics`'s stderr if it fails."""
    tics = job["tics"]
    if not os.path.isabs(tics) and os.sep in tics:
        # Shipped in the runtime environment's working_dir, which is the task's cwd.
        tics = os.path.abspath(tics)
    with tempfile.TemporaryDirectory(prefix="tics-unit-",
                                     dir=scratch_root(job["scratch_bytes"])) as scratch:
        scratch = Path(scratch)
        if job["shared_out"] is None:
            sweep_file = scratch / job["sweep_rel"]
            sweep_file.parent.mkdir(parents=True, exist_ok=True)
            sweep_file.write_bytes(job["sweep_bytes"])
            for rel, data in job["maps"].items():
                target = sweep_file.parent / rel
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
            out = scratch / "out"
        else:
            sweep_file, out = Path(job["sweep_path"]), Path(job["shared_out"])
        configs = ",".join(str(i) for i in sorted(unit["config_index"] for unit in units))
        command = [tics, "sweep", str(sweep_file), "--configs", configs,
                   "--threads", str(job["threads"]), "--no-report", "--out", str(out)]
        if not units[0]["whole"]:
            start, end = units[0]["sessions"]
            command += ["--session-range", f"{start}..{end}"]
        result = subprocess.run(command, capture_output=True, text=True,
                                preexec_fn=_die_with_parent())
        if result.returncode != 0:
            status = (f"killed by signal {-result.returncode}" if result.returncode < 0
                      else f"exit status {result.returncode}")
            tail = "\n".join(result.stderr.strip().splitlines()[-job["tail"]:])
            raise RuntimeError(f"`tics sweep` {status} on {os.uname().nodename}\n{tail}")
        if job["shared_out"] is not None:
            return {}
        files = {"sweep.toml": (out / "sweep.toml").read_bytes()}
        for kind in job["kinds"]:
            for path in sorted((out / kind).rglob("*.parquet")) if (out / kind).is_dir() else []:
                if not path.name.startswith("."):
                    files[str(path.relative_to(out))] = path.read_bytes()
        return files


# ---------------------------------------------------------------------------------------------
# The driver.
# ---------------------------------------------------------------------------------------------

def parse_args(argv):
    parser = argparse.ArgumentParser(
        description="Run a tics sweep on a Ray cluster (see the module docstring and "
                    "sweeps/README.md).")
    parser.add_argument("file", type=Path, help="a sweep file, e.g. sweeps/quick.toml")
    parser.add_argument("--out", type=Path, required=True, help="the results directory")
    parser.add_argument("--address", help="the Ray cluster (default: $RAY_ADDRESS, else a "
                                          "local cluster started for this run)")
    parser.add_argument("--num-cpus", type=int, help="CPUs of the local cluster (default: all)")
    parser.add_argument("--cpus-per-task", type=int, default=1,
                        help="CPUs each task reserves and its `tics --threads` (default 1)")
    parser.add_argument("--tics", help="the tics binary, at this path on every node")
    parser.add_argument("--ship-tics", action="store_true",
                        help="ship the binary (--tics's, or the default) to the nodes in the "
                             "job's runtime environment")
    parser.add_argument("--shared-fs", action="store_true",
                        help="all nodes see FILE and DIR at the same paths: tasks write into DIR")
    parser.add_argument("--split-workers", type=int,
                        help="plan for N workers instead of the cluster's CPUs / C")
    parser.add_argument("--min-task-steps", type=int, default=MIN_TASK_STEPS,
                        help="whole configurations estimated below N session-steps run "
                             "together, in tasks of at least N (0: one task per unit; "
                             f"default {MIN_TASK_STEPS})")
    args = parser.parse_args(argv)
    for name in ("num_cpus", "cpus_per_task", "split_workers"):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1, not {value}")
    if args.min_task_steps < 0:
        parser.error(f"--min-task-steps must be 0 or more, not {args.min_task_steps}")
    return args


def resolve_tics(given):
    """The binary the driver runs (and ships, or names to the workers)."""
    if given:
        found = shutil.which(given)
        if found is None:
            raise InputError(f"--tics {given}: no executable there; give the path of the "
                             "`tics` binary (build it with `cargo build --release`)")
        return str(Path(found).resolve())
    found = shutil.which("tics")
    if found:
        return str(Path(found).resolve())
    local = REPO / "target" / "release" / "tics"
    if local.is_file() and os.access(local, os.X_OK):
        return str(local)
    raise InputError("no `tics` on PATH nor at target/release/tics: build it with "
                     "`cargo build --release` or pass --tics PATH")


def read_sweep(path):
    """The sweep file's bytes and the maze maps it names, relative to its directory. Only
    parsed far enough to find the maps: `tics` checks everything else."""
    if not path.is_file():
        raise InputError(f"{path}: no such sweep file (format: sweeps/README.md)")
    data = path.read_bytes()
    try:
        table = tomllib.loads(data.decode())
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise InputError(f"{path}: not a TOML sweep file: {error}") from None
    maps = set()
    for block in [table.get("defaults", {})] + list(table.get("experiment", [])):
        value = block.get("map") if isinstance(block, dict) else None
        for name in value if isinstance(value, list) else [value]:
            # Kept as written: `sub/../a.map` needs `sub` on the worker too.
            if isinstance(name, str) and not os.path.isabs(name):
                maps.add(name)
    shipped = {}
    for name in sorted(maps):
        file = path.parent / name
        if file.is_file():
            shipped[name] = file.read_bytes()
    return data, shipped


def worker_sweep_path(file, maps):
    """Where a task puts the sweep file in its scratch directory: deep enough that every map
    path, `..` included, lands inside it, with the same relative paths as on the driver (the
    dataset records maps relative to the sweep file)."""
    depth = max((Path(name).parts.count("..") for name in maps), default=0)
    return os.path.join("sweep", *(["d"] * depth), file.name)


def run_tics(tics, *args, capture=True):
    return subprocess.run([tics, *map(str, args)], capture_output=capture, text=True)


def start_plan(tics, file, out, workers, folder):
    """`tics sweep FILE --plan` as a process of its own, so that its pilot runs while the
    cluster starts; `finish_plan` reads what it wrote."""
    plan_path = Path(folder) / "plan.json"
    command = [tics, "sweep", file, "--plan", "--workers", workers, "--out", out,
               "--plan-out", plan_path]
    process = subprocess.Popen([str(c) for c in command], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    return process, plan_path


def finish_plan(started, file):
    process, plan_path = started
    _, stderr = process.communicate()
    if process.returncode != 0:
        error = InputError if process.returncode == 2 else RuntimeError
        raise error(f"`tics sweep {file} --plan` exit status {process.returncode}:\n"
                    f"{stderr.strip()}")
    return json.loads(plan_path.read_text())


def group_units(units, min_steps):
    """The tasks of `units` (a plan's, largest first): each split configuration's part and each
    whole configuration of at least `min_steps` estimated session-steps alone; the smaller whole
    ones gathered, largest first, into tasks of at least `min_steps` (the last may hold less),
    since a task's start, its `tics` process and its adoption cost about the same whatever the
    task runs (sweeps/README.md, "Ray"). Largest task first."""
    tasks, group, steps = [], [], 0
    for unit in units:
        if not unit["whole"] or unit["estimated_steps"] >= min_steps:
            tasks.append([unit])
            continue
        group.append(unit)
        steps += unit["estimated_steps"]
        if steps >= min_steps:
            tasks.append(group)
            group, steps = [], 0
    if group:
        tasks.append(group)
    # Stable: equal tasks keep the plan's order.
    tasks.sort(key=lambda task: -sum(cost(unit) for unit in task))
    return tasks


def cost(unit):
    """A unit's estimated cost: the plan's weighted estimate (a plan of an older `tics` has
    only session-steps)."""
    return unit.get("estimated_cost", unit["estimated_steps"])


def describe(unit):
    """A unit as the messages name it."""
    where = "all sessions" if unit["whole"] else "sessions {}..{}".format(*unit["sessions"])
    return f"config {unit['config_index']} ({unit['experiment']}, {where})"


def describe_task(task):
    if len(task) == 1:
        return describe(task[0])
    return f"configs {','.join(str(i) for i in sorted(u['config_index'] for u in task))} " \
           "(all sessions)"


class Progress:
    """Units and session-steps done against the plan, on stderr: tqdm's bar on a terminal when
    tqdm is installed, else a line at most every PROGRESS_LINE_SECONDS (a log stays short). The
    ETA is by session-steps, since units differ in cost by 1000×."""

    def __init__(self, units, steps):
        self.units, self.steps, self.done_units, self.done_steps = units, steps, 0, 0
        self.start = self.last_line = time.monotonic()
        self.bar = None
        if sys.stderr.isatty():
            try:
                from tqdm import tqdm
            except ImportError:
                pass
            else:
                self.bar = tqdm(total=steps, unit="steps", unit_scale=True, file=sys.stderr,
                                dynamic_ncols=True, desc=f"0/{units} units")

    def advance(self, units):
        steps = sum(unit["estimated_steps"] for unit in units)
        self.done_units += len(units)
        self.done_steps += steps
        if self.bar is not None:
            self.bar.set_description(f"{self.done_units}/{self.units} units", refresh=False)
            self.bar.update(steps)
            return
        now = time.monotonic()
        if now - self.last_line < PROGRESS_LINE_SECONDS and self.done_units < self.units:
            return
        self.last_line = now
        left = self.steps - self.done_steps
        eta = (now - self.start) * left / self.done_steps if self.done_steps else 0.0
        print(f"{self.done_units}/{self.units} units, {self.done_steps:.3g}/{self.steps:.3g} "
              f"session-steps, ETA {eta:.0f} s", file=sys.stderr, flush=True)

    def note(self, text):
        (self.bar.write if self.bar is not None else print)(text, file=sys.stderr)

    def close(self):
        if self.bar is not None:
            self.bar.close()


class Adopter:
    """Writes returned files into a staging directory next to DIR and has `tics sweep --adopt`
    verify and publish them: the driver's only way of writing into DIR."""

    def __init__(self, tics, file, out):
        self.tics, self.file, self.out = tics, file, out

    def adopt(self, batch):
        out = self.out.resolve()
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.ray-staging-", dir=out.parent))
        try:
            for files in batch:
                for rel, data in files.items():
                    target = staging / rel
                    target.parent.mkdir(parents=True, exist_ok=True)
                    target.write_bytes(data)
            result = run_tics(self.tics, "sweep", self.file, "--out", out, "--adopt", staging)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        if result.returncode != 0:
            raise RuntimeError(f"`tics sweep --adopt` exit status {result.returncode}:\n"
                               f"{result.stderr.strip()}")


def cluster_address(args):
    return args.address or os.environ.get("RAY_ADDRESS")


def on_loopback(address):
    """Whether the cluster is a local one started for this run (no address), or one on this
    machine's loopback interface."""
    if not address:
        return True
    host = address.split("://", 1)[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")


def local_cpus(args):
    """The CPUs of the local cluster this run starts."""
    if args.num_cpus:
        return args.num_cpus
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def connect(ray, args, runtime_env):
    options = {"runtime_env": runtime_env, "log_to_driver": False}
    address = cluster_address(args)
    if address:
        ray.init(address=address, **options)
    else:
        # "local": a cluster of its own, even where `ray start` left one (or its stale address).
        # It serves this driver only, so every server of it listens on loopback: the node's
        # address (kept on loopback by LOOPBACK_ONLY, see `run`) is what Ray 2.61 binds its
        # GCS, raylet, object manager, workers and agents to (the dashboard, off here, binds to
        # `dashboard_host`, loopback by default).
        ray.init(address="local", num_cpus=local_cpus(args), include_dashboard=False,
                 _node_ip_address="127.0.0.1", **options)
    return int(ray.cluster_resources().get("CPU", 0))


def run(args):
    tics = resolve_tics(args.tics)
    sweep_bytes, maps = read_sweep(args.file)
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out}: a file, not a directory; give a results directory")
    if on_loopback(cluster_address(args)):
        # Ray 2.61 rewrites a loopback address (and `_node_ip_address="127.0.0.1"`) into the
        # machine's outward IP, unless it takes the machine for one that runs no multi-node
        # clusters: without this, the local cluster would listen on the network, and a driver
        # could not reach a cluster that listens on loopback only. Read when ray is imported.
        os.environ[LOOPBACK_ONLY] = "0"
    try:
        import ray
    except ImportError:
        raise InputError("the `ray` package is not installed: "
                         "pip install -r sweeps/requirements.txt") from None

    with tempfile.TemporaryDirectory(prefix="tics-ray-") as scratch:
        runtime_env, task_tics = None, tics
        if args.ship_tics:
            shipped = Path(scratch) / "ship"
            shipped.mkdir()
            shutil.copy2(tics, shipped / "tics")
            runtime_env, task_tics = {"working_dir": str(shipped)}, os.path.join(".", "tics")

        def plan_for(cpus):
            workers = args.split_workers or max(1, cpus // args.cpus_per_task)
            return start_plan(tics, args.file.resolve(), args.out, workers, scratch)

        # A local cluster's CPUs are known before it starts: its pilot runs meanwhile.
        planning = None if cluster_address(args) else plan_for(local_cpus(args))
        try:
            cpus = connect(ray, args, runtime_env)
        except BaseException:
            if planning is not None:
                planning[0].kill()
                planning[0].wait()
            raise
        try:
            if cpus < args.cpus_per_task:
                raise InputError(f"--cpus-per-task {args.cpus_per_task}: the cluster has only "
                                 f"{cpus} CPUs")
            # A job's first tasks wait for Ray to start its workers (seconds each on a busy
            # machine): started now, they come up while the pilot runs.
            warm = ray.remote(num_cpus=args.cpus_per_task, max_retries=0)(_started)
            warming = [warm.remote() for _ in range(cpus // args.cpus_per_task)]
            plan = finish_plan(planning or plan_for(cpus), args.file)
            del warming
            return execute(ray, args, plan, tics, task_tics, sweep_bytes, maps)
        finally:
            ray.shutdown()


def execute(ray, args, plan, tics, task_tics, sweep_bytes, maps):
    todo = [unit for unit in plan["units"] if not unit["done"]]
    skipped = len(plan["units"]) - len(todo)
    print(f"{plan['sweep']}: {len(plan['units'])} units for {plan['workers']} workers, "
          f"{skipped} already in {args.out}, {len(todo)} to run", file=sys.stderr)
    shared = args.shared_fs
    base = {
        "tics": task_tics,
        "threads": args.cpus_per_task,
        "tail": ERROR_TAIL_LINES,
        "kinds": RESULT_KINDS,
        "scratch_bytes": SCRATCH_BYTES,
        "shared_out": str(args.out.resolve()) if shared else None,
        "sweep_path": str(args.file.resolve()),
        "sweep_rel": worker_sweep_path(args.file, maps),
        "sweep_bytes": None if shared else sweep_bytes,
        "maps": {} if shared else maps,
    }
    remote = ray.remote(num_cpus=args.cpus_per_task, max_retries=0)(run_task)
    # The sweep's text and maps go to the object store once, not once per task.
    shared_ref = ray.put(base)

    def submit(task, attempt):
        pending[remote.remote(shared_ref, task)] = (task, attempt)

    tasks = group_units(todo, args.min_task_steps)
    if len(tasks) < len(todo):
        print(f"{len(todo)} units in {len(tasks)} tasks (whole configurations under "
              f"{args.min_task_steps} estimated session-steps together)", file=sys.stderr)
    adopter = Adopter(tics, args.file, args.out)
    progress = Progress(len(todo), sum(u["estimated_steps"] for u in todo))
    pending = {}
    for task in tasks:
        submit(task, 0)
    failed, returned = [], []  # returned: (task, files) not yet adopted
    last_adoption = time.monotonic()

    def adopt():
        nonlocal last_adoption
        if returned and not shared:
            adopter.adopt([files for _, files in returned])
        for task, _ in returned:
            progress.advance(task)
        returned.clear()
        last_adoption = time.monotonic()

    try:
        while pending:
            if returned:
                # Until the next adoption is due, collect whatever finishes.
                due = max(0.0, last_adoption + ADOPT_EVERY_SECONDS - time.monotonic())
                ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=due)
            else:
                ray.wait(list(pending), num_returns=1)
                ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=0)
            for ref in ready:
                task, attempt = pending.pop(ref)
                try:
                    returned.append((task, ray.get(ref)))
                except Exception as error:  # any task, worker or node failure
                    message = task_error(error)
                    if len(task) > 1:
                        # Which of its units failed is not known: each runs again alone.
                        progress.note(f"{describe_task(task)} failed, retrying its {len(task)} "
                                      f"units one by one: {message.splitlines()[0]}")
                        for unit in task:
                            submit([unit], attempt + 1)
                    elif attempt < RETRIES:
                        progress.note(f"{describe(task[0])} failed, retrying: "
                                      f"{message.splitlines()[0]}")
                        submit(task, attempt + 1)
                    else:
                        failed.append((task[0], message))
            if returned and (shared or not pending
                             or time.monotonic() >= last_adoption + ADOPT_EVERY_SECONDS):
                adopt()
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        adopt()
        progress.close()
        print(f"interrupted: what was adopted is in {args.out}; the same command finishes "
              "the rest", file=sys.stderr)
        return 130
    progress.close()
    if failed:
        print(f"{len(failed)} unit(s) failed twice; the others are in {args.out}, and the same "
              "command runs only what is missing:", file=sys.stderr)
        for unit, message in sorted(failed, key=lambda f: (f[0]["config_index"],
                                                          f[0]["sessions"])):
            print(f"  {describe(unit)}:", file=sys.stderr)
            for line in message.splitlines():
                print(f"    {line}", file=sys.stderr)
        return 1
    report = run_tics(tics, "report", args.out, capture=False)
    return 0 if report.returncode == 0 else 1


def task_error(error):
    """The end of a failed task's message: `tics`'s stderr, or Ray's reason for a lost
    worker."""
    cause = getattr(error, "cause", None)
    text = str(cause) if isinstance(cause, RuntimeError) else str(error)
    lines = text.strip().splitlines()
    return "\n".join(lines[-ERROR_TAIL_LINES - 1:]) or type(error).__name__


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        return run(args)
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
