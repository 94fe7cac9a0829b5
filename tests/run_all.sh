#!/usr/bin/env bash
# Every test of the project: the Rust crate (unit, integration, doc tests) and the Python
# analysis and the `tics` Python module (python/), which run against the release binary that
# `cargo test --release` builds.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check -r analysis/requirements.txt
# ray, for sweeps/ray_sweep.py and its tests (tests/python/test_cluster.py).
python3 -m pip install --quiet --disable-pip-version-check -r sweeps/requirements.txt
cargo test --release
# The module's build shares target/ and the core's compiled crates with the line above.
python3 -m pip install --quiet --disable-pip-version-check ./python
TICS_BIN="$PWD/target/release/tics" python3 -m pytest -q tests/python
