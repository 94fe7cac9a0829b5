#!/usr/bin/env python3
"""CPU time per session-step of every model on every domain: the weights of the balanced plan
(`STEP_NS` in src/shell/workload.rs), which a session-step alone does not measure, since a step
of maze RL+PU costs about twice one of maze FB.

    benches/step_costs.py [--repeat R] [--min-cpu SECONDS]
    TICS_BIN=path/to/tics benches/step_costs.py       (default: target/release/tics)

Each pair runs `tics run --domain D --model M --threads 1` at the paper sweep's defaults (1000
episodes of at most 1000 steps, 100 stable episodes), with sessions doubled from 16 until a run
takes at least --min-cpu seconds of CPU (so that start-up and the clock's tick are under a
percent of it); the figure is CPU time (user + system, of the child) over session-steps, the
least of R runs: another process on the machine only ever adds time. Pairs `tics run` refuses
are left out. Prints the table as Rust source, to paste over STEP_NS, and the machine, for
STEP_NS_MACHINE. CPU-heavy (a few minutes): run it on a quiet machine.
"""

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DOMAINS = ("sorting", "maze", "maze-simplified", "robot-sorting")
# SPEC §4.5's models, in its order (`Model::ALL`).
MODELS = ("RL", "FB", "RL+FB", "RL+PU", "FB+PU", "RL+FB+PU", "RL+RU", "FB+RU", "RL+FB+RU")
RUST_DOMAIN = {"sorting": "Sorting", "maze": "Maze", "maze-simplified": "MazeSimplified",
               "robot-sorting": "RobotSorting"}


def run(tics, domain, model, sessions):
    """(CPU seconds, session-steps) of one `tics run`, or None when it refuses the pair."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run(
        [tics, "run", "--domain", domain, "--model", model, "--threads", "1",
         "--sessions", str(sessions), "--episodes", "1000", "--max-steps", "1000",
         "--stable-episodes", "100", "--json"],
        capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode == 2:
        return None
    if result.returncode != 0:
        sys.exit(f"`tics run --domain {domain} --model {model}` exit status "
                 f"{result.returncode}:\n{result.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, json.loads(result.stdout)["session_steps"]


def cpu_model():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--min-cpu", type=float, default=1.0)
    args = parser.parse_args()
    tics = os.environ.get("TICS_BIN", str(REPO / "target" / "release" / "tics"))
    rows = []
    for domain in DOMAINS:
        for model in MODELS:
            sessions, first = 16, run(tics, domain, model, 16)
            if first is None:
                print(f"{domain} {model}: refused by tics run, left out", file=sys.stderr)
                continue
            while first[0] < args.min_cpu and sessions < 1 << 20:
                sessions *= 2
                first = run(tics, domain, model, sessions)
            runs = [first] + [run(tics, domain, model, sessions)
                              for _ in range(args.repeat - 1)]
            ns = min(cpu / steps for cpu, steps in runs) * 1e9
            print(f"{domain} {model}: {sessions} sessions, {runs[0][1]} session-steps, "
                  f"{ns:.1f} ns per step", file=sys.stderr)
            rows.append((domain, model, ns))
    print(f'const STEP_NS_MACHINE: &str = "{cpu_model()}, {os.cpu_count()} CPUs";')
    print("const STEP_NS: &[(DomainKind, &str, f64)] = &[")
    for domain, model, ns in rows:
        print(f'    (DomainKind::{RUST_DOMAIN[domain]}, "{model}", {ns:.1f}),')
    print("];")


if __name__ == "__main__":
    main()
