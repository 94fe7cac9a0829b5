#!/usr/bin/env bash
# Every test of the project: the Rust crate (unit, integration, doc tests) and the Python
# analysis, which runs against the release binary that `cargo test --release` builds.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check -r analysis/requirements.txt
cargo test --release
TICS_BIN="$PWD/target/release/tics" python3 -m pytest -q tests/python
