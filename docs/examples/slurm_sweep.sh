#!/usr/bin/env bash
# A sweep as a Slurm job array: one shard per array task, then a merge job that runs when every
# shard has ended and writes the aggregate (results/<name>/<sweep id>/aggregate.md and .csv).
#
# Usage, from the repository root on the cluster's login node (the repository and results/ on a file
# system every node sees; build once first: scripts/setup, or BUILD_DIR=... scripts/setup):
#
#   docs/examples/slurm_sweep.sh scenarios/solver_comparison.yaml [SHARDS] [SWEEP_ID] [-- extra issmpc run args]
#
#   SHARDS    number of array tasks (default 10); shard I runs the cases with index mod SHARDS = I-1,
#             so more shards than cases only leaves some tasks idle
#   SWEEP_ID  the sweep folder name shared by all shards (default: <scenario stem>-<UTC time>)
#   extra     e.g. -- --set sweep.seed=[1,2] --jobs 4
#
# It submits itself twice: `sbatch --array=1-SHARDS` for the shards and `sbatch --dependency=afterany:<array
# job>` for the merge (afterany: a failed case is recorded, not fatal; the merge reports missing cases
# with exit status 1 if a shard did not run). Adjust the #SBATCH lines below (time, memory, partition)
# to your cluster; each task runs its cases on --cpus-per-task cores (issmpc run --jobs defaults to
# all cores it sees: Slurm's cpuset). The merge can be repeated by hand at any time:
#   build/bin/issmpc merge results/<name>/<sweep id>
#
#SBATCH --job-name=issmpc-sweep
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=1G
#SBATCH --time=02:00:00
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail

BUILD_DIR=${BUILD_DIR:-build}
ISSMPC=${ISSMPC:-$BUILD_DIR/bin/issmpc}

if [[ "${ISSMPC_SWEEP_ROLE:-submit}" == "shard" ]]; then
  # One array task: shard SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT.
  cd "$ISSMPC_SWEEP_ROOT"
  exec "$ISSMPC" run "$ISSMPC_SWEEP_SCENARIO" --run-id "$ISSMPC_SWEEP_ID" --quiet \
    --shard "${SLURM_ARRAY_TASK_ID}/${ISSMPC_SWEEP_SHARDS}" ${ISSMPC_SWEEP_EXTRA:-}
fi
if [[ "${ISSMPC_SWEEP_ROLE:-submit}" == "merge" ]]; then
  cd "$ISSMPC_SWEEP_ROOT"
  exec "$ISSMPC" merge "$ISSMPC_SWEEP_DIR"
fi

# ---- submission (on the login node) ----
if [[ $# -lt 1 || "$1" == "-h" || "$1" == "--help" ]]; then
  sed -n '2,22p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
  exit 2
fi
scenario=$1; shift
shards=${1:-10}; [[ $# -gt 0 && "$1" != "--" ]] && shift
stem=$(basename "$scenario" .yaml)
sweep_id=${1:-$stem-$(date -u +%Y%m%dT%H%M%SZ)}; [[ $# -gt 0 && "$1" != "--" ]] && shift
[[ $# -gt 0 && "$1" == "--" ]] && shift
extra="$*"

root=$(pwd)
# Check every case before queueing anything (exit status 2 and the case's message if one is bad).
"$ISSMPC" validate "$scenario" > /dev/null
name=$(grep -E '^name:' "$scenario" | head -1 | sed -E 's/^name:[[:space:]]*//; s/[[:space:]]*(#.*)?$//')
name=${name:-$stem}

export ISSMPC_SWEEP_ROOT="$root" ISSMPC_SWEEP_SCENARIO="$scenario" ISSMPC_SWEEP_ID="$sweep_id" \
       ISSMPC_SWEEP_SHARDS="$shards" ISSMPC_SWEEP_EXTRA="$extra" ISSMPC ISSMPC_SWEEP_DIR="results/$name/$sweep_id"
array_job=$(ISSMPC_SWEEP_ROLE=shard sbatch --parsable --export=ALL --array=1-"$shards" "${BASH_SOURCE[0]}")
merge_job=$(ISSMPC_SWEEP_ROLE=merge sbatch --parsable --export=ALL --dependency=afterany:"${array_job%%;*}" \
              --cpus-per-task=1 --time=00:30:00 --job-name=issmpc-merge "${BASH_SOURCE[0]}")
echo "submitted shards: job array ${array_job} (1-${shards}); merge: job ${merge_job}"
echo "results: $root/results/$name/$sweep_id/aggregate.md"
