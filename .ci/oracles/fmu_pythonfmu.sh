#!/usr/bin/env bash
# The FMU host on an FMU another tool built: pythonfmu (FMI 2.0 Co-Simulation from a Python
# class, fmi-host/tests/pythonfmu/springs_fmu.py) in a venv; the crate's `run_fmu` example
# hosts it (start values, inputs, 500 steps) and check.py compares every printed output
# with the same class run directly in Python: identical values required. pythonfmu's binary
# embeds Python without linking libpython, so a non-Python host preloads it (LD_PRELOAD).
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/venv-pythonfmu
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "pythonfmu==0.7.*"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

"$venv/bin/pythonfmu" build -f fmi-host/tests/pythonfmu/springs_fmu.py -d "$tmp" >/dev/null
libpython=$("$venv/bin/python" -c 'import sysconfig, os; print(os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")))')
cargo build --release --locked -p rcdpr-fmi-host --example run_fmu
starts=(m=1.5 c=2.0 x0=0.4 y0=-0.3)
inputs=(q[1]=-1 q[2]=1 q[3]=1 q[4]=-1 q[5]=-1 q[6]=-1 q[7]=1 q[8]=1 health[2]=0.5)
args=()
for s in "${starts[@]}"; do args+=(--start "$s"); done
for i in "${inputs[@]}"; do args+=(--input "$i"); done
LD_PRELOAD="$libpython" \
  target/release/examples/run_fmu "$tmp/Springs.fmu" --steps 500 --h 0.002 "${args[@]}" --print x,y,vx,vy \
  >"$tmp/host.csv"
"$venv/bin/python" fmi-host/tests/pythonfmu/check.py 500 0.002 "${starts[@]}" -- "${inputs[@]}" <"$tmp/host.csv"
