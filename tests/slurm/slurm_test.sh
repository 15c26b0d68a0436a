#!/usr/bin/env bash
# The cluster path against a real Slurm (docs/cluster.md): starts a single-node cluster on this machine
# (munged, slurmctld, slurmd under a temporary folder, no cgroups, no accounting), submits a small
# sweep with `issmpc submit --slurm`, and checks:
#   1. every case complete and the merged aggregate byte-identical (cmp) to the same sweep run locally
#      with --jobs 2;
#   2. a shard task made to fail (its case folder taken by a file, so `issmpc run` refuses) is reported
#      as failed — by what the task wrote (shards/*.failed, `issmpc runs`), not by exit codes — and the
#      merge does not run;
#   3. resubmitting with the same --run-id resumes: the complete cases are kept, the failed shard's
#      case runs, the merge completes, and the aggregate equals the local one.
# Every daemon it started is stopped on exit, also when interrupted. Skips (exit 77) where it cannot
# run: not root, or the Slurm/munge packages missing (scripts/setup installs them).
#
#   tests/slurm/slurm_test.sh BUILD_DIR
set -uo pipefail
build=$(cd "${1:?usage: slurm_test.sh BUILD_DIR}" && pwd)
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cli=$build/bin/issmpc
t_start=$(date +%s%N)
elapsed() { local ms=$(( ($(date +%s%N) - t_start) / 1000000 )); printf '%d.%03d s' $((ms / 1000)) $((ms % 1000)); }
# ISSMPC_REQUIRE_SLURM=1 (CI, which runs as root after scripts/setup): a skip is a failure.
skip() {
  if [[ -n ${ISSMPC_REQUIRE_SLURM:-} ]]; then echo "slurm_test: FAILED: cannot run: $*" >&2; exit 1; fi
  echo "slurm_test: SKIPPED: $*"; exit 77
}
fail() { echo "slurm_test: FAILED: $*" >&2; exit 1; }
[[ $(id -u) -eq 0 ]] || skip "needs root (it starts slurmctld, slurmd and munged)"
for c in munged mungekey slurmctld slurmd sbatch squeue scontrol sinfo; do
  command -v "$c" >/dev/null 2>&1 || skip "$c not found (packages slurmctld slurmd slurm-client munge; scripts/setup installs them)"
done
[[ -x $cli ]] || fail "$cli not built"

work=$(mktemp -d /tmp/issmpc-slurm.XXXXXX)
chmod 755 "$work"
pids=()
cleanup() {
  local p
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
  [[ -n ${KEEP_SLURM_TEST:-} ]] || rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# ---- munge -------------------------------------------------------------------------------------
mkdir -m 700 "$work/munge"
mkdir -m 755 "$work/munge-run"
mungekey --create --keyfile="$work/munge/munge.key" >/dev/null 2>&1 || fail "mungekey failed"
chmod 600 "$work/munge/munge.key"
sock=$work/munge-run/munge.socket
munged --foreground --socket="$sock" --key-file="$work/munge/munge.key" --pid-file="$work/munge-run/munged.pid" \
  --log-file="$work/munge/munged.log" --seed-file="$work/munge/munge.seed" --force >>"$work/munge/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do munge -n -S "$sock" 2>/dev/null | unmunge -S "$sock" >/dev/null 2>&1 && break; sleep 0.05; done
munge -n -S "$sock" | unmunge -S "$sock" >/dev/null 2>&1 || fail "munged did not start ($(tail -3 "$work/munge/munged.log"))"

# ---- slurm -------------------------------------------------------------------------------------
host=$(hostname -s)
cpus=4
port=$((20000 + RANDOM % 20000))
mkdir -p "$work/state" "$work/spool"
export SLURM_CONF=$work/slurm.conf
cat >"$SLURM_CONF" <<EOF
ClusterName=issmpctest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$sock
SlurmUser=root
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$work/jobcomp.txt
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmdParameters=config_overrides
DependencyParameters=kill_invalid_depend
MinJobAge=5
ReturnToService=2
MailProg=/bin/true
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D -i >"$work/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D >"$work/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 200); do scontrol ping 2>/dev/null | grep -q UP && break; sleep 0.05; done
for _ in $(seq 200); do [[ $(sinfo -h -N -o %T 2>/dev/null) == idle ]] && break; sleep 0.05; done
[[ $(sinfo -h -N -o %T 2>/dev/null) == idle ]] || fail "the node is not idle: $(sinfo -h -N -o '%T %E'; tail -5 "$work/slurmctld.log")"
echo "slurm_test: cluster up after $(elapsed) ($(sinfo --version))"

# ---- the sweep ---------------------------------------------------------------------------------
scenario=$work/sweep.yaml
cat >"$scenario" <<EOF
name: slurm_sweep
stages: [dataset]
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 200
  save: []
sweep:
  seed: [1, 2, 3, 4, 5, 6]
EOF
cd "$work" || fail "cd"
"$cli" run "$scenario" --results "$work/local" --run-id local --jobs 2 --quiet >/dev/null || fail "the local sweep failed"
local_dir=$work/local/slurm_sweep/local

# Waits for job ids in the background (so that a trap can run), polling squeue.
wait_jobs() {
  local ids=$1 n
  for n in $(seq 600); do
    [[ -z $(squeue -h -j "$ids" -o %i 2>/dev/null) ]] && return 0
    sleep 0.2
  done
  return 1
}
submit() {
  "$cli" submit "$scenario" --slurm --shards 3 --results "$work/results" --run-id s1 "$@" | tee "$work/submit.out"
  array=$(sed -n 's/.* as job array \([0-9]*\) .*/\1/p' "$work/submit.out")
  merge=$(sed -n 's/.* merge job \([0-9]*\) .*/\1/p' "$work/submit.out")
  [[ -n $array && -n $merge ]] || fail "could not read the job ids from: $(cat "$work/submit.out")"
}
dir=$work/results/slurm_sweep/s1

# 2. First submission with shard 2's case folder taken by a file: that task must fail.
mkdir -p "$dir/cases"
touch "$dir/cases/c001-seed_2"   # case 1 belongs to shard 2 (index mod 3 = 1)
submit
wait_jobs "$array,$merge" & wait $! || fail "the jobs did not finish within 120 s"
[[ -f $dir/shards/shard-2-of-3.failed ]] || fail "shard 2's task did not record its failure (shards: $(ls "$dir/shards"))"
[[ -f $dir/shards/shard-1-of-3.json && -f $dir/shards/shard-3-of-3.json ]] || fail "shards 1 and 3 did not finish"
[[ ! -f $dir/sweep.json ]] || fail "the merge ran although a task failed"
state=$("$cli" runs --results "$work/results" --json | python3 -c 'import json,sys; f=json.load(sys.stdin)[0]; print(f["state"], "|", f["detail"])')
echo "slurm_test: after the failed task: $state"
[[ $state == failed* && $state == *"shard 2/3 failed"* ]] || fail "issmpc runs does not report the failed shard: $state"
grep -q "JobId=${array}_2 .*JobState=FAILED" "$work/jobcomp.txt" 2>/dev/null ||
  grep -q "JobState=FAILED" "$work/jobcomp.txt" || fail "Slurm did not record a failed task: $(cat "$work/jobcomp.txt")"

# 3. Resume: the obstacle removed, the same run id again.
rm -f "$dir/cases/c001-seed_2"
kept_before=$(stat -c %Y "$dir/cases/c000-seed_1/summary.json")
submit
wait_jobs "$array,$merge" & wait $! || fail "the resumed jobs did not finish within 120 s"
[[ -f $dir/sweep.json ]] || fail "the resumed sweep has no sweep.json: $(cat "$dir/slurm/merge.log" 2>/dev/null)"
[[ $(stat -c %Y "$dir/cases/c000-seed_1/summary.json") == "$kept_before" ]] || fail "a complete case was run again"
state=$("$cli" runs --results "$work/results" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)[0]["state"])')
[[ $state == complete ]] || fail "the resumed sweep is $state"
n=$(find "$dir/cases" -name summary.json | wc -l)
[[ $n -eq 6 ]] || fail "$n of 6 cases complete"

# 1. The Slurm aggregate is the local one, byte for byte.
for f in aggregate.csv aggregate.md; do
  cmp "$dir/$f" "$local_dir/$f" || fail "$f differs between the Slurm sweep and the local --jobs 2 run"
done
echo "slurm_test: cmp $dir/aggregate.csv $local_dir/aggregate.csv: identical (and aggregate.md)"
echo "slurm_test: PASSED in $(elapsed)"
