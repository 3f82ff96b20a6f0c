#!/usr/bin/env bash
# Speed of the paper run: `rcdpr simulate` (one thread) and `rcdpr launch` in lockstep with
# the default CPU placement and with `--affinity off`, alternating, N runs each (default 5).
# Not part of the gate (timings on a shared machine are noisy): compare medians within one
# run of this script. Prints, per variant, the median / min / max of `wall_time_s` (start to
# end of the run, as in metrics.json) and of the whole command, and the real-time factor.
set -euo pipefail
cd "$(dirname "$0")/.."
n="${1:-5}"
cargo build --release --locked -q
bin=target/release/rcdpr
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
variants=("simulate" "launch" "launch --affinity off")
for _ in $(seq "$n"); do
  for v in "${variants[@]}"; do
    read -r cmd args <<<"$v"
    start=$(date +%s.%N)
    # shellcheck disable=SC2086
    "$bin" "$cmd" scenarios/paper.toml --out "$out/run" $args >/dev/null
    end=$(date +%s.%N)
    python3 -c "import json,sys; m=json.load(open(sys.argv[1])); print(m['sim_time_s'], m['wall_time_s'], $end - $start)" \
      "$out/run/metrics.json" >>"$out/$(echo "$v" | tr ' ' '_').txt"
  done
done
for v in "${variants[@]}"; do
  python3 - "$out/$(echo "$v" | tr ' ' '_').txt" "$v" <<'PY'
import statistics as st, sys
rows = [tuple(map(float, l.split())) for l in open(sys.argv[1])]
sim = rows[0][0]
run = [r[1] for r in rows]
cmd = [r[2] for r in rows]
print(f"{sys.argv[2]:<24} run wall median {st.median(run):.3f} s (min {min(run):.3f}, max {max(run):.3f}) "
      f"= {sim / st.median(run):.0f}x real time (best {sim / min(run):.0f}x); "
      f"whole command median {st.median(cmd):.3f} s = {sim / st.median(cmd):.0f}x")
PY
done
