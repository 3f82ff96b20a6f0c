#!/usr/bin/env python3
"""Compare two JSON reference files numerically: same structure, every number within a
relative tolerance. Exit 1 naming the first path that differs.

Usage: compare_json.py COMMITTED REGENERATED REL_TOL [KEY=BOUND ...]

A list of numbers (a vector, or a matrix as a list of rows) is compared as a whole:
max |a − b| ≤ REL_TOL · max |a|. Element by element, an entry that is zero up to round-off
(X[0][2] = −3.9e-10 in a DARE solution of norm 900) would have to agree to 1e-9 of itself.

A KEY=BOUND argument names a round-off diagnostic (e.g. `residual=1e-12`, a solver's
relative residual near machine epsilon): under that key both values must lie within
[0, BOUND] instead of agreeing. Such a number comes out differently from one BLAS build,
CPU or thread count to the next (the DARE reference's 3.0e-15 regenerated as 5.9e-16 on
the same pinned scipy), so comparing it only tests the arithmetic, not the solution."""
import json
import math
import sys


def numbers(v):
    """The leaves of a nested list of numbers, or None if it holds anything else."""
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return [float(v)]
    if isinstance(v, list):
        out = []
        for x in v:
            xs = numbers(x)
            if xs is None:
                return None
            out.extend(xs)
        return out
    return None


def walk(a, b, path, tol, bounds):
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{path}: keys differ"
        for k in a:
            if k in bounds:
                lim = bounds[k]
                ok = all(isinstance(v, (int, float)) and 0.0 <= v <= lim for v in (a[k], b[k]))
                if not ok:
                    return f"{path}.{k}: {a[k]!r} vs {b[k]!r} (round-off bound {lim:g})"
                continue
            r = walk(a[k], b[k], f"{path}.{k}", tol, bounds)
            if r:
                return r
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: lengths {len(a)} vs {len(b)}"
        na, nb = numbers(a), numbers(b)
        if na is not None and nb is not None and len(na) == len(nb) and na:
            scale = max(abs(x) for x in na)
            worst = max(range(len(na)), key=lambda i: abs(na[i] - nb[i]))
            if abs(na[worst] - nb[worst]) <= tol * scale + tol * 1e-6:
                return None
            return f"{path}: element {worst} {na[worst]!r} vs {nb[worst]!r} (scale {scale:g})"
        for i, (x, y) in enumerate(zip(a, b)):
            r = walk(x, y, f"{path}[{i}]", tol, bounds)
            if r:
                return r
        return None
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if math.isclose(a, b, rel_tol=tol, abs_tol=tol * 1e-6):
            return None
        return f"{path}: {a!r} vs {b!r}"
    return None if a == b else f"{path}: {a!r} vs {b!r}"


def main():
    committed, regenerated, tol = sys.argv[1], sys.argv[2], float(sys.argv[3])
    bounds = {}
    for arg in sys.argv[4:]:
        key, _, lim = arg.partition("=")
        bounds[key] = float(lim)
    with open(committed) as f:
        a = json.load(f)
    with open(regenerated) as f:
        b = json.load(f)
    diff = walk(a, b, "$", tol, bounds)
    if diff:
        print(f"reference data differ from a fresh regeneration: {diff}")
        sys.exit(1)
    extra = "".join(f", {k} <= {v:g}" for k, v in bounds.items())
    print(f"{committed}: matches a fresh regeneration (rel tol {tol}{extra})")


if __name__ == "__main__":
    main()
