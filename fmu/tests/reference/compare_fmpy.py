"""Compare an `fmpy simulate` result CSV with the native plant's reference CSV.

usage: compare_fmpy.py <native_reference.csv> <fmpy.csv> <tolerance_m>

Both files have a header row `time,<outputs...>`; FMPy quotes its header names. Every row
of the reference must be in the FMPy result at the same time (within 1e-9 s), and every
column must agree within the tolerance (applied to every column: metres, radians, their
rates and newtons). Prints the largest deviation of each column and in total.
"""
import csv
import sys


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = [h.strip('"') for h in rows[0]]
    return header, [[float(x) for x in r] for r in rows[1:] if r]


def main():
    ref_path, sim_path, tol = sys.argv[1], sys.argv[2], float(sys.argv[3])
    ref_h, ref = read(ref_path)
    sim_h, sim = read(sim_path)
    idx = [sim_h.index(c) for c in ref_h]
    if len(sim) != len(ref):
        sys.exit(f"row count differs: reference {len(ref)}, fmpy {len(sim)}")
    worst = {c: 0.0 for c in ref_h[1:]}
    for r, s in zip(ref, sim):
        s = [s[i] for i in idx]
        if abs(r[0] - s[0]) > 1e-9:
            sys.exit(f"time differs: reference {r[0]}, fmpy {s[0]}")
        for c, a, b in zip(ref_h[1:], r[1:], s[1:]):
            worst[c] = max(worst[c], abs(a - b))
    total = max(worst.values())
    for c, w in worst.items():
        print(f"  {c:12s} max |fmpy - native| = {w:.3e}")
    print(f"  rows {len(ref)}, max deviation {total:.3e} (tolerance {tol:g})")
    if total > tol:
        sys.exit(f"FAIL: {sim_path} deviates from the native plant by {total:.3e} > {tol:g}")


if __name__ == "__main__":
    main()
