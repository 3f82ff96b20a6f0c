#!/usr/bin/env python3
"""Checks of the Python plant oracle (.ci/oracles/python_plant.sh); numpy only.

  python_plant_check.py same-physics PY_DIR NATIVE_DIR TOL
      Two noise-free launches of one scenario, one with the Python plant, one native: the
      true state, joints and tensions of `timeseries.csv` agree within TOL (absolute, SI
      units) at every row. Noise off, the closed loop is deterministic, so this compares
      the two plants' physics (the RNGs differ, so with noise on no row would).

  python_plant_check.py placed PY_DIR NATIVE_DIR TOL
      As same-physics, for a run whose failures are placed by path position
      (`at_path_m`): besides, each failure happened at the same tick in both runs
      (`metrics.json` `at_s`, the time the run reached the position) and at the same
      progress along the path (within TOL).

  python_plant_check.py closed-loop PY_DIR NATIVE_DIR MAX_DELAY_S
      The Python-plant run completed (sim time = the scenario's duration), detected every
      failure within MAX_DELAY_S, recovered from it, and its cross-track RMS is within a
      factor 2 of the native run's (same scenario and seed, another noise stream).
      Prints the figures.

Exit 1 with a message naming what failed."""
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

COLUMNS = ["x_m", "y_m", "phi_rad", "vx_mps", "vy_mps"]
COLUMNS += [f"{j}_{c}_m" for j in ("ls", "lc") for c in "ABCD"]
COLUMNS += [f"tension_{c}_N" for c in "ABCD"] + [f"health_{c}" for c in "ABCD"]


def fail(msg: str) -> None:
    print(f"python plant oracle: FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def series(d: Path):
    path = d / "timeseries.csv"
    try:
        header = path.read_text().split("\n", 1)[0].split(",")
        data = np.genfromtxt(path, delimiter=",", skip_header=1)
    except OSError as e:
        fail(f"cannot read {path}: {e}")
    return header, np.atleast_2d(data)


def fmt(v, scale: float, unit: str) -> str:
    return "never" if v is None else f"{v * scale:.3f} {unit}"


def metrics(d: Path) -> dict:
    try:
        return json.loads((d / "metrics.json").read_text())
    except (OSError, json.JSONDecodeError) as e:
        fail(f"cannot read {d / 'metrics.json'}: {e}")


def same_physics(py: Path, native: Path, tol: float) -> None:
    hp, p = series(py)
    hn, n = series(native)
    if p.shape != n.shape or hp != hn:
        fail(f"{py} and {native}: timeseries.csv differ in shape ({p.shape} vs {n.shape}) or columns")
    if not np.array_equal(p[:, hp.index("t_s")], n[:, hn.index("t_s")]):
        fail("the two runs' timeseries.csv have different times")
    worst = (0.0, "", 0.0)
    for col in COLUMNS:
        if col not in hp:
            fail(f"timeseries.csv has no column {col}")
        i = hp.index(col)
        d = np.abs(p[:, i] - n[:, i])
        if not np.isfinite(d).all():
            fail(f"{col}: non-finite values")
        j = int(np.argmax(d))
        if d[j] > worst[0]:
            worst = (float(d[j]), col, float(p[j, 0]))
        if d[j] > tol:
            fail(
                f"noise off, the Python plant and the native plant differ in {col} by {d[j]:.3e} "
                f"at t = {p[j, 0]} s (python {float(p[j, i])!r}, native {float(n[j, i])!r}; tolerance {tol})"
            )
    print(
        f"same physics: {p.shape[0]} rows, {len(COLUMNS)} columns, largest difference {worst[0]:.3e} "
        f"({worst[1]} at t = {worst[2]} s), tolerance {tol}"
    )


def placed(py: Path, native: Path, tol: float) -> None:
    same_physics(py, native, tol)
    fp, fn = metrics(py)["failures"], metrics(native)["failures"]
    if len(fp) != len(fn) or not fn:
        fail(f"{py} has {len(fp)} failures, {native} {len(fn)}")
    for a, b in zip(fp, fn):
        if a["at_s"] is None or a["at_s"] != b["at_s"] or abs(a["at_path_m"] - b["at_path_m"]) > tol:
            fail(
                f"cable {b['cable']} placed by path position: the Python plant's run failed it at "
                f"{a['at_s']} s ({a['at_path_m']} m), the native run at {b['at_s']} s ({b['at_path_m']} m)"
            )
        print(f"placed failure: cable {b['cable']} at {b['at_s']} s, {b['at_path_m']:.6f} m along the path, in both")


def closed_loop(py: Path, native: Path, max_delay: float) -> None:
    scenario = tomllib.loads((py / "scenario.toml").read_text())
    duration = float(scenario["run"]["duration_s"])
    mp, mn = metrics(py), metrics(native)
    if abs(mp["sim_time_s"] - duration) > 1e-9:
        fail(f"the Python-plant run stopped at {mp['sim_time_s']} s of {duration} s")
    want = len(scenario.get("failure", []))
    if want == 0:
        fail("the scenario has no [[failure]]: nothing to detect")
    if len(mp["failures"]) != want:
        fail(f"metrics.json judges {len(mp['failures'])} failures, the scenario has {want}")
    for f, g in zip(mp["failures"], mn["failures"]):
        name = f"cable {f['cable']} at {f['at_s']} s"
        delay, rec = f["detection_delay_s"], f["recovery_time_s"]
        print(
            f"{name}: detection delay {fmt(delay, 1, 's')} (native {fmt(g['detection_delay_s'], 1, 's')}), "
            f"recovery {fmt(rec, 1, 's')} (native {fmt(g['recovery_time_s'], 1, 's')}), "
            f"rejoin offset {fmt(f['rejoin_offset_m'], 1e3, 'mm')} (native {fmt(g['rejoin_offset_m'], 1e3, 'mm')}), "
            f"max cross-track in 5 s {fmt(f['post_failure_max_cross_track_m'], 1e3, 'mm')} "
            f"(native {fmt(g['post_failure_max_cross_track_m'], 1e3, 'mm')})"
        )
        if delay is None:
            fail(f"{name}: never detected with the Python plant")
        if delay > max_delay:
            fail(f"{name}: detected after {delay:.3f} s, more than {max_delay} s")
        if rec is None:
            fail(f"{name}: the robot never recovered with the Python plant")
    ct, ctn = mp["cross_track_rms_m"], mn["cross_track_rms_m"]
    print(
        f"cross-track rms {ct * 1e3:.3f} mm (native {ctn * 1e3:.3f} mm), max {mp['cross_track_max_m'] * 1e3:.3f} mm "
        f"(native {mn['cross_track_max_m'] * 1e3:.3f} mm); estimation rms {mp['estimation_rms_m'] * 1e3:.3f} mm "
        f"(native {mn['estimation_rms_m'] * 1e3:.3f} mm); wrong mode {mp['wrong_mode_fraction'] * 100:.2f} % "
        f"(native {mn['wrong_mode_fraction'] * 100:.2f} %)"
    )
    print(
        f"wall time {mp['wall_time_s']:.2f} s, {mp['realtime_factor']:.2f}x real time "
        f"(native {mn['wall_time_s']:.2f} s, {mn['realtime_factor']:.1f}x)"
    )
    if not (0.5 * ctn <= ct <= 2.0 * ctn):
        fail(f"cross-track rms {ct:.3e} m is not within a factor 2 of the native plant's {ctn:.3e} m")


def main() -> None:
    modes = {"same-physics": same_physics, "placed": placed, "closed-loop": closed_loop}
    if len(sys.argv) != 5 or sys.argv[1] not in modes:
        fail(f"usage: {sys.argv[0]} {'|'.join(modes)} PY_DIR NATIVE_DIR NUMBER")
    mode, py, native, x = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3]), float(sys.argv[4])
    modes[mode](py, native, x)


if __name__ == "__main__":
    main()
