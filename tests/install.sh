#!/usr/bin/env bash
# What the tests need besides Rust, on a Debian machine with Python >= 3.11: chromium (the HTML
# report's tests render with it) from the system packages, as root or through sudo, and the
# Python packages of tests/requirements.lock (exact versions and hashes) in a virtual
# environment of their own, VENV. The environment is made afresh whenever the lock changed,
# and always under CI (CI set, and not 0 or false): only pip's download cache outlives it.
#
#   bash tests/install.sh VENV
#
# tests/run_all.sh runs it while cargo compiles. A package that cannot be installed ends it
# with exit status 1 and one line saying which and what to do.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${1:?usage: bash tests/install.sh VENV}
lock=tests/requirements.lock

fail() {
    echo "tests/install.sh: $*" >&2
    exit 1
}

timed() {
    local what=$1 start=$SECONDS
    shift
    "$@" || return
    echo "install: $what: $((SECONDS - start)) s" >&2
}

# apt_install PACKAGE WHY
apt_install() {
    local sudo=()
    command -v apt-get >/dev/null ||
        fail "$1 is missing ($2) and there is no apt-get here: install $1 and run again"
    if [ "$(id -u)" -ne 0 ]; then
        command -v sudo >/dev/null ||
            fail "$1 is missing ($2); installing it needs root or sudo: run \`apt-get install $1\` as root"
        sudo=(sudo)
    fi
    { "${sudo[@]}" apt-get update -qq && "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive \
        apt-get install -y -qq "$1"; } >/dev/null ||
        fail "\`apt-get install $1\` failed ($2): install it by hand and run again"
}

python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))' ||
    fail "$(python3 --version 2>&1) is too old: the tests need Python 3.11 or newer"
if ! command -v chromium >/dev/null; then
    timed "apt-get install chromium" apt_install chromium "the HTML report's tests render with it"
    command -v chromium >/dev/null || fail "chromium is installed but not on PATH"
fi
if ! command -v valgrind >/dev/null; then
    timed "apt-get install valgrind" apt_install valgrind "benches/instructions.sh --check counts instructions with it"
fi
# Debian's python3 makes virtual environments only with python3-venv.
python3 -c 'import ensurepip' 2>/dev/null ||
    timed "apt-get install python3-venv" apt_install python3-venv \
        "python3 makes the tests' virtual environment with it"

digest=$(sha256sum "$lock" | cut -d' ' -f1)
ci=${CI:-}
case $ci in "" | 0 | false) fresh=false ;; *) fresh=true ;; esac
if $fresh || [ "$(cat "$venv/lock.sha256" 2>/dev/null)" != "$digest" ]; then
    rm -rf "$venv"
    python3 -m venv "$venv" || fail "python3 -m venv $venv failed"
    timed "pip install -r $lock" "$venv/bin/python" -m pip install --quiet \
        --disable-pip-version-check --require-hashes -r "$lock" ||
        fail "pip could not install $lock into $venv (see above)"
    echo "$digest" >"$venv/lock.sha256"
fi
