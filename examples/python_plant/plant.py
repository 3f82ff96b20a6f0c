#!/usr/bin/env python3
"""The rCDPR plant role in Python: numpy physics on the iceoryx2 wire.

A worked example of a role written from the wire contract (`bridge/README.md`) alone,
with the `iceoryx2` Python package (0.10.x, the version of the Rust crate) and numpy. It
is started like `rcdpr plant`:

    plant.py plant <out>/scenario.toml --run-id <run> [--timing-file <path>]
             [--peer-timeout-s <s>] [--launcher-pid <pid>] [--initial <initial.json>]

`rcdpr launch --role-exec plant=examples/python_plant/run.sh` passes exactly these
arguments (`run.sh` runs this file with the example's virtual environment);
`rcdpr launch --external plant` prints them for starting it by hand.

The physics is that of `plant/src` (docs/MODEL.md, "Plant"), ported, not bound:

- end-effector `M ẍ + D ẋ = Jw τ`, cable `i` pulling from its slider's anchor to its
  attachment corner, tension `τ_i = k_i (lp_i − l'_c,i)` when taut, 0 when slack, with the
  free-length stiffness `k_i = h_i k0 / l'_c,i` (`h_i`: the failure factor, 1 → 0 linearly
  over the failure's ramp, then 0);
- sliders `m_s l̈ + d_s l̇ = g_p (l_cmd − l)` with the speed limit and the rail ends;
- winches `T_s l̇' = l_cmd − l'` with the payout limits;
- classical RK4 over `k−1 → k` holding the command, the limits as a projection after it,
  then the process noise `ω √Δt`, `ω ~ N(0, Q)` (Euler–Maruyama, eq. 7);
- measurement `ỹ = x_e + v`, `q̃' = q' + v'` with the scenario's `R` and joint σ.

Noise comes from numpy's PCG64 seeded with `run.seed`, so a run is reproducible, but not
bit-identical to the Rust plant (ChaCha8): the same physics, another noise stream.

Exit codes (those of `rcdpr`, `src/exit.rs`): 0 done, 1 failed, 2 bad input, 3 protocol
mismatch, 4 peer timeout, 5 transport, 130 terminated by SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import cmath
import ctypes
import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

try:
    import iceoryx2 as iox2
except ImportError as e:  # pragma: no cover - a clear message instead of a traceback
    sys.exit(
        f"error: cannot import iceoryx2 ({e}); install the example's requirements: "
        "pip install -r examples/python_plant/requirements.txt"
    )

PROTOCOL_VERSION = 3
HELLO_MAGIC = int.from_bytes(b"RCDPRHEL", "little")
ROLE_CODES = {"plant": 1, "estimator": 2, "controller": 3, "recorder": 4, "launcher": 5}
ROLE_NAMES = {v: k for k, v in ROLE_CODES.items()}
PLANT = ROLE_CODES["plant"]

# Status states and error codes (bridge/README.md, "Status").
STARTING, READY, RUNNING, DONE, FAILED = 1, 2, 3, 4, 5
ERR_NONE, ERR_PROTOCOL, ERR_PEER_TIMEOUT, ERR_TRANSPORT, ERR_STAGE, ERR_TERMINATED = 0, 1, 2, 3, 4, 5

HEARTBEAT_NS = 100_000_000  # re-publish the status at least this often (realtime: 10 ms, set in main)
LINGER_S = 30.0  # after Done, how long to wait for the launcher's Done/Failed
FAILED_LINGER_S = 0.1  # after Failed, at most this long (a monitor may not have received yet)


# --------------------------------------------------------------------------------------
# Errors: each carries the exit code and the status error code it ends the process with.


class PlantError(Exception):
    """The run failed (exit 1, status error 4 = stage failure)."""

    exit_code = 1
    status_error = ERR_STAGE


class BadInput(PlantError):
    """A malformed scenario or initial state (exit 2)."""

    exit_code = 2


class ProtocolMismatch(PlantError):
    """A peer speaks another protocol version (exit 3, status error 1)."""

    exit_code = 3
    status_error = ERR_PROTOCOL


class PeerTimeout(PlantError):
    """A peer did not deliver in time (exit 4, status error 2)."""

    exit_code = 4
    status_error = ERR_PEER_TIMEOUT


class TransportError(PlantError):
    """iceoryx2 failed (exit 5, status error 3)."""

    exit_code = 5
    status_error = ERR_TRANSPORT


class Terminated(PlantError):
    """SIGINT/SIGTERM (exit 130, status error 5)."""

    exit_code = 130
    status_error = ERR_TERMINATED


def ipc(op: str, service: str, fn, *args):
    """Calls an iceoryx2 function; its exceptions become a `TransportError` naming what."""
    try:
        return fn(*args)
    except Exception as e:  # iceoryx2's exceptions are plain `Exception` subclasses
        if type(e).__module__.startswith("iceoryx2"):
            raise TransportError(f"iceoryx2: {op} on {service!r} failed: {type(e).__name__}: {e}") from e
        raise


# --------------------------------------------------------------------------------------
# Wire types (bridge/README.md, "Payloads"): #[repr(C)], little-endian, no implicit padding.

u64, u32, f64 = ctypes.c_uint64, ctypes.c_uint32, ctypes.c_double


class Header(ctypes.Structure):
    _fields_ = [("seq", u64), ("t_sim_ns", u64), ("t_wall_send_ns", u64), ("protocol", u32), ("source", u32)]

    @staticmethod
    def type_name():
        return "rcdpr::Header"


class Measurement(ctypes.Structure):
    _fields_ = [("header", Header), ("pose", f64 * 3), ("joints", f64 * 8)]

    @staticmethod
    def type_name():
        return "rcdpr::plant::Measurement::v3"


class Truth(ctypes.Structure):
    _fields_ = [
        ("header", Header),
        ("state", f64 * 6),
        ("joints", f64 * 8),
        ("slider_vel", f64 * 4),
        ("tension", f64 * 4),
        ("stiffness", f64 * 4),
        ("health", f64 * 4),
    ]

    @staticmethod
    def type_name():
        return "rcdpr::plant::Truth::v3"


class Command(ctypes.Structure):
    _fields_ = [
        ("header", Header),
        ("q", f64 * 8),
        ("v_des", f64 * 2),
        ("carrot", f64 * 2),
        ("path_done", u32),
        ("flags", u32),
    ]

    @staticmethod
    def type_name():
        return "rcdpr::controller::Command::v3"


class Hello(ctypes.Structure):
    _fields_ = [("header", Header), ("magic", u64), ("role", u32), ("pid", u32)]

    @staticmethod
    def type_name():
        return "rcdpr::control::Hello"


class Status(ctypes.Structure):
    _fields_ = [
        ("header", Header),
        ("ticks", u64),
        ("role", u32),
        ("pid", u32),
        ("state", u32),
        ("error", u32),
        ("t0_mono_ns", u64),
    ]

    @staticmethod
    def type_name():
        return "rcdpr::control::Status::v3"


SIZES = {Header: 32, Measurement: 120, Truth: 272, Command: 136, Hello: 48, Status: 64}
for _t, _n in SIZES.items():
    assert ctypes.sizeof(_t) == _n and ctypes.alignment(_t) == 8, (_t.__name__, ctypes.sizeof(_t))


def wall_ns() -> int:
    return time.time_ns()


# --------------------------------------------------------------------------------------
# Scenario and initial state.


class Config:
    """What the plant needs of the resolved scenario (`<out>/scenario.toml`)."""

    def __init__(self, path: Path):
        try:
            doc = tomllib.loads(path.read_text())
        except OSError as e:
            raise BadInput(f"cannot read scenario {path}: {e}") from e
        except tomllib.TOMLDecodeError as e:
            raise BadInput(f"{path}: {e}") from e
        self.path = path

        def get(key: str, kind=float):
            node = doc
            for part in key.split("."):
                if not isinstance(node, dict) or part not in node:
                    raise BadInput(
                        f"{path}: missing key `{key}` (give the plant the resolved scenario that "
                        "`rcdpr launch` writes as <out>/scenario.toml, or `rcdpr validate <file>` prints)"
                    )
                node = node[part]
            return check(key, node, kind)

        def check(key, v, kind):
            if kind is float:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise BadInput(f"{path}: `{key}` = {v!r}: expected a finite number")
                return float(v)
            if kind is int:
                if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                    raise BadInput(f"{path}: `{key}` = {v!r}: expected a whole number ≥ 0")
                return v
            if kind is str:
                if not isinstance(v, str):
                    raise BadInput(f"{path}: `{key}` = {v!r}: expected a string")
                return v
            if isinstance(kind, tuple):  # (float, n): an array of n numbers
                n = kind[1]
                if not isinstance(v, list) or len(v) != n:
                    raise BadInput(f"{path}: `{key}` = {v!r}: expected an array of {n} numbers")
                return np.array([check(f"{key}[{i}]", x, float) for i, x in enumerate(v)])
            raise AssertionError(kind)

        def positive(key):
            v = get(key)
            if v <= 0.0:
                raise BadInput(f"{path}: `{key}` = {v}: expected a finite number > 0")
            return v

        self.duration_s = positive("run.duration_s")
        self.seed = get("run.seed", int)
        self.clock = get("run.clock", str)
        if self.clock not in ("lockstep", "realtime"):
            raise BadInput(f'{path}: `run.clock` = "{self.clock}": expected "lockstep" or "realtime"')
        self.speed = positive("run.speed")
        self.plant_hz = positive("rates.plant_hz")
        self.lqr_hz = positive("rates.lqr_hz")
        period_ns = 1e9 / self.plant_hz
        if abs(period_ns - round(period_ns)) > 1e-6:
            raise BadInput(f"{path}: `rates.plant_hz` = {self.plant_hz}: its period must be a whole number of ns")
        self.dt_ns = round(period_ns)
        self.dt = 1.0 / self.plant_hz
        ratio = self.plant_hz / self.lqr_hz
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
            raise BadInput(f"{path}: `rates.lqr_hz` = {self.lqr_hz}: expected a rate that divides plant_hz")
        self.lqr_every = round(ratio)
        self.last = round(self.duration_s * self.plant_hz)  # ticks 0 ..= last
        points = doc["path"].get("points") if isinstance(doc.get("path"), dict) else None
        if not (isinstance(points, list) and points and isinstance(points[0], list) and len(points[0]) == 2):
            raise BadInput(f"{path}: `path.points`: expected an array of [x, y] points")
        self.path_start = [check("path.points[0][0]", points[0][0], float), check("path.points[0][1]", points[0][1], float)]
        self.path_points = [
            [check(f"path.points[{i}][0]", p[0], float), check(f"path.points[{i}][1]", p[1], float)]
            for i, p in enumerate(points)
        ]

        self.noise_scale = get("model.noise_scale")
        default_ramp = get("model.failure_ramp_s")
        self.frame_side = positive("model.geometry.frame_side_m")
        self.rail_span = positive("model.geometry.rail_span_m")
        self.ee_width = positive("model.geometry.ee_width_m")
        self.ee_height = positive("model.geometry.ee_height_m")
        self.mass = positive("model.body.mass_kg")
        self.k0 = positive("model.body.k0_n")
        self.damping = get("model.body.damping", (float, 3))
        self.slider_mass = positive("model.slider.mass_kg")
        self.slider_damping = positive("model.slider.damping_ns_per_m")
        self.slider_gain = positive("model.slider.gain_n_per_m")
        self.slider_vmax = positive("model.slider.max_speed_mps")
        self.winch_ts = positive("model.winch.settling_s")
        self.winch_min = positive("model.winch.min_m")
        self.winch_max = positive("model.winch.max_m")
        self.process_var = get("model.noise.process_var", (float, 6))
        self.pose_var = get("model.noise.pose_var", (float, 3))
        self.joint_sigma = get("model.noise.joint_sigma_m")
        if self.rail_span > self.frame_side:
            raise BadInput(f"{path}: `model.geometry.rail_span_m` = {self.rail_span}: at most frame_side_m")
        if self.winch_max <= self.winch_min:
            raise BadInput(f"{path}: `model.winch.max_m` = {self.winch_max}: expected more than min_m")
        if self.noise_scale < 0 or (self.process_var < 0).any() or (self.pose_var < 0).any() or self.joint_sigma < 0:
            raise BadInput(f"{path}: noise scale and variances must be ≥ 0")

        # [[failure]]: cable, onset, ramp (default: model.failure_ramp_s); or cable,
        # position along the path, ramp for one placed by path position (at_path_m).
        self.failures = []
        self.placed = []
        for i, f in enumerate(doc.get("failure", [])):
            if not isinstance(f, dict):
                raise BadInput(f"{path}: `failure[{i}]`: expected a table")
            cable = check(f"failure[{i}].cable", f.get("cable"), str)
            if cable not in ("A", "B", "C", "D"):
                raise BadInput(f'{path}: `failure[{i}].cable` = "{cable}": expected "A", "B", "C" or "D"')
            ramp = check(f"failure[{i}].ramp_s", f.get("ramp_s", default_ramp), float)
            if ramp < 0:
                raise BadInput(f"{path}: `failure[{i}].ramp_s` = {ramp}: expected a number ≥ 0")
            if ("at_s" in f) == ("at_path_m" in f):
                raise BadInput(f"{path}: `failure[{i}]`: expected one of at_s and at_path_m")
            if "at_s" in f:
                self.failures.append(("ABCD".index(cable), check(f"failure[{i}].at_s", f["at_s"], float), ramp))
            else:
                # Placed by path position: its onset is set when the run reaches it.
                at_path_m = check(f"failure[{i}].at_path_m", f["at_path_m"], float)
                self.placed.append(("ABCD".index(cable), at_path_m, ramp))

    def t_ns(self, k: int) -> int:
        return k * self.dt_ns

    def controller_steps(self, k: int) -> bool:
        """Whether the controller steps (publishes a command) at tick `k`."""
        return k % self.lqr_every == 0 and k < self.last


def load_initial(cfg: Config, explicit: Path | None) -> tuple[np.ndarray, np.ndarray]:
    """The initial pose and joints: `--initial`, else `initial.json` beside the scenario
    (what `rcdpr launch` writes), else `rcdpr validate <scenario> --initial` if `rcdpr` is
    on the PATH (bridge/README.md, "Scenario and initial state")."""
    path = explicit or cfg.path.parent / "initial.json"
    if path.exists() or explicit is not None:
        try:
            doc = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise BadInput(f"cannot read the initial state {path}: {e}") from e
        where = str(path)
    else:
        try:
            text = subprocess.run(
                ["rcdpr", "validate", str(cfg.path), "--initial"], check=True, capture_output=True, text=True
            ).stdout
        except (OSError, subprocess.CalledProcessError) as e:
            raise BadInput(
                f"no initial state: {path} does not exist and `rcdpr validate {cfg.path} --initial` failed ({e}); "
                "give one with --initial"
            ) from e
        doc = json.loads(text)
        where = f"rcdpr validate {cfg.path} --initial"
    try:
        pose = np.array(doc["pose"], dtype=float)
        joints = np.array(doc["joints"], dtype=float)
    except (KeyError, TypeError, ValueError) as e:
        raise BadInput(f"{where}: expected `pose` (3 numbers) and `joints` (8 numbers): {e}") from e
    if pose.shape != (3,) or joints.shape != (8,) or not (np.isfinite(pose).all() and np.isfinite(joints).all()):
        raise BadInput(f"{where}: expected `pose` (3 finite numbers) and `joints` (8 finite numbers)")
    if math.hypot(pose[0] - cfg.path_start[0], pose[1] - cfg.path_start[1]) > 1e-6:
        raise BadInput(
            f"{where}: the initial pose {pose[:2].tolist()} is not the path's first point {cfg.path_start} "
            "(an initial state of another scenario?)"
        )
    return pose, joints


# --------------------------------------------------------------------------------------
# The plant (plant/src/plant.rs, dynamics.rs, kinematics.rs, model.rs in numpy).


class Plant:
    """State `s` = [x, y, φ, ẋ, ẏ, φ̇ | l_s A..D | l̇_s A..D | l_c A..D] (18 numbers)."""

    def __init__(self, cfg: Config, pose: np.ndarray, joints: np.ndarray):
        self.cfg = cfg
        L, lb = cfg.frame_side, cfg.rail_span
        o = 0.5 * (L - lb)
        # Planar vectors as complex numbers x + iy (fewer numpy calls on 4-vectors).
        # Rails A (bottom), B (right), C (top), D (left): start and unit direction
        # (φ_i = 0, π/2, π, 3π/2), so anchor_i = start_i + l_s,i dir_i.
        self.rail_start = np.array([complex(o, 0.0), complex(L, o), complex(L - o, L), complex(0.0, L - o)])
        self.rail_dir = np.array([1.0, 1j, -1.0, -1j])
        hb, hh = 0.5 * cfg.ee_width, 0.5 * cfg.ee_height
        # Attachment corners in the body frame: A (−b/2, −h/2), B (+, −), C (+, +), D (−, +).
        self.r = np.array([complex(-hb, -hh), complex(hb, -hh), complex(hb, hh), complex(-hb, hh)])
        inertia = cfg.mass * (cfg.ee_width**2 + cfg.ee_height**2) / 12.0
        self.inv_m = 1.0 / np.array([cfg.mass, cfg.mass, inertia])
        self.slider_gain_m = cfg.slider_gain / cfg.slider_mass
        self.slider_damping_m = cfg.slider_damping / cfg.slider_mass
        self.inv_ts = 1.0 / cfg.winch_ts
        s = cfg.noise_scale
        self.process_sigma = s * np.sqrt(cfg.process_var)
        self.noisy_process = bool((self.process_sigma > 0.0).any())
        self.pose_sigma = s * np.sqrt(cfg.pose_var)
        self.joint_sigma = s * cfg.joint_sigma
        self.rng = np.random.default_rng(cfg.seed)
        self.state = np.concatenate([pose, np.zeros(3), joints[:4], np.zeros(4), joints[4:]])

    def health(self, t: float) -> np.ndarray:
        """Failure factor of each cable at `t`: 1 before onset, linear to 0 over the ramp."""
        h = [1.0, 1.0, 1.0, 1.0]
        for cable, at_s, ramp in self.cfg.failures:
            if t <= at_s:
                f = 1.0
            elif ramp <= 0.0 or t >= at_s + ramp:
                f = 0.0
            else:
                f = 1.0 - (t - at_s) / ramp
            h[cable] *= f
        return np.array(h)

    def cables(self, s: np.ndarray, h: np.ndarray):
        """Tensions `τ`, stiffnesses `k` and the wrench `Jw τ` at state `s`, health `h`.

        Cable i: from the attachment point `p + R(φ) r_i` to the anchor; prismatic length
        `lp_i`, unit vector `u_i`; `k_i = h_i k0 / l_c,i` (0 for a failed cable: `h_i = 0`);
        `τ_i = k_i (lp_i − l_c,i)` when taut, 0 when slack; wrench column
        `[u_i ; (R(φ) r_i) × u_i]`."""
        arm = self.r * cmath.exp(1j * s[2])  # R(φ) r_i
        lc = s[14:18]
        d = (self.rail_start - complex(s[0], s[1])) + s[6:10] * self.rail_dir - arm
        lp = np.abs(d)
        u = d / lp
        k = self.cfg.k0 * h / lc
        tau = np.maximum(lp - lc, 0.0) * k
        force = u @ tau
        torque = (arm.conjugate() * u).imag @ tau  # arm × u = Im(conj(arm) u)
        return tau, k, force, torque

    def deriv(self, t: float, s: np.ndarray, ls_target: np.ndarray, lc_target: np.ndarray) -> np.ndarray:
        """`ṡ`: eq. (3) for the end-effector, eq. (1) for the sliders, eq. (2) for the winches."""
        _, _, force, torque = self.cables(s, self.health(t))
        acc = (np.array([force.real, force.imag, torque]) - self.cfg.damping * s[3:6]) * self.inv_m
        vs = s[10:14]
        dvs = (self.slider_gain_m * (ls_target - s[6:10]) - self.slider_damping_m * vs)
        dlc = (lc_target - s[14:18]) * self.inv_ts
        return np.concatenate((s[3:6], acc, vs, dvs, dlc))

    def advance(self, t: float, dt: float, q: np.ndarray) -> None:
        """`t → t + dt` holding the commanded joints `q`: RK4, limits, process noise."""
        cfg = self.cfg
        ls_target = np.minimum(np.maximum(q[:4], 0.0), cfg.rail_span)
        lc_target = np.minimum(np.maximum(q[4:], cfg.winch_min), cfg.winch_max)
        s0 = self.state
        h = 0.5 * dt
        k1 = self.deriv(t, s0, ls_target, lc_target)
        k2 = self.deriv(t + h, s0 + h * k1, ls_target, lc_target)
        k3 = self.deriv(t + h, s0 + h * k2, ls_target, lc_target)
        k4 = self.deriv(t + dt, s0 + dt * k3, ls_target, lc_target)
        inc = (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        n = s0 + inc
        # Screw actuator: speed limit, then hard stops at the rail ends; winch payout limits.
        vmax, lb = cfg.slider_vmax, cfg.rail_span
        n[10:14] = np.minimum(np.maximum(n[10:14], -vmax), vmax)
        n[6:10] = s0[6:10] + np.minimum(np.maximum(inc[6:10], -vmax * dt), vmax * dt)
        ls, vs = n[6:10], n[10:14]  # views
        if ls.min() <= 0.0 or ls.max() >= lb:  # rare: only then the per-slider stops
            for i in range(4):
                if ls[i] <= 0.0:
                    ls[i], vs[i] = 0.0, max(vs[i], 0.0)
                elif ls[i] >= lb:
                    ls[i], vs[i] = lb, min(vs[i], 0.0)
        n[14:18] = np.minimum(np.maximum(n[14:18], cfg.winch_min), cfg.winch_max)
        # Euler–Maruyama increment of the additive process noise (eq. 7).
        if self.noisy_process:
            n[:6] += self.process_sigma * math.sqrt(dt) * self.rng.standard_normal(6)
        if not np.isfinite(n).all():
            raise PlantError(f"the plant state became non-finite stepping from t = {t:.3f} s: {n.tolist()}")
        self.state = n

    def place_failures(self, k: int, truth: Truth) -> None:
        """The failures placed by path position that tick `k`'s true position reaches fail
        from this tick (onset `k / plant_hz`): the contract's rule, as the metrics measure
        progress (the nearest polyline point's arc length, the first strictly nearest of a
        scan over the segments in order, each by its clamped fraction)."""
        if not self.cfg.placed:
            return
        px, py = truth.state[0], truth.state[1]
        best_s, best_d, run_s = 0.0, math.inf, 0.0
        pts = self.cfg.path_points
        for (ax, ay), (bx, by) in zip(pts, pts[1:]):
            dx, dy = bx - ax, by - ay
            len2 = dx * dx + dy * dy
            u = min(max(((px - ax) * dx + (py - ay) * dy) / len2, 0.0), 1.0)
            d = math.hypot(px - (ax + u * dx), py - (ay + u * dy))
            if d < best_d:
                best_s, best_d = run_s + u * math.sqrt(len2), d
            run_s += math.hypot(dx, dy)
        for f in [f for f in self.cfg.placed if best_s >= f[1]]:
            self.cfg.placed.remove(f)
            self.cfg.failures.append((f[0], k / self.cfg.plant_hz, f[2]))

    def observe(self, t: float, meas: Measurement, truth: Truth) -> None:
        """Fills the measurement (noise drawn now) and the truth at `t` (headers untouched)."""
        s = self.state
        noise = self.rng.standard_normal(11)
        pose = s[:3] + self.pose_sigma * noise[:3]
        joints = np.concatenate([s[6:10], s[14:18]])
        meas.pose[:] = pose.tolist()
        meas.joints[:] = (joints + self.joint_sigma * noise[3:]).tolist()
        h = self.health(t)
        tau, k, _, _ = self.cables(s, h)
        truth.state[:] = s[:6].tolist()
        truth.joints[:] = joints.tolist()
        truth.slider_vel[:] = s[10:14].tolist()
        truth.tension[:] = tau.tolist()
        truth.stiffness[:] = k.tolist()
        truth.health[:] = h.tolist()


# --------------------------------------------------------------------------------------
# The wire: node, ports, hello, status.


class Wire:
    """The plant's iceoryx2 node and ports (bridge/README.md, "Services")."""

    def __init__(self, run: str, lossless: bool):
        self.run = run
        self.lossless = lossless
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        name = f"rcdpr/{run}/plant"
        # Signal handling off: Python's own SIGINT/SIGTERM handlers stay (see main).
        self.node = ipc(
            "create node",
            name,
            lambda: iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(name))
            .config(iox2.config.default())
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc),
        )

    def _service(self, short: str, T, buffer: int, history: int, max_publishers: int, safe_overflow: bool):
        name = f"rcdpr/{self.run}/{short}"

        def build():
            sn = iox2.ServiceName.new(name)
            pubsub = (
                self.node.service_builder(sn)
                .publish_subscribe(T)
                .subscriber_max_buffer_size(buffer)
                .history_size(history)
                .max_publishers(max_publishers)
                .max_subscribers(8)
                .enable_safe_overflow(safe_overflow)
                .open_or_create()
            )
            event = (
                self.node.service_builder(sn)
                .event()
                .max_notifiers(2 * max(2, max_publishers))
                .max_listeners(16)
                .open_or_create()
            )
            return pubsub, event

        return name, ipc("open services", name, build)

    def data(self, short: str, T, buffer: int):
        return self._service(short, T, buffer, 0, 2, not self.lossless)

    def control(self, short: str, T, max_publishers: int):
        return self._service(short, T, 16, 1, max_publishers, True)


class Pub:
    """A publisher and its notifier: stamps the header, sends, notifies."""

    def __init__(self, service, T):
        name, (pubsub, event) = service
        self.name, self.T = name, T
        self.pub = ipc(
            "create publisher",
            name,
            lambda: pubsub.publisher_builder().backpressure_strategy(iox2.BackpressureStrategy.RetryUntilDelivered).create(),
        )
        self.notifier = ipc("create notifier", name, lambda: event.notifier_builder().create())
        self.seq = 0

    def send(self, t_sim_ns: int, sample, notify: bool = True) -> None:
        h = sample.header
        h.seq, h.t_sim_ns, h.t_wall_send_ns = self.seq, t_sim_ns, wall_ns()
        h.protocol, h.source = PROTOCOL_VERSION, PLANT
        ipc("send sample", self.name, self.pub.send_copy, sample)
        if notify:
            ipc("notify", self.name, self.notifier.notify)
        self.seq += 1


class Sub:
    """A subscriber and its listener."""

    def __init__(self, service, T):
        name, (pubsub, event) = service
        self.name, self.T = name, T
        self.sub = ipc("create subscriber", name, lambda: pubsub.subscriber_builder().create())
        self.listener = ipc("create listener", name, lambda: event.listener_builder().create())
        self.size = ctypes.sizeof(T)

    def drain(self) -> list:
        """Everything received so far, copied out of shared memory, oldest first."""
        out = []
        while True:
            sample = ipc("receive", self.name, self.sub.receive)
            if sample is None:
                break
            out.append(self.T.from_buffer_copy(ctypes.string_at(sample.payload_ptr, self.size)))
            sample.delete()
        return out

    def wait(self, timeout_s: float) -> None:
        """Sleeps until a notification arrives or `timeout_s` passes."""
        timeout = iox2.Duration.from_secs_f64(max(timeout_s, 0.0))
        try:
            self.listener.timed_wait(timeout)
        except iox2.ListenerWaitError as e:
            # A signal (SIGTERM, SIGINT) ends the wait with `InterruptSignal`; Python's handler
            # has then set the flag the caller checks next. Anything else is a real failure.
            if "InterruptSignal" not in str(e):
                raise TransportError(f"iceoryx2: wait on {self.name!r} failed: {e}") from e


class Session:
    """Hello, status (on change and as heartbeat), the launcher's status."""

    def __init__(self, wire: Wire):
        self.pid = os.getpid()
        self.hello_sub = Sub(wire.control("control/hello", Hello, 8), Hello)
        self.hello_pub = Pub(wire.control("control/hello", Hello, 8), Hello)
        self.status_pub = Pub(wire.control("plant/status", Status, 2), Status)
        self.launcher = Sub(wire.control("launcher/status", Status, 2), Status)
        self.seen: dict[int, int] = {}  # role code → pid of its last valid hello
        self.status = Status(role=PLANT, pid=self.pid, state=STARTING)
        self.last_sent = 0
        self.launcher_state: int | None = None
        self.running_t0: int | None = None
        self.announce()
        self.send_status()

    def announce(self) -> None:
        self.hello_pub.send(0, Hello(magic=HELLO_MAGIC, role=PLANT, pid=self.pid))

    def poll_hello(self) -> None:
        """Checks every hello received (start-up steps 2–3): a wrong magic or protocol version
        is refused; a peer not seen before gets our hello again."""
        new_peer = False
        for h in self.hello_sub.drain():
            if h.magic != HELLO_MAGIC:
                raise ProtocolMismatch(
                    f"malformed hello from pid {h.pid}: magic {h.magic:#018x}, expected {HELLO_MAGIC:#018x}"
                )
            if h.header.protocol != PROTOCOL_VERSION:
                who = ROLE_NAMES.get(h.role, f"process with role code {h.role}")
                raise ProtocolMismatch(
                    f"protocol version mismatch: the {who} (pid {h.pid}) speaks protocol version "
                    f"{h.header.protocol}, this process speaks version {PROTOCOL_VERSION}"
                )
            if h.role == PLANT and h.pid == self.pid:
                continue
            if self.seen.get(h.role) != h.pid:
                new_peer = True
            self.seen[h.role] = h.pid
        if new_peer:
            self.announce()

    def poll_launcher(self) -> None:
        for s in self.launcher.drain():
            if s.state == RUNNING and self.running_t0 is None:
                self.running_t0 = s.t0_mono_ns
            self.launcher_state = s.state

    def send_status(self) -> None:
        self.status_pub.send(self.status.header.t_sim_ns, self.status)
        self.last_sent = time.monotonic_ns()

    def set(self, state: int, error: int = ERR_NONE) -> None:
        self.status.state, self.status.error = state, error
        self.send_status()

    def until_beat_s(self) -> float:
        return max(0.0, (self.last_sent + HEARTBEAT_NS - time.monotonic_ns()) / 1e9)

    def beat(self) -> bool:
        """Re-sends the status if a heartbeat period has passed; polls the control plane."""
        if time.monotonic_ns() - self.last_sent >= HEARTBEAT_NS:
            self.send_status()
            self.poll_hello()
            self.poll_launcher()
            return True
        return False

    def tick(self, t_sim_ns: int) -> None:
        self.status.header.t_sim_ns = t_sim_ns
        self.status.ticks += 1
        self.beat()


# --------------------------------------------------------------------------------------
# Signals: Python's handlers set a flag that every loop checks (waits last ≤ 100 ms).

STOP = {"signal": None}


def on_signal(signum, _frame):
    STOP["signal"] = signum


def check_stop() -> None:
    if STOP["signal"] is not None:
        raise Terminated(f"terminated by {signal.Signals(STOP['signal']).name}")


# --------------------------------------------------------------------------------------
# The role.


def die_with_launcher(launcher_pid: int) -> None:
    """PR_SET_PDEATHSIG = SIGKILL, then check that the launcher is still our parent."""
    libc = ctypes.CDLL(None, use_errno=True)
    PR_SET_PDEATHSIG = 1
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
        raise PlantError(f"cannot tie this role to its launcher: errno {ctypes.get_errno()}")
    if os.getppid() != launcher_pid:
        raise PlantError(f"the launcher (pid {launcher_pid}) that started this role is gone")


def wait_for_start(sess: Session, run: str, peer_timeout_s: float) -> None:
    """Reports Ready, then waits for the launcher's Running (start-up steps 4–5)."""
    sess.poll_hello()
    sess.set(READY)
    start = time.monotonic()
    while True:
        check_stop()
        sess.poll_hello()
        sess.poll_launcher()
        if sess.running_t0 is not None:
            break
        if sess.launcher_state == FAILED:
            raise PlantError("the launcher reported failure before the start")
        waited = time.monotonic() - start
        if waited >= peer_timeout_s:
            raise PeerTimeout(
                f"timed out after {waited:.1f} s waiting for the launcher of run {run} to start the run (status Running)"
            )
        sess.beat()
        sess.launcher.wait(min(sess.until_beat_s(), 0.02))
    sess.set(RUNNING)


class DataPorts:
    """The plant's data ports: measurement and truth out, commands in. Kept open until the
    launcher is done, so no subscriber loses a sample because its publisher went away."""

    def __init__(self, wire: Wire):
        self.measurement = Pub(wire.data("plant/measurement", Measurement, 256), Measurement)
        self.truth = Pub(wire.data("plant/truth", Truth, 256), Truth)
        self.commands = Sub(wire.data("controller/command", Command, 16), Command)


def run_plant(cfg: Config, plant: Plant, ports: DataPorts, sess: Session, args) -> dict:
    """Ticks 0 ..= n (bridge/README.md, "The tick schedule" and "Lockstep"); returns the
    loop figures."""
    meas_pub, truth_pub, commands = ports.measurement, ports.truth, ports.commands
    wait_for_start(sess, args.run_id, args.peer_timeout_s)

    realtime = cfg.clock == "realtime"
    t0 = 0
    if realtime:
        t0 = sess.running_t0 or args.t0_mono_ns or 0
        if t0 == 0:
            raise PlantError("the launcher's Running status carries no realtime start (t0_mono_ns = 0)")
    q = plant.state[[6, 7, 8, 9, 14, 15, 16, 17]].copy()  # the initial joints, held until the first command
    pending: list[Command] = []  # received, stamped later than the tick that may use them
    meas, truth = Measurement(), Truth()
    wall0 = time.monotonic()
    blocked = step = 0.0
    lateness = []
    stale = 0
    for k in range(cfg.last + 1):
        if realtime:
            due = t0 + round(cfg.t_ns(k) / cfg.speed)
            now = time.monotonic_ns()
            if due > now:
                time.sleep((due - now) / 1e9)
            lateness.append(time.monotonic_ns() - due)
        if k >= 1:
            prev_ns = cfg.t_ns(k - 1)
            pending.extend(commands.drain())
            if cfg.controller_steps(k - 1):
                if realtime:
                    if not any(c.header.t_sim_ns >= prev_ns for c in pending):
                        stale += 1
                else:
                    w0 = time.monotonic()
                    while not any(c.header.t_sim_ns >= prev_ns for c in pending):
                        check_stop()
                        waited = time.monotonic() - w0
                        if waited >= args.peer_timeout_s:
                            raise PeerTimeout(
                                f"timed out after {waited:.1f} s waiting for the controller's command of tick {k - 1}"
                            )
                        sess.beat()
                        if sess.launcher_state == FAILED:
                            raise PlantError("the launcher reported failure")
                        commands.wait(min(sess.until_beat_s(), args.peer_timeout_s - waited))
                        pending.extend(commands.drain())
                    blocked += time.monotonic() - w0
            usable = [c for c in pending if c.header.t_sim_ns <= prev_ns]
            if usable:
                c = usable[-1]
                new_q = np.array(c.q[:])
                if not np.isfinite(new_q).all():
                    raise PlantError(
                        f"command of tick {c.header.t_sim_ns // cfg.dt_ns} has a non-finite joint value: {new_q.tolist()}"
                    )
                q = new_q
                pending = [c for c in pending if c.header.t_sim_ns > prev_ns]
            s0 = time.monotonic()
            plant.advance((k - 1) * cfg.dt, cfg.dt, q)
            step += time.monotonic() - s0
        plant.observe(k * cfg.dt, meas, truth)
        plant.place_failures(k, truth)
        t_ns = cfg.t_ns(k)
        meas_pub.send(t_ns, meas)
        truth_pub.send(t_ns, truth)
        sess.tick(t_ns)
        check_stop()
    wall = time.monotonic() - wall0
    timing = {"implementation": "python", "clock": cfg.clock, "ticks": cfg.last + 1, "wall_s": wall, "step_s": step}
    if realtime:
        late = np.array(lateness, dtype=float) / 1e9
        timing |= {
            "speed": cfg.speed,
            "period_s": cfg.dt / cfg.speed,
            "lateness_p50_s": float(np.percentile(late, 50)),
            "lateness_p99_s": float(np.percentile(late, 99)),
            "lateness_max_s": float(late.max()),
            "deadline_misses": int((late > cfg.dt / cfg.speed).sum()),
            "stale_ticks": stale,
        }
    else:
        timing |= {"blocked_s": blocked, "busy_s": wall - blocked}
    return timing


def linger(sess: Session) -> None:
    """After Done: stay (ports open) until the launcher reports Done or Failed."""
    start = time.monotonic()
    while time.monotonic() - start < LINGER_S and STOP["signal"] is None:
        sess.poll_launcher()
        if sess.launcher_state in (DONE, FAILED):
            return
        sess.beat()
        sess.launcher.wait(min(sess.until_beat_s(), 0.05))


def linger_failed(sess: Session, error: int) -> None:
    """After Failed: stay (ports open, re-sending it every 10 ms: each send also hands the
    history to a subscriber that connected since) until the launcher reports Done or
    Failed, at most FAILED_LINGER_S. iceoryx2 hands a sample of a publisher that is gone
    only to a subscriber that had received from it while it lived ("Heartbeat and
    shut-down")."""
    start = time.monotonic()
    while (left := FAILED_LINGER_S - (time.monotonic() - start)) > 0:
        sess.poll_launcher()
        if sess.launcher_state in (DONE, FAILED):
            return
        sess.launcher.wait(min(left, 0.01))
        sess.set(FAILED, error)


def parse_args(argv):
    p = argparse.ArgumentParser(
        prog="plant.py", description="The rCDPR plant role in Python (numpy + iceoryx2), per bridge/README.md."
    )
    p.add_argument("role", choices=["plant"], help="the role (this program only plays the plant)")
    p.add_argument("scenario", type=Path, help="the resolved scenario, <out>/scenario.toml of rcdpr launch")
    p.add_argument("--run-id", required=True, help="the run id the launcher printed")
    p.add_argument("--timing-file", type=Path, help="write the loop figures here (JSON) before reporting Done")
    p.add_argument("--peer-timeout-s", type=float, default=20.0, help="longest wait for a peer's sample, s")
    p.add_argument("--launcher-pid", type=int, help="die with this launcher (our parent)")
    p.add_argument("--t0-mono-ns", type=int, help="realtime start on CLOCK_MONOTONIC (default: the launcher's)")
    p.add_argument("--initial", type=Path, help="initial state JSON (default: initial.json beside the scenario)")
    a = p.parse_args(argv)
    run_ok = 1 <= len(a.run_id) <= 64 and all(c.isascii() and (c.isalnum() or c in "-_") for c in a.run_id)
    if not run_ok:
        p.error(f"invalid run id {a.run_id!r}: use 1 to 64 characters from A-Z a-z 0-9 - _")
    if not (math.isfinite(a.peer_timeout_s) and 0 <= a.peer_timeout_s <= 86400):
        p.error(f"--peer-timeout-s = {a.peer_timeout_s}: expected a number of seconds from 0 to 86400")
    return a


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    sess = None
    try:
        if args.launcher_pid is not None:
            die_with_launcher(args.launcher_pid)
        cfg = Config(args.scenario)
        global HEARTBEAT_NS
        HEARTBEAT_NS = 10_000_000 if cfg.clock == "realtime" else 100_000_000
        pose, joints = load_initial(cfg, args.initial)
        plant = Plant(cfg, pose, joints)
        wire = Wire(args.run_id, lossless=cfg.clock == "lockstep")
        sess = Session(wire)
        ports = DataPorts(wire)  # every port before Ready (start-up step 4)
        timing = run_plant(cfg, plant, ports, sess, args)
        if args.timing_file is not None:
            args.timing_file.write_text(json.dumps(timing, indent=2) + "\n")
        sess.set(DONE)
        linger(sess)
        return 0
    except PlantError as e:
        if sess is not None:
            try:
                sess.set(FAILED, e.status_error)
                linger_failed(sess, e.status_error)
            except PlantError:
                pass  # best effort: the exit code says how it ended
        print(f"error: plant (python): {e}", file=sys.stderr)
        return e.exit_code
    except Exception as e:  # a bug: still report Failed, then show where
        if sess is not None:
            try:
                sess.set(FAILED, ERR_STAGE)
                linger_failed(sess, ERR_STAGE)
            except Exception:
                pass
        print(f"error: plant (python): unexpected {type(e).__name__}: {e}", file=sys.stderr)
        raise


if __name__ == "__main__":
    sys.exit(main())
