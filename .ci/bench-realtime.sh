#!/usr/bin/env bash
# Real-time quality of the paper run: `rcdpr launch` at speed 1 in realtime for 60 s (all
# processes and the recorder; the second failure moved to 55 s so it lies inside the run),
# with the `[realtime]` options off and on in variants, taking turns, ROUNDS rounds
# (default 2). Not part of the gate (a shared machine is noisy): compare within one run.
# Prints one row per run — the load average before it, the period jitter p50/p99/max,
# lateness max and deadline misses of each stage role from metrics.json `timing`, and what
# each role actually ran with — then the medians per variant.
#
#   .ci/bench-realtime.sh [ROUNDS] [DURATION_S]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-2}"
duration="${2:-60}"
cargo build --release --locked -q -p rcdpr
bin=target/release/rcdpr
out="$(mktemp -d -p "${TMPDIR:-/tmp}" rcdpr-rt.XXXXXX)"
trap 'rm -rf "$out"' EXIT
on="--set realtime.scheduler=fifo --set realtime.busy_wait_us=50 --set realtime.affinity=1"
# "on": what helps here (busy-wait, SCHED_FIFO, the stages pinned); beside it, with locked
# memory added, and without the busy-wait.
declare -A variants=(
  [off]=""
  [on]="$on"
  [on+mlock]="$on --set realtime.lock_memory=true"
  [on-no-busy-wait]="--set realtime.scheduler=fifo --set realtime.affinity=1"
)
order=(off on on+mlock on-no-busy-wait)
for r in $(seq "$rounds"); do
  for v in "${order[@]}"; do
    load=$(cut -d' ' -f1 /proc/loadavg)
    dir="$out/$v-$r"
    # shellcheck disable=SC2086
    if ! "$bin" launch scenarios/paper.toml --out "$dir" --clock realtime \
      --set run.duration_s="$duration" --set 'failure[1].at_s=55' ${variants[$v]} >"$dir.log" 2>&1; then
      # A failed run (e.g. a role silent past the 50 ms realtime limit on a loaded machine)
      # is a row of its own; the others go on.
      echo "$v	$r	$load	FAILED: $(grep '^error' "$dir.log" | tail -1)" | tee -a "$out/failed.txt"
      continue
    fi
    rm -f "$dir/run.mcap"
    python3 - "$dir/metrics.json" "$v" "$r" "$load" >>"$out/rows.txt" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
t = m["timing"]
cells = [sys.argv[2], sys.argv[3], sys.argv[4]]
for role in ("plant", "estimator", "controller"):
    x = t[role]
    rt = x.get("realtime", {})
    cells += [f'{x["jitter_p50_s"]*1e6:.1f}', f'{x["jitter_p99_s"]*1e6:.1f}', f'{x["jitter_max_s"]*1e6:.0f}',
              str(x["deadline_misses"]), f'{rt.get("scheduler")}:{rt.get("priority")}@{rt.get("cpus")}'
              + (" mlock" if rt.get("memory_locked") else "") + f' bw{rt.get("busy_wait_us")}']
cells.append(f'plant worst at t={t["plant"].get("lateness_max_at_s", float("nan")):.3f}s')
print("\t".join(cells))
PY
    tail -1 "$out/rows.txt"
  done
done
echo
echo "per variant, median over rounds (µs; misses summed):"
touch "$out/rows.txt"
python3 - "$out/rows.txt" <<'PY'
import statistics as st, sys
rows = [l.rstrip("\n").split("\t") for l in open(sys.argv[1])]
if not rows:
    sys.exit("no run completed")
print(f'{"variant":<16} {"load":>5} | {"plant p50/p99/max, misses":>28} | {"estimator":>26} | {"controller":>26}')
for v in dict.fromkeys(r[0] for r in rows):
    rs = [r for r in rows if r[0] == v]
    med = lambda i: st.median(float(r[i]) for r in rs)
    out = [f"{v:<16} {med(2):5.2f}"]
    for k in range(3):
        b = 3 + 5 * k
        out.append(f"{med(b):6.1f} {med(b+1):7.1f} {med(b+2):7.0f} {sum(int(r[b+3]) for r in rs):5d}")
    print(" | ".join(out))
PY
