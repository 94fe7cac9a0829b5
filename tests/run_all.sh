#!/usr/bin/env bash
# Every test of the project: the Rust crate (unit, integration, doc tests) and the Python
# analysis and the `tics` Python module (python/), which run against the binary that
# `cargo test` builds. The `ci` profile (Cargo.toml) is the release build without link-time
# optimisation: the same bits, and each test binary links in seconds.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check -r analysis/requirements.txt
# ray, for sweeps/ray_sweep.py and its tests (tests/python/test_cluster.py).
python3 -m pip install --quiet --disable-pip-version-check -r sweeps/requirements.txt
cargo test --profile ci
# The module is built in the same profile (maturin passes the argument on to cargo).
MATURIN_PEP517_ARGS="--profile ci" python3 -m pip install --quiet --disable-pip-version-check ./python
TICS_BIN="$PWD/target/ci/tics" python3 -m pytest -q tests/python
