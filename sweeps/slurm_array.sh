#!/usr/bin/env bash
# Run a tics sweep as a Slurm job array: task K of N runs worker K's units of the balanced
# plan (`tics sweep FILE --shard K/N --plan DIR.plan.json`) into one shared results directory.
#
#   sbatch sweeps/slurm_array.sh FILE DIR
#   sbatch --array=0-31 --cpus-per-task=8 --time=12:00:00 sweeps/slurm_array.sh FILE DIR
#
# Flags given to sbatch override the #SBATCH lines below. The array may start at 0 or 1 (task K
# is SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN + 1) but must be one contiguous range, so that
# N = SLURM_ARRAY_TASK_COUNT workers share the plan; a `%M` throttle is fine.
#
# The plan: the first task to start makes it (a pilot of a few sessions per configuration,
# seconds for the paper sweep) and publishes it as DIR.plan.json with a hard link, which either
# succeeds whole or finds the file there — no lock to go stale, and atomic on NFS too. Tasks that
# lose the race use the published plan, so all N run shards of one plan. It lives beside DIR,
# not in it, because `tics sweep` takes a new directory only while it is empty. PLAN=FILE
# names another place. To look at the plan before submitting, make it with the same N:
#   tics sweep FILE --plan --workers N --out DIR --plan-out DIR.plan.json
# Resuming: submit the same command again. Each task skips the units already complete in DIR
# (`tics sweep` checks every file), so only what is missing runs. A plan for another N, or for
# an edited sweep file, is refused: move DIR.plan.json aside to plan afresh.
#
# Needs: FILE, its maps and DIR on a filesystem every node sees; `tics` on PATH on the nodes, or
# TICS=/path/to/tics (sbatch passes the submitting shell's environment by default).
# Exit status: 2 bad arguments or environment, else that of `tics sweep`.
#
#SBATCH --job-name=tics-sweep
#SBATCH --array=1-8
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=2G
#SBATCH --time=04:00:00
#SBATCH --output=tics-sweep-%A_%a.out

set -euo pipefail

fail() {
    echo "slurm_array.sh: $*" >&2
    exit 2
}

[ $# -eq 2 ] || fail "usage: sbatch sweeps/slurm_array.sh FILE DIR"
file=$1
dir=$2
tics=${TICS:-tics}
command -v "$tics" >/dev/null ||
    fail "no tics binary '$tics': put tics on PATH or set TICS=/path/to/tics"
[ -f "$file" ] || fail "$file: no such sweep file"

[ -n "${SLURM_ARRAY_TASK_ID:-}" ] ||
    fail "SLURM_ARRAY_TASK_ID is not set: submit with sbatch (an array job), not bash"
for name in SLURM_ARRAY_TASK_MIN SLURM_ARRAY_TASK_MAX SLURM_ARRAY_TASK_COUNT; do
    value=${!name:-}
    [[ $value =~ ^[0-9]+$ ]] ||
        fail "$name is '${value}', not a number: is this an array job?"
done
[[ $SLURM_ARRAY_TASK_ID =~ ^[0-9]+$ ]] ||
    fail "SLURM_ARRAY_TASK_ID is '$SLURM_ARRAY_TASK_ID', not a number"
if [ "${SLURM_ARRAY_TASK_STEP:-1}" != 1 ] ||
    [ $((SLURM_ARRAY_TASK_MAX - SLURM_ARRAY_TASK_MIN + 1)) -ne "$SLURM_ARRAY_TASK_COUNT" ]; then
    fail "the array must be one contiguous range (e.g. --array=1-8 or 0-7), not" \
        "$SLURM_ARRAY_TASK_MIN..$SLURM_ARRAY_TASK_MAX with $SLURM_ARRAY_TASK_COUNT tasks"
fi
shard=$((SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1))
workers=$SLURM_ARRAY_TASK_COUNT
threads=${SLURM_CPUS_PER_TASK:-1}

plan=${PLAN:-${dir%/}.plan.json}
if [ ! -e "$plan" ]; then
    mkdir -p "$(dirname "$plan")"
    mine=$plan.$shard-$$.partial
    trap 'rm -f "$mine"' EXIT
    "$tics" sweep "$file" --plan --workers "$workers" --out "$dir" --plan-out "$mine" >/dev/null
    # ln fails if another task published first: then that task's plan is everyone's.
    ln "$mine" "$plan" 2>/dev/null || true
    rm -f "$mine"
fi
planned=$(sed -n 's/.*"workers": *\([0-9][0-9]*\).*/\1/p' "$plan" | head -n 1)
[ "$planned" = "$workers" ] ||
    fail "$plan is for ${planned:-an unknown number of} workers, this array has $workers" \
        "tasks: submit an --array of $planned tasks, or move $plan aside to plan afresh"

echo "slurm_array.sh: task $SLURM_ARRAY_TASK_ID is shard $shard/$workers of $plan" >&2
exec "$tics" sweep "$file" --out "$dir" --shard "$shard/$workers" --plan "$plan" \
    --threads "$threads" --no-report
