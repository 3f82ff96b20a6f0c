"""Two sweep.csv tables are the same sweep: the same rows (by run) with the same values,
the timing columns (wall time, real-time factor) aside. Used by slurm.sh."""

import csv
import sys

TIMING = ("wall_time_s", "realtime_factor")


def rows(path):
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        keep = [c for c in r.fieldnames if not c.endswith(TIMING)]
        return keep, {row["run"]: {c: row[c] for c in keep} for row in r}


ka, a = rows(sys.argv[1])
kb, b = rows(sys.argv[2])
if ka != kb:
    sys.exit(f"columns differ: {sorted(set(ka) ^ set(kb))}")
if a.keys() != b.keys():
    sys.exit(f"runs differ: {sorted(set(a) ^ set(b))}")
diff = [(run, c, a[run][c], b[run][c]) for run in a for c in ka if a[run][c] != b[run][c]]
if diff:
    for d in diff[:20]:
        print("differs:", *d, file=sys.stderr)
    sys.exit(f"{len(diff)} values differ")
print(f"same sweep: {len(a)} runs, {len(ka)} columns compared (timing aside)")
