#!/usr/bin/env bash
# The host's per-step overhead against FMPy's, measured in one run (issue 18's "Done when":
# at most one fifth of FMPy's per-step time). On the same FMUs:
#   - the test FMU tests/fmus/springs.c (FMI 2.0 and 3.0) with substeps = 0: its doStep only
#     advances the time, so a step's time is the host's overhead (plus three trivial C calls);
#   - our exported plant (rcdpr-fmu, FMI 2.0 and 3.0): a real plant step (RK4, noise) whose
#     own cost is the same under both tools.
# Each step sets the 8 commanded joints, calls doStep and reads the outputs (14 of springs,
# the 41 of our plant that the plant adapter reads). vs_fmpy.py runs FMPy and the host's
# step_loop example alternately and prints the medians. A measurement, not a test: it
# asserts nothing. Usage: fmi-host/benches/vs_fmpy.sh [REPEATS (default 5)]
set -euo pipefail
cd "$(dirname "$0")/../.."
repeats=${1:-5}
venv=target/venv-fmu   # shared with .ci/oracles/fmu_fmpy.sh
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "fmpy>=0.3.20"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cargo build --release --locked -p rcdpr-fmi-host --example step_loop
cargo build --release --locked -p rcdpr-fmu --lib --bins
target/release/examples/step_loop --build-springs "$tmp" >/dev/null
for v in 2 3; do
  target/release/rcdpr-fmu-export --fmi "$v" --out "$tmp/rcdpr_plant_fmi$v.fmu" >/dev/null
done

join() { local IFS=,; echo "$*"; }
q=(q_ls_A q_ls_B q_ls_C q_ls_D q_lc_A q_lc_B q_lc_C q_lc_D)
springs_out=(pose_x pose_y pose_phi vel_x vel_y vel_phi tension_A tension_B tension_C tension_D
  stiffness_A stiffness_B stiffness_C stiffness_D)
plant_out=(pose_x pose_y pose_phi vel_x vel_y vel_phi ls_A ls_B ls_C ls_D lc_A lc_B lc_C lc_D
  slider_vel_A slider_vel_B slider_vel_C slider_vel_D tension_A tension_B tension_C tension_D
  stiffness_A stiffness_B stiffness_C stiffness_D health_A health_B health_C health_D
  meas_pose_x meas_pose_y meas_pose_phi meas_ls_A meas_ls_B meas_ls_C meas_ls_D
  meas_lc_A meas_lc_B meas_lc_C meas_lc_D)
springs_q=-0.9,1.1,1.1,-0.9,-0.8,-0.8,1.2,1.2
# The paper scenario's initial joints (rcdpr validate --initial scenarios/paper.toml): at rest.
plant_q=0.025531250000000005,0.24312500000000006,0.38559374999999996,0.28171875,0.3050463638175741,0.457268263041601,0.30503167088054245,0.14228489369166683
specs=()
for v in 2 3; do
  specs+=("springs FMI $v (substeps=0)|$tmp/springs$v.fmu|substeps=0|$(join "${q[@]}")|$springs_q|$(join "${springs_out[@]}")|40000|400000")
done
for v in 2 3; do
  specs+=("rcdpr plant FMI $v|$tmp/rcdpr_plant_fmi$v.fmu||$(join "${q[@]}")|$plant_q|$(join "${plant_out[@]}")|20000|200000")
done
"$venv/bin/python" fmi-host/benches/vs_fmpy.py target/release/examples/step_loop "$repeats" "${specs[@]}"
