#!/usr/bin/env bash
# Speed of two rcdpr binaries on the paper run, side by side in one run of this script:
# `bash .ci/bench-compare.sh OLD_BIN NEW_BIN [N]` runs `simulate`, `launch` and
# `launch --affinity off` N times each (default 5) with each binary, alternating binaries
# and variants so that machine noise falls on both alike, and prints the medians of the
# run wall (`wall_time_s`) and of the whole command per binary and variant, and their ratio.
# Not a gate (a shared machine is noisy): a before/after comparison for a change.
set -euo pipefail
cd "$(dirname "$0")/.."
old="$1"; new="$2"; n="${3:-5}"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
variants=("simulate" "launch" "launch --affinity off")
for _ in $(seq "$n"); do
  for v in "${variants[@]}"; do
    for which in old new; do
      bin="${!which}"
      read -r cmd args <<<"$v"
      start=$(date +%s.%N)
      # shellcheck disable=SC2086
      "$bin" "$cmd" scenarios/paper.toml --out "$out/run" $args >/dev/null
      end=$(date +%s.%N)
      python3 -c "import json,sys; m=json.load(open(sys.argv[1])); print(m['wall_time_s'], $end - $start)" \
        "$out/run/metrics.json" >>"$out/${which}_$(echo "$v" | tr ' ' '_').txt"
    done
  done
done
for v in "${variants[@]}"; do
  python3 - "$out" "$(echo "$v" | tr ' ' '_')" "$v" <<'PY'
import statistics as st, sys
d, key, name = sys.argv[1:]
def med(which, col):
    return st.median(float(l.split()[col]) for l in open(f"{d}/{which}_{key}.txt"))
o, n = med("old", 0), med("new", 0)
oc, nc = med("old", 1), med("new", 1)
print(f"{name:24s} run wall median old {o:.3f} s, new {n:.3f} s (new/old {n/o:.3f}); whole command old {oc:.3f} s, new {nc:.3f} s (new/old {nc/oc:.3f})")
PY
done
