#!/usr/bin/env bash
# The §6.3 comparison after cable C with the feedforward-only run failing where the LQR run
# failed (issue 19's evidence; not a gate). `bash .ci/bench-ff-same-place.sh [SEEDS] [OUT]`
# (default seeds 1..10, OUT a temporary directory) runs, per seed:
#   1. the paper scenario (LQR design), cable C failing at 80 s as scheduled;
#   2. the feedforward-only run (requirements.ff_only_set) with C failing at 80 s;
#   3. the feedforward-only run without the second failure, to find when it reaches the
#      LQR run's path position (path_s) at 80 s;
#   4. the feedforward-only run with C failing then;
# and prints C's recovery time and rejoin offset of 1, 2 and 4 and the post-failure maximum
# of 1 and 4. Recording off (record.channels=[]); up to three runs at a time.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds="${1:-1..10}"
out="${2:-$(mktemp -d)}"
mkdir -p "$out"
cargo build --release --locked -q --bin rcdpr
bin=$PWD/target/release/rcdpr
scenario=$PWD/scenarios/paper.toml
ff=(--set controller.lqr=false --set rates.lqr_hz=50 --set rates.ff_hz=50)
list=$(python3 -c "import sys; a, b = sys.argv[1].split('..'); print(' '.join(map(str, range(int(a), int(b) + 1))))" "$seeds")

sim() { # <dir> <seed> <args…>
  local dir=$1 seed=$2
  shift 2
  "$bin" simulate "$scenario" --out "$dir" --set "run.seed=$seed" --set 'record.channels=[]' "$@" >"$dir.log" 2>&1 ||
    { cat "$dir.log" >&2; exit 1; }
}
for s in $list; do
  sim "$out/lqr$s" "$s" &
  a=$!
  sim "$out/ff$s" "$s" "${ff[@]}" &
  b=$!
  sim "$out/ffnofail$s" "$s" "${ff[@]}" --set 'failure[1].at_s=149'
  wait "$a"
  wait "$b"
  at=$(python3 - "$out/lqr$s/timeseries.csv" "$out/ffnofail$s/timeseries.csv" <<'PY'
import csv, sys
def rows(p):
    with open(p) as f:
        return [(float(r["t_s"]), float(r["path_s_m"])) for r in csv.DictReader(f)]
lqr, ff = rows(sys.argv[1]), rows(sys.argv[2])
target = min(lqr, key=lambda r: abs(r[0] - 80.0))[1]
print("%.2f" % next(t for t, s in ff if t >= 80.0 and s >= target))
PY
)
  sim "$out/ffsame$s" "$s" "${ff[@]}" --set "failure[1].at_s=$at"
  python3 - "$out" "$s" "$at" <<'PY'
import json, sys
out, s, at = sys.argv[1:]
def c(name):
    m = json.load(open(f"{out}/{name}{s}/metrics.json"))["failures"][1]
    rec = m["recovery_time_s"]
    rej = m["rejoin_offset_m"]
    return (float("nan") if rec is None else rec, float("nan") if rej is None else rej * 1e3,
            m["post_failure_max_cross_track_m"] * 1e3)
l, f, g = c("lqr"), c("ff"), c("ffsame")
print(f"seed {s}: C recovery s / rejoin mm — LQR {l[0]:.2f} / {l[1]:.1f}; FF-only at 80 s {f[0]:.2f} / {f[1]:.1f}; "
      f"FF-only at {at} s (same place) {g[0]:.2f} / {g[1]:.1f}; post-failure max LQR {l[2]:.0f} mm, FF same place {g[2]:.0f} mm")
PY
done
