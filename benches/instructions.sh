#!/usr/bin/env bash
# Instructions per session-step: a machine-independent cost figure for the engines.
#
# Counts instructions with `valgrind --tool=callgrind` (install it with
# `apt-get install valgrind`) on a build for x86-64-v3 (see .cargo/config.toml), one thread,
# for the four configurations of `tics bench`. Each configuration runs twice, with N and 2N
# sessions (300 episodes each); the difference of the two counts over the difference of their
# session-steps is the cost of a session-step, without the start-up and the configuration's
# fixed work. The count is the same for the same binary and inputs whatever else the machine
# is doing; it differs between CPUs only through the SIMD width the build uses, and between
# builds (profiles, compiler versions).
#
# glibc's memset clears large blocks with `rep stosb`, and callgrind counts every iteration of
# a `rep` instruction, so zeroing a session's 4 KB table would count some 4000 instructions
# where the CPU runs one; the tunable below makes memset use its vector loop instead (one
# counted store per 32 bytes, the same result), so the figure measures the simulator's own
# work rather than glibc's choice of string instruction.
#
#   benches/instructions.sh [ENGINE] [N]     ENGINE: batch (default) or reference; N: 256
#   benches/instructions.sh --check          compares with benches/instructions.baseline and
#                                            fails when a figure rose more than 2 %
#   benches/instructions.sh --update         rewrites the baseline's lines for this build
#   --profile NAME                           builds and counts `cargo build --profile NAME`
#                                            (default release); the baseline has lines per
#                                            profile, since counts differ between builds
#   TICS_BIN=path/to/tics                    counts another binary (no cargo build)
#
# The budget (--check) is not a timing assert: counts are deterministic, so a figure that
# rises is a change of code or of compiler. A change that must cost more updates the
# baseline (--update) in the same commit and says why.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=table
profile=release
args=()
while [ $# -gt 0 ]; do
    case $1 in
        --check) mode=check ;;
        --update) mode=update ;;
        --profile) profile=$2; shift ;;
        --profile=*) profile=${1#--profile=} ;;
        -h|--help) sed -n '2,30p' "$0"; exit 0 ;;
        *) args+=("$1") ;;
    esac
    shift
done
baseline=benches/instructions.baseline
# The budget's sizes: small enough for CI (about a minute under callgrind), large enough
# that the per-session work is spread over thousands of steps.
check_engine=batch
check_sessions=64
if [ "$mode" = table ]; then
    engine=${args[0]:-batch}
    sessions=${args[1]:-256}
else
    if [ ${#args[@]} -gt 0 ]; then
        echo "benches/instructions.sh: --check and --update take no ENGINE or N (the budget counts $check_engine with $check_sessions sessions)" >&2
        exit 2
    fi
    engine=$check_engine
    sessions=$check_sessions
fi
case $engine in
    batch|reference) ;;
    *) echo "benches/instructions.sh: ENGINE must be batch or reference, not '$engine'" >&2; exit 2 ;;
esac
if ! [[ $sessions =~ ^[1-9][0-9]*$ ]]; then
    echo "benches/instructions.sh: N must be a positive number of sessions, not '$sessions'" >&2
    exit 2
fi
if ! command -v valgrind >/dev/null; then
    echo "benches/instructions.sh: valgrind is not installed; apt-get install valgrind" >&2
    exit 2
fi
if [ -z "${TICS_BIN:-}" ]; then
    cargo build --profile "$profile" --quiet --bin tics
    dir=$profile
    [ "$profile" = dev ] && dir=debug
    bin=target/$dir/tics
else
    bin=$TICS_BIN
fi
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

: >"$work/figures"
for config in "sorting FB+PU" "sorting RL" "maze RL+PU" "maze FB"; do
    read -r domain model <<<"$config"
    read -r i1 s1 < <(count "$domain" "$model" "$sessions")
    read -r i2 s2 < <(count "$domain" "$model" $((2 * sessions)))
    python3 -c 'import sys; c, i1, s1, i2, s2 = sys.argv[1], *map(int, sys.argv[2:]); print(f"{c}\t{s2 - s1}\t{(i2 - i1) / (s2 - s1):.1f}")' \
        "$config" "$i1" "$s1" "$i2" "$s2" >>"$work/figures"
done

python3 - "$mode" "$baseline" "$profile" "$engine" "$sessions" "$work/figures" <<'EOF'
import sys
mode, path, profile, engine, sessions, figures = sys.argv[1:]
rows = [line.rstrip("\n").split("\t") for line in open(figures)]
key = (profile, engine, sessions)
HEADER = ("# Instructions per session-step that `benches/instructions.sh --check` holds the\n"
          "# engines to (fails above +2 %): profile, engine, sessions N, configuration, figure.\n"
          "# Rewritten by `benches/instructions.sh --update [--profile NAME]`.\n")

def read_baseline():
    kept, figures = [], {}
    try:
        lines = open(path).read().splitlines()
    except FileNotFoundError:
        return kept, figures
    for line in lines:
        if not line.strip() or line.startswith("#"):
            continue
        fields = line.split("\t")
        if len(fields) != 5:
            sys.exit(f"benches/instructions.sh: {path}: a line that is not 5 tab-separated fields: {line!r}")
        if tuple(fields[:3]) == key:
            figures[fields[3]] = float(fields[4])
        else:
            kept.append(line)
    return kept, figures

if mode == "table":
    print(f"{'configuration':<14} {'session-steps':>13} {'instr/step':>10}")
    for name, steps, figure in rows:
        print(f"{name:<14} {steps:>13} {figure:>10}")
elif mode == "update":
    kept, _ = read_baseline()
    with open(path, "w") as out:
        out.write(HEADER)
        for line in kept + ["\t".join([profile, engine, sessions, name, figure]) for name, _, figure in rows]:
            out.write(line + "\n")
    print(f"{path}: {len(rows)} figures for profile {profile}, {engine} {sessions}")
    for name, _, figure in rows:
        print(f"{name:<14} {figure:>10}")
else:
    _, budget = read_baseline()
    if not budget:
        sys.exit(f"benches/instructions.sh: {path} has no figures for profile {profile}, engine "
                 f"{engine}, {sessions} sessions; record them with `benches/instructions.sh "
                 f"--update --profile {profile}`")
    failed = []
    print(f"{'configuration':<14} {'baseline':>9} {'now':>9} {'change':>8}  (profile {profile}, {engine} {sessions})")
    for name, _, figure in rows:
        now = float(figure)
        if name not in budget:
            sys.exit(f"benches/instructions.sh: {path} has no figure for {name!r} (profile {profile}); "
                     f"record it with `benches/instructions.sh --update --profile {profile}`")
        change = now / budget[name] - 1
        flag = "  over budget" if change > 0.02 else ""
        if flag:
            failed.append(name)
        print(f"{name:<14} {budget[name]:>9.1f} {now:>9.1f} {change:>+7.1%}{flag}")
    if failed:
        sys.exit(f"benches/instructions.sh: {', '.join(failed)} cost more than 2 % above {path}; "
                 "find the cause (callgrind_annotate), or, if the cost is wanted, record it with "
                 f"`benches/instructions.sh --update --profile {profile}` in the same commit and say why")
    print("within 2 % of the baseline")
EOF
