#!/usr/bin/env bash
# Third-party FMUs as the plant (issue 18): the same Python model of the end-effector on
# four elastic cables (fmi-host/tests/thirdparty/cable_plant.py, joints realized instantly:
# simpler than rcdpr's plant) built by two other tools into target/fmus/:
#   CablePlant2.fmu  pythonfmu  (FMI 2.0 Co-Simulation; `substeps` an Integer)
#   CablePlant3.fmu  pythonfmu3 (FMI 3.0 Co-Simulation; `substeps` a UInt64)
# Then:
#   1. rcdpr-fmi-host (its run_fmu example) loads and steps each with typed start values
#      and held inputs; check.py runs the model directly in Python: identical outputs.
#   1b. the same typed start values on our own exported plant (rcdpr-fmu): its `seed`.
#   2. replay.py: the native plant's commanded joints and health of a noise-free short run,
#      replayed open loop through the model, give nearly the native pose (a plausible
#      plant for our controller; bounds 20 mm, 0.1 rad).
#   3. `rcdpr launch` of fmi-host/tests/thirdparty/thirdparty-fmi{2,3}.toml ([plant] kind = "fmu"), judged
#      by launch_check.py (completed, failure detected within 0.3 s, the pose is the FMU's)
#      and the two runs byte-identical (after `rcdpr validate` opened each FMU).
# Both FMUs embed Python without linking libpython: every host process runs with
# LD_PRELOAD=<libpython3.x.so> (the launcher's children inherit it).
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/venv-thirdparty
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "pythonfmu==0.7.*" "pythonfmu3==0.3.*"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
src=fmi-host/tests/thirdparty
fmus=target/fmus
mkdir -p "$fmus"
rm -f "$fmus/CablePlant2.fmu" "$fmus/CablePlant3.fmu"
# Built from the source directory so cable_plant.py is packed as a project file.
(cd "$src" && "../../../$venv/bin/pythonfmu" build -f plant_fmi2.py cable_plant.py -d "../../../$fmus" >/dev/null)
(cd "$src" && "../../../$venv/bin/pythonfmu3" build -f plant_fmi3.py cable_plant.py -d "../../../$fmus" >/dev/null)
libpython=$("$venv/bin/python" -c 'import sysconfig, os; print(os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")))')

echo "== 1. the host on both FMUs against the model run in Python"
cargo build --release --locked -p rcdpr-fmi-host --example run_fmu
starts=(substeps=3 m=0.6 d_phi=0.02)
inputs=(health_A=0.5 ls_cmd_B=0.3 lc_cmd_D=0.16)
args=()
for s in "${starts[@]}"; do args+=(--start "$s"); done
for i in "${inputs[@]}"; do args+=(--input "$i"); done
cols=x,y,phi,vx,vy,omega,ls_A,ls_B,ls_C,ls_D,lc_A,lc_B,lc_C,lc_D,T_A,T_B,T_C,T_D,k_A,k_B,k_C,k_D
for fmu in CablePlant2 CablePlant3; do
  LD_PRELOAD="$libpython" target/release/examples/run_fmu "$fmus/$fmu.fmu" --steps 500 --h 0.002 "${args[@]}" \
    --print "$cols" >"$tmp/$fmu.csv"
  "$venv/bin/python" "$src/check.py" "$fmu" 500 0.002 "${starts[@]}" -- "${inputs[@]}" <"$tmp/$fmu.csv"
done

echo "== 1b. typed start values on our own exported plant: seed (FMI 2 Integer, FMI 3 UInt64)"
cargo build --release --locked -p rcdpr-fmu --lib --bins
for v in 2 3; do
  target/release/rcdpr-fmu-export --fmi "$v" --out "$tmp/plant$v.fmu" >/dev/null
  for seed in 7 8; do
    target/release/examples/run_fmu "$tmp/plant$v.fmu" --steps 3 --start "seed=$seed" --print meas_pose_x,meas_pose_y \
      2>/dev/null | tail -1 | cut -d, -f2- >"$tmp/seed$v-$seed"
  done
done
cmp -s "$tmp/seed2-7" "$tmp/seed2-8" && { echo "FAIL: seed 7 and 8 give the same measurement"; exit 1; }
cmp "$tmp/seed2-7" "$tmp/seed3-7" || { echo "FAIL: seed 7 differs between FMI 2 and FMI 3"; exit 1; }
if target/release/examples/run_fmu "$tmp/plant3.fmu" --steps 1 --start seed=-1 >/dev/null 2>"$tmp/neg.log" \
  || ! grep -q "is UInt64: the start value -1 is out of its range" "$tmp/neg.log"; then
  cat "$tmp/neg.log"; echo "FAIL: seed = -1 not refused by the host for FMI 3"; exit 1
fi
echo "seed reaches both FMUs: 7 and 8 measure differently, FMI 2 = FMI 3 for 7 ($(cat "$tmp/seed2-7")); -1 refused"

echo "== 2. a plausible plant: the native run's commands replayed through the model"
cargo build --release --locked --bin rcdpr
target/release/rcdpr simulate scenarios/short.toml --set model.noise_scale=0 --out "$tmp/native0" >/dev/null
"$venv/bin/python" "$src/replay.py" "$tmp/native0/timeseries.csv" 0.02 0.1

echo "== 3. rcdpr launch with each FMU as the plant"
for v in 2 3; do
  LD_PRELOAD="$libpython" target/release/rcdpr validate "fmi-host/tests/thirdparty/thirdparty-fmi$v.toml" >"$tmp/validate$v.log" 2>&1 \
    || { cat "$tmp/validate$v.log"; echo "FAIL: rcdpr validate fmi-host/tests/thirdparty/thirdparty-fmi$v.toml"; exit 1; }
done
target/release/rcdpr simulate scenarios/short.toml --out "$tmp/native" >/dev/null
for v in 2 3; do
  LD_PRELOAD="$libpython" target/release/rcdpr launch "fmi-host/tests/thirdparty/thirdparty-fmi$v.toml" --out "$tmp/launch$v" \
    >"$tmp/launch$v.log" 2>&1 || { cat "$tmp/launch$v.log"; echo "FAIL: rcdpr launch of thirdparty-fmi$v.toml"; exit 1; }
  "$venv/bin/python" "$src/launch_check.py" "FMI $v ($([ $v = 2 ] && echo pythonfmu || echo pythonfmu3))" \
    "$tmp/launch$v" "$tmp/native" 20 0.3
done
# The same model through two tools and two FMI versions, lockstep, same seed: one run.
cmp "$tmp/launch2/timeseries.csv" "$tmp/launch3/timeseries.csv" \
  || { echo "FAIL: the FMI 2 and FMI 3 runs of the same model differ"; exit 1; }
echo "the FMI 2 and FMI 3 runs are byte-identical (timeseries.csv)"
echo "fmu_thirdparty: both third-party FMUs pass"
