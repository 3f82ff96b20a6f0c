#!/usr/bin/env bash
# Sweeps on a real Slurm (issue 28): a single-node Slurm started here — Debian's slurmctld,
# slurmd, slurm-client and munge, installed with apt-get when missing (CI runs as root); no
# systemd: munged as its user, slurmctld and slurmd in the foreground in the background, a
# generated slurm.conf under a temporary directory via SLURM_CONF (select/cons_tres,
# proctrack/linuxproc, task/none, no accounting). Then, on scenarios/short.toml, seeds 1..4
# (each with its §6.3 feedforward-only run):
#   1. examples/slurm/submit.sh 2 sweep … (an array of two shards and the merge as an
#      afterok job) gives the unsharded sweep's sweep.csv, the timing columns aside;
#   2. scancel of the array once its first run is done, then the same submit again: it
#      finishes with nothing redone (the merge: every run "done already") and the same csv.
# RCDPR_BIN=<binary> uses that binary instead of building the release one.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$(pwd)
start=$(date +%s)
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null || ! command -v sbatch >/dev/null; then
  apt-get update
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge
fi
bin=${RCDPR_BIN:-}
if [ -z "$bin" ]; then
  cargo build --release --locked --bin rcdpr
  bin=$repo/target/release/rcdpr
fi
export RCDPR=$bin

tmp=$(mktemp -d)
pids=()
stop() {
  # scancel what is left, then the daemons (slurmd last of the job's parents), munged.
  if [ -n "${SLURM_CONF:-}" ] && command -v scancel >/dev/null; then scancel --user=root 2>/dev/null || true; fi
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  rm -rf "$tmp"
}
trap stop EXIT

# munge: a key, its run directory, the daemon as the munge user.
install -d -o munge -g munge -m 0755 /run/munge
if [ ! -s /etc/munge/munge.key ]; then
  dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
  chown munge:munge /etc/munge/munge.key
  chmod 0400 /etc/munge/munge.key
fi
setpriv --reuid=munge --regid=munge --init-groups munged -F >"$tmp/munged.log" 2>&1 &
pids+=($!)

host=$(hostname -s)
mkdir -p "$tmp/state" "$tmp/spool"
node=$(slurmd -C | head -1 | sed "s/^NodeName=[^ ]*/NodeName=$host/")
cat >"$tmp/slurm.conf" <<CONF
ClusterName=ci
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
MailProg=/bin/true
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
$node
PartitionName=ci Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$tmp/slurm.conf
slurmctld -D -i >"$tmp/slurmctld.log" 2>&1 &
pids+=($!)
slurmd -D >"$tmp/slurmd.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
  [ "$(sinfo -h -o %T 2>/dev/null | head -1)" = idle ] && break
  sleep 0.2
done
if [ "$(sinfo -h -o %T 2>/dev/null | head -1)" != idle ]; then
  echo "slurm: the node did not come up idle" >&2
  tail -20 "$tmp/slurmctld.log" "$tmp/slurmd.log" >&2
  exit 1
fi
echo "slurm up: $(sinfo -h -o '%P %D %c %T') ($(sbatch --version))"

# job_state <id>: the job's state (an array's: its first task still pending or running, else
# the last one's).
job_state() { scontrol show job "$1" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | sort -u | tr '\n' ' '; }
# wait_done <id> <seconds>: until every job of <id> has left PENDING/RUNNING.
wait_done() {
  local id=$1 limit=$2 t=0
  while :; do
    local s
    s=$(job_state "$id")
    case "$s" in
      *PENDING* | *RUNNING* | *CONFIGURING* | *COMPLETING* | "") ;;
      *) echo "$s"; return 0 ;;
    esac
    t=$((t + 1))
    if [ "$t" -ge $((limit * 5)) ]; then
      echo "slurm: job $id still '$s' after $limit s" >&2
      return 1
    fi
    sleep 0.2
  done
}

args=(sweep scenarios/short.toml --seeds 1..4)
cd "$tmp"
ln -s "$repo/scenarios" scenarios
echo "== the unsharded sweep"
"$bin" "${args[@]}" --jobs 2 --out "$tmp/ref" >"$tmp/ref.log"

echo "== an array of two shards and the merge"
sub=$("$repo/examples/slurm/submit.sh" 2 "${args[@]}" --out "$tmp/arr")
echo "$sub"
merge=$(echo "$sub" | sed -n 's/.*merge \([0-9]*\).*/\1/p')
state=$(wait_done "$merge" 600)
echo "merge job $merge: $state"
[ "$state" = "COMPLETED " ] || { cat "$tmp"/rcdpr-*.out >&2; exit 1; }
python3 "$repo/.ci/oracles/compare_sweep_csv.py" "$tmp/ref/sweep.csv" "$tmp/arr/sweep.csv"
grep -q "0 to run" "$tmp/rcdpr-merge-$merge.out" || { echo "the merge ran runs:" >&2; cat "$tmp/rcdpr-merge-$merge.out" >&2; exit 1; }

echo "== scancel mid-array, then the same submit again"
sub=$("$repo/examples/slurm/submit.sh" 2 "${args[@]}" --out "$tmp/res")
array=$(echo "$sub" | sed -n 's/^array \([0-9]*\).*/\1/p')
merge=$(echo "$sub" | sed -n 's/.*merge \([0-9]*\).*/\1/p')
for _ in $(seq 3000); do
  n=$( (find "$tmp/res" -name metrics.json 2>/dev/null || true) | wc -l)
  [ "$n" -ge 1 ] && break
  sleep 0.1
done
scancel "$array" "$merge"
wait_done "$array" 60 >/dev/null
wait_done "$merge" 60 >/dev/null || true
done_before=$(find "$tmp/res" -name metrics.json | wc -l)
echo "cancelled with $done_before of 8 runs done"
[ "$done_before" -lt 8 ] || { echo "the array finished before it was cancelled: nothing to resume" >&2; exit 1; }
sub=$("$repo/examples/slurm/submit.sh" 2 "${args[@]}" --out "$tmp/res")
array=$(echo "$sub" | sed -n 's/^array \([0-9]*\).*/\1/p')
merge=$(echo "$sub" | sed -n 's/.*merge \([0-9]*\).*/\1/p')
state=$(wait_done "$merge" 600)
[ "$state" = "COMPLETED " ] || { cat "$tmp"/rcdpr-*.out >&2; exit 1; }
cat "$tmp"/rcdpr-shard-"$array"_*.out | grep "^sweep: .* runs" || true
python3 "$repo/.ci/oracles/compare_sweep_csv.py" "$tmp/ref/sweep.csv" "$tmp/res/sweep.csv"
grep -q "0 to run" "$tmp/rcdpr-merge-$merge.out" || { echo "the merge ran runs" >&2; exit 1; }
echo "slurm: sharded = unsharded, resumed after scancel (kept $done_before of 8 runs), in $(($(date +%s) - start)) s"
