"""Checks the host's run of the pythonfmu FMU (CSV on stdin) against the same Python class
run directly, step for step: every printed value must be identical (same code, same float
operations). Usage: check.py STEPS H START... -- INPUT... (NAME=VALUE each)."""

import csv
import sys

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from springs_fmu import Springs  # noqa: E402


def main():
    args = sys.argv[1:]
    steps, h = int(args[0]), float(args[1])
    sep = args.index("--")
    starts = [a.split("=") for a in args[2:sep]]
    inputs = [a.split("=") for a in args[sep + 1:]]
    s = Springs(instance_name="check")
    by_name = {v.name: v for v in s.vars.values()}
    for n, v in starts + inputs:
        by_name[n].setter(float(v))
    s.exit_initialization_mode()
    rows = list(csv.reader(sys.stdin))
    header, rows = rows[0], rows[1:]
    assert len(rows) == steps + 1, f"{len(rows)} rows, expected {steps + 1}"
    cols = header[1:]
    worst = 0.0
    for k, row in enumerate(rows):
        if k > 0:
            s.do_step((k - 1) * h, h)
        assert float(row[0]) == k * h or abs(float(row[0]) - k * h) < 1e-12, row[0]
        for name, cell in zip(cols, row[1:]):
            want = by_name[name].getter()
            got = float(cell)
            worst = max(worst, abs(got - want))
            assert got == want, f"step {k}: {name} = {got} from the host, {want} in Python"
    print(f"pythonfmu FMU through rcdpr-fmi-host: {steps} steps, {len(cols)} outputs, identical (max diff {worst})")


main()
