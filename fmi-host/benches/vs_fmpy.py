"""Per-step cost of stepping an FMU in a loop: FMPy against rcdpr-fmi-host, in one run
(benches/vs_fmpy.sh prepares the FMUs and the host's step_loop example).

Each step does what a plant adapter does each tick: set the 8 commanded joints (one call),
doStep from k·h (not an accumulated t += h: rcdpr-fmu counts its time in plant steps and
refuses a start more than 1e-9·dt away from it), read the outputs (one call). Measured for each FMU, alternating between the tools
so that a busy machine slows them alike, REPEATS times; the median is reported:
- `fmpy`: FMPy's documented API (`setReal`/`setFloat64`, `doStep`, `getReal`/`getFloat64`
  with Python lists), what a user's loop with FMPy looks like;
- `fmpy-prealloc`: FMPy's checked low-level calls (`fmu.fmi2SetReal(...)` …) with the
  ctypes arrays allocated once: the fastest loop FMPy's API allows;
- `host`: rcdpr-fmi-host (examples/step_loop.rs), the same calls, every status checked.
The ratio is host / fmpy-prealloc (the stricter comparison) and host / fmpy.

Usage: vs_fmpy.py STEP_LOOP_BINARY REPEATS FMU_SPEC...
with FMU_SPEC = LABEL|FILE|START;START..|INPUTS|VALUES|OUTPUTS|FMPY_STEPS|HOST_STEPS
(INPUTS, VALUES, OUTPUTS comma-separated; START as NAME=VALUE, integer values for integer
variables).
"""

import contextlib
import ctypes
import io
import statistics
import subprocess
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2True, fmi2ValueReference
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3ValueReference

H = 1e-3


def open_fmu(path, starts):
    md = read_model_description(path)
    unzipdir = extract(path)
    by_name = {v.name: v for v in md.modelVariables}
    v2 = md.fmiVersion.startswith("2")
    cls = FMU2Slave if v2 else FMU3Slave
    fmu = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="bench")
    fmu.instantiate()
    if v2:
        fmu.setupExperiment(startTime=0.0)
    for name, value in starts:
        v = by_name[name]
        if v.type in ("Real", "Float64"):
            (fmu.setReal if v2 else fmu.setFloat64)([v.valueReference], [float(value)])
        elif v.type == "Integer":
            fmu.setInteger([v.valueReference], [int(value)])
        elif v.type == "UInt64":
            fmu.setUInt64([v.valueReference], [int(value)])
        else:
            raise SystemExit(f"{path}: start value of {name} ({v.type}) not handled by the bench")
    if v2:
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    return fmu, v2, by_name, unzipdir


def fmpy_loop(path, starts, inputs, values, outputs, steps, prealloc):
    fmu, v2, by_name, _ = open_fmu(path, starts)
    vin = [by_name[n].valueReference for n in inputs]
    vout = [by_name[n].valueReference for n in outputs]
    if not prealloc:
        set_, get = (fmu.setReal, fmu.getReal) if v2 else (fmu.setFloat64, fmu.getFloat64)
        step = fmu.doStep
        begin = time.perf_counter_ns()
        for k in range(steps):
            set_(vin, values)
            step(k * H, H)
            get(vout)
        elapsed = time.perf_counter_ns() - begin
    else:
        c = fmu.component
        ni, no = len(vin), len(vout)
        if v2:
            vr_in, val_in = (fmi2ValueReference * ni)(*vin), (fmi2Real * ni)(*values)
            vr_out, val_out = (fmi2ValueReference * no)(*vout), (fmi2Real * no)()
            set_, step, get = fmu.fmi2SetReal, fmu.fmi2DoStep, fmu.fmi2GetReal
            begin = time.perf_counter_ns()
            for k in range(steps):
                set_(c, vr_in, ni, val_in)
                step(c, k * H, H, fmi2True)
                get(c, vr_out, no, val_out)
            elapsed = time.perf_counter_ns() - begin
        else:
            vr_in, val_in = (fmi3ValueReference * ni)(*vin), (fmi3Float64 * ni)(*values)
            vr_out, val_out = (fmi3ValueReference * no)(*vout), (fmi3Float64 * no)()
            ev, term, early, last = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()
            refs = (ctypes.byref(ev), ctypes.byref(term), ctypes.byref(early), ctypes.byref(last))
            set_, step, get = fmu.fmi3SetFloat64, fmu.fmi3DoStep, fmu.fmi3GetFloat64
            no_prior = fmi3Boolean(True)
            begin = time.perf_counter_ns()
            for k in range(steps):
                set_(c, vr_in, ni, val_in, ni)
                step(c, k * H, H, no_prior, *refs)
                if term.value:
                    raise SystemExit(f"{path}: the FMU asked to terminate")
                get(c, vr_out, no, val_out, no)
            elapsed = time.perf_counter_ns() - begin
    with contextlib.redirect_stdout(io.StringIO()):  # FMPy prints the FMU's log lines
        fmu.terminate()
        fmu.freeInstance()
    return elapsed / steps


def host_loop(binary, path, starts, inputs, values, outputs, steps):
    args = [binary, path, "--inputs", ",".join(inputs), "--values", ",".join(map(repr, values)),
            "--outputs", ",".join(outputs), "--steps", str(steps), "--h", repr(H)]
    for name, value in starts:
        args += ["--start", f"{name}={value}"]
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"step_loop failed on {path}: {r.stderr}")
    return float(r.stdout.strip())


def main():
    binary, repeats = sys.argv[1], int(sys.argv[2])
    rows = []
    for spec in sys.argv[3:]:
        label, path, starts, inputs, values, outputs, fmpy_steps, host_steps = spec.split("|")
        starts = [s.split("=", 1) for s in starts.split(";") if s]
        inputs, outputs = inputs.split(","), outputs.split(",")
        values = [float(v) for v in values.split(",")]
        runs = {"fmpy": [], "fmpy-prealloc": [], "host": []}
        for _ in range(repeats):
            runs["fmpy"].append(fmpy_loop(path, starts, inputs, values, outputs, int(fmpy_steps), False))
            runs["fmpy-prealloc"].append(fmpy_loop(path, starts, inputs, values, outputs, int(fmpy_steps), True))
            runs["host"].append(host_loop(binary, path, starts, inputs, values, outputs, int(host_steps)))
        med = {k: statistics.median(v) for k, v in runs.items()}
        rows.append((label, len(inputs), len(outputs), med, runs))
    print(f"ns per step (set {'/'.join(str(r[1]) for r in rows)} inputs, doStep, get outputs), median of "
          f"{repeats}, h = {H} s:")
    print(f"{'FMU':<34}{'outputs':>8}{'fmpy':>11}{'fmpy-prealloc':>15}{'host':>9}"
          f"{'host/prealloc':>15}{'host/fmpy':>11}")
    worst = 0.0
    for label, _, no, med, runs in rows:
        ratio = med["host"] / med["fmpy-prealloc"]
        worst = max(worst, ratio)
        print(f"{label:<34}{no:>8}{med['fmpy']:>11.0f}{med['fmpy-prealloc']:>15.0f}{med['host']:>9.0f}"
              f"{ratio:>15.3f}{med['host'] / med['fmpy']:>11.3f}")
    for label, _, _, _, runs in rows:
        print(f"  {label}: " + "; ".join(f"{k} " + " ".join(f"{x:.0f}" for x in v) for k, v in runs.items()))
    print(f"largest host/fmpy-prealloc ratio: {worst:.3f} (target: at most 0.2)")


main()
