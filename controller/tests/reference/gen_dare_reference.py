#!/usr/bin/env python3
"""Reference data for the Riccati tests (controller/tests/riccati.rs).

Reads dare_systems.json (written by `cargo run -p rcdpr-controller --example
dump_lqr_systems`: textbook systems and the discretised linearised robot in each motion
model) and writes dare_reference.json with, for every system, its inputs and
scipy.linalg.solve_discrete_are's stabilising solution X of

    X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q,

the discrete gain K = (R + B'XB)^-1 B'XA, the relative residual and the closed-loop
spectral radius rho(A - BK). Deterministic: no randomness, floats written with Python's
shortest round-trip repr.

Usage: python3 gen_dare_reference.py        (creates its own venv, installs numpy+scipy)
"""
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
VENV = os.path.join(HERE, ".venv")
PINS = ["numpy==2.4.6", "scipy==1.16.3"]


def ensure_venv():
    """Re-exec inside a private venv with numpy and scipy installed."""
    if os.environ.get("RCDPR_DARE_REF_IN_VENV") == "1":
        return
    py = os.path.join(VENV, "bin", "python")
    if not os.path.exists(py):
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
    want = ", ".join(repr(p.split("==")[1]) for p in PINS)
    check = f"import numpy, scipy; assert (numpy.__version__, scipy.__version__) == ({want})"
    if subprocess.run([py, "-c", check], capture_output=True).returncode != 0:
        subprocess.check_call([py, "-m", "pip", "install", "-q", *PINS])
    env = dict(os.environ, RCDPR_DARE_REF_IN_VENV="1")
    os.execve(py, [py, os.path.abspath(__file__), *sys.argv[1:]], env)


def main():
    import numpy as np
    import scipy
    from scipy.linalg import solve_discrete_are

    with open(os.path.join(HERE, "dare_systems.json")) as f:
        systems = json.load(f)["systems"]
    out = []
    for s in systems:
        a, b, q, r = (np.array(s[k], dtype=float) for k in ("a", "b", "q", "r"))
        x = solve_discrete_are(a, b, q, r)
        x = 0.5 * (x + x.T)
        btx = b.T @ x
        k = np.linalg.solve(r + btx @ b, btx @ a)
        res = a.T @ x @ a - x - a.T @ x @ b @ k + q
        rel = float(np.linalg.norm(res) / np.linalg.norm(x))
        rho = float(max(abs(np.linalg.eigvals(a - b @ k))))
        assert rho < 1.0, (s["name"], rho)
        out.append(
            {
                "name": s["name"],
                "a": s["a"],
                "b": s["b"],
                "q": s["q"],
                "r": s["r"],
                "x": x.tolist(),
                "k": k.tolist(),
                "residual": rel,
                "spectral_radius": rho,
            }
        )
        print(f"{s['name']}: residual {rel:.2e}, rho(A-BK) {rho:.6f}")
    doc = {"generator": f"scipy {scipy.__version__} solve_discrete_are", "systems": out}
    lines = ",\n".join(json.dumps(s) for s in doc["systems"])
    with open(os.path.join(HERE, "dare_reference.json"), "w") as f:
        f.write('{"generator": ' + json.dumps(doc["generator"]) + ', "systems": [\n' + lines + "\n]}\n")


if __name__ == "__main__":
    ensure_venv()
    main()
