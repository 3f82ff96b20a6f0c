#!/usr/bin/env python3
"""Compare two JSON reference files numerically: same structure, every number within a
relative tolerance. Exit 1 naming the first path that differs."""
import json
import math
import sys


def walk(a, b, path, tol):
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{path}: keys differ"
        for k in a:
            r = walk(a[k], b[k], f"{path}.{k}", tol)
            if r:
                return r
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: lengths {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            r = walk(x, y, f"{path}[{i}]", tol)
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
    with open(committed) as f:
        a = json.load(f)
    with open(regenerated) as f:
        b = json.load(f)
    diff = walk(a, b, "$", tol)
    if diff:
        print(f"reference data differ from a fresh regeneration: {diff}")
        sys.exit(1)
    print(f"{committed}: matches a fresh regeneration (rel tol {tol})")


if __name__ == "__main__":
    main()
