#!/usr/bin/env bash
# Instructions per session-step: a machine-independent cost figure for the engines.
#
# Counts instructions with `valgrind --tool=callgrind` (install it with
# `apt-get install valgrind`) on the release build (x86-64-v3, see .cargo/config.toml), one
# thread, for the four configurations of `tics bench`. Each configuration runs twice, with N
# and 2N sessions (300 episodes each); the difference of the two counts over the difference of
# their session-steps is the cost of a session-step, without the start-up and the
# configuration's fixed work. The count is the same for the same binary and inputs whatever
# else the machine is doing; it differs between CPUs only through the SIMD width the build
# uses, and between builds.
#
# glibc's memset clears large blocks with `rep stosb`, and callgrind counts every iteration of
# a `rep` instruction, so zeroing a session's 4 KB table would count some 4000 instructions
# where the CPU runs one; the tunable below makes memset use its vector loop instead (one
# counted store per 32 bytes, the same result), so the figure measures the simulator's own
# work rather than glibc's choice of string instruction.
#
#   benches/instructions.sh [ENGINE] [N]    ENGINE: batch (default) or reference; N: 256
#   TICS_BIN=path/to/tics benches/instructions.sh     counts another build (no cargo build)
set -euo pipefail
cd "$(dirname "$0")/.."
engine=${1:-batch}
sessions=${2:-256}
if ! command -v valgrind >/dev/null; then
    echo "benches/instructions.sh: valgrind is not installed; apt-get install valgrind" >&2
    exit 2
fi
if [ -z "${TICS_BIN:-}" ]; then
    cargo build --release --quiet
fi
bin=${TICS_BIN:-target/release/tics}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# Instructions and session-steps of one run: "<instructions> <session-steps>".
count() {
    local domain=$1 model=$2 n=$3
    GLIBC_TUNABLES=glibc.cpu.x86_rep_stosb_threshold=4294967295 \
        valgrind --tool=callgrind --callgrind-out-file="$work/out" \
        "$bin" run --domain "$domain" --model "$model" --engine "$engine" --threads 1 \
        --sessions "$n" --episodes 300 --stable-episodes 100 --json \
        >"$work/json" 2>"$work/log"
    local instructions steps
    instructions=$(sed -n 's/^summary: //p' "$work/out")
    steps=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["session_steps"])' "$work/json")
    echo "$instructions $steps"
}

printf '%-14s %12s %14s\n' configuration session-steps instr/step
for config in "sorting FB+PU" "sorting RL" "maze RL+PU" "maze FB"; do
    read -r domain model <<<"$config"
    read -r i1 s1 < <(count "$domain" "$model" "$sessions")
    read -r i2 s2 < <(count "$domain" "$model" $((2 * sessions)))
    python3 -c 'import sys; c, i1, s1, i2, s2 = sys.argv[1], *map(int, sys.argv[2:]); print(f"{c:<14} {s2 - s1:>12} {(i2 - i1) / (s2 - s1):>14.1f}")' \
        "$config" "$i1" "$s1" "$i2" "$s2"
done
