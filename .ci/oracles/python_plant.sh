#!/usr/bin/env bash
# The plant in another language: examples/python_plant (numpy + the iceoryx2 PyPI package,
# written from bridge/README.md alone) as the plant of `rcdpr launch`, started by the
# launcher with --role-exec. Installs its requirements in a venv under target/.
#
# 1. Same physics: noise off, the Python-plant run and the native run of scenarios/short.toml
#    agree within 1e-9 (true state, joints, tensions, health at every row of timeseries.csv).
#    The same with the failure placed by path position (at_path_m): both fail it at one tick.
# 2. Closed loop, noise on: the run completes, the failure (cable A at 10 s) is detected
#    within 0.3 s and recovered from, cross-track RMS within a factor 2 of the native run's.
# 3. Faults: a bad scenario, a peer of another protocol version, no launcher, SIGTERM — each
#    ends with the contract's status and rcdpr's exit code (python_plant_faults.py).
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/venv-pyplant
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r examples/python_plant/requirements.txt
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

cargo build --release --locked --bin rcdpr
bin=target/release/rcdpr
export RCDPR_PYTHON="$PWD/$venv/bin/python"
scenario=scenarios/short.toml
plant=(--role-exec plant=examples/python_plant/run.sh)

launch() { # <out dir> <args…>: a launch whose failure names the run
  local out=$1
  shift
  if ! "$bin" launch "$scenario" --out "$out" "$@" >"$out.log" 2>&1; then
    cat "$out.log" >&2
    echo "python plant oracle: FAILED: rcdpr launch $scenario --out $out $* did not complete" >&2
    exit 1
  fi
}

launch "$tmp/py-quiet" --set model.noise_scale=0 "${plant[@]}"
launch "$tmp/native-quiet" --set model.noise_scale=0
"$venv/bin/python" .ci/oracles/python_plant_check.py same-physics "$tmp/py-quiet" "$tmp/native-quiet" 1e-9

# The failure placed by path position instead (at_path_m): the Python plant fails the
# cable at the same tick as the native one, from its own true pose and the resolved path.
placed=(--set model.noise_scale=0 --set 'failure[0].at_path_m=0.05')
launch "$tmp/py-placed" "${placed[@]}" "${plant[@]}"
launch "$tmp/native-placed" "${placed[@]}"
"$venv/bin/python" .ci/oracles/python_plant_check.py placed "$tmp/py-placed" "$tmp/native-placed" 1e-9

launch "$tmp/py" "${plant[@]}"
launch "$tmp/native"
"$venv/bin/python" .ci/oracles/python_plant_check.py closed-loop "$tmp/py" "$tmp/native" 0.3
"$venv/bin/python" .ci/oracles/python_plant_faults.py "$tmp/py/scenario.toml" "$tmp/py/initial.json"
echo "python plant oracle: ok"
