#!/usr/bin/env bash
# Every test of the project, on a Debian machine with Rust and Python >= 3.11 and nothing else:
# the Rust crate (unit, integration and doc tests), then the Python analysis, sweep scripts and
# `tics` module (python/) under pytest, against the binary `cargo test` built.
#
# What the tests need besides Rust is installed by tests/install.sh, in the background while
# cargo compiles: chromium, and the locked Python packages in target/test-venv. Everything is
# compiled once, in the release profile that the main command (`cargo run --release`), the
# tests and the Python module share. Each stage's wall time goes to stderr.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/test-venv
log=target/install.log
started=$SECONDS

stage() {
    echo "run_all: $1: $((SECONDS - $2)) s" >&2
}

mkdir -p target
# A session (process group) of its own, so that a failure here ends all of it.
setsid bash tests/install.sh "$venv" >"$log" 2>&1 &
installer=$!
trap 'kill -- -"$installer" 2>/dev/null || true' EXIT

t=$SECONDS
cargo test --release --no-fail-fast
stage "cargo test --release --no-fail-fast" "$t"

t=$SECONDS
if ! wait "$installer"; then
    cat "$log" >&2
    exit 1
fi
trap - EXIT
sed 's/^/run_all: /' "$log" >&2
stage "waiting for tests/install.sh" "$t"
python=$PWD/$venv/bin/python

t=$SECONDS
deps=target/release/deps
compiled=$(ls "$deps")
# Built by the locked maturin of the venv (pip's build isolation would fetch an unlocked one),
# in the same profile and target/ as the tests: it compiles only the module and pyo3.
rm -rf target/wheels
"$PWD/$venv/bin/maturin" build --quiet --release -m python/Cargo.toml \
    --interpreter "$python" --out target/wheels
"$python" -m pip install --quiet --disable-pip-version-check --no-deps --force-reinstall \
    target/wheels/*.whl
stage "maturin build and pip install of the module" "$t"
# A crate of the core's graph compiled again means that the module's build resolved other
# features than the tests' (Cargo.toml lists the features they share).
again=$(comm -12 \
    <(cargo tree -p tics -e normal,build --prefix none -f '{lib}' | sed 's/ .*//' | sort -u) \
    <(ls "$deps" | sort | comm -13 <(echo "$compiled" | sort) - |
        sed -n 's/^lib\(.*\)-[0-9a-f]*\.rlib$/\1/p' | sort -u))
if [ -n "$again" ]; then
    echo "tests/run_all.sh: the Python module's build compiled again crates the tests had" \
        "compiled, with other features: $(echo $again); unify them in Cargo.toml" >&2
    exit 1
fi

t=$SECONDS
# The slowest tests are listed, so that what makes the test command slow shows in its log.
TICS_BIN="$PWD/target/release/tics" "$python" -m pytest -q --durations=15 tests/python
stage "pytest" "$t"
echo "run_all: every test passed in $((SECONDS - started)) s" >&2
