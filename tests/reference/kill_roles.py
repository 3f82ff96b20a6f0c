#!/usr/bin/env python3
"""SIGKILL of each role of a realtime `rcdpr launch`, from outside, and the recordings read by
the Python `mcap` package (the format's reference reader), independently of the Rust code
(issue 20: "run.mcap readable by the Python mcap package up to the fault").

For each of plant, estimator and controller, at 0.5 s, 1 s and 2 s of sim time of
scenarios/short.toml at speed 2 (the sim time is estimated from timeseries.csv's first
block of rows, about 0.5 s of sim, and the wall time since: `wait_for_sim`; the
recording's last stamp says when the kill landed; the exact 0.3, 1 and 2 s kills from
inside the role are tests/faults.rs's): the role's process (a child
of the launcher, found through /proc) gets SIGKILL; the launcher must exit 1 naming the
role and the signal, detect it within 100 ms (metrics.json's fault.detected_mono_ns against
our CLOCK_MONOTONIC at the kill) and exit within 1 s of the detection; run.mcap must be
finished (summary present) and every message must read, up to the kill.

Then the launcher itself gets SIGKILL mid-run (2 s): its roles must be gone within 2 s, `rcdpr
recover` must make a finished run.mcap (the original kept as run.mcap.partial) that reads
completely, and the next launch must succeed with no clean-up.

Usage: kill_roles.py <rcdpr binary> <scratch dir>   (exits non-zero on the first problem)
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from mcap.reader import make_reader

SHORT = "scenarios/short.toml"
# The launches started here: stopped on a failure, so none outlives the check.
STARTED = []


def fail(msg):
    print(f"kill_roles.py: {msg}", file=sys.stderr)
    for proc in STARTED:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    sys.exit(1)


def children_of(pid):
    """(pid, argv) of the live children of `pid`."""
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            stat = (p / "stat").read_text()
            argv = (p / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z" and int(fields[1]) == pid:
            out.append((int(p.name), [a.decode() for a in argv if a]))
    return out


def alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def rows(path):
    try:
        with open(path, "rb") as f:
            return max(f.read().count(b"\n") - 1, 0)
    except OSError:
        return 0


def start(binary, out, run_id, extra=()):
    out.mkdir(parents=True, exist_ok=True)
    log = open(out.parent / f"{out.name}.log", "w+")
    cmd = [binary, "launch", SHORT, "--clock", "realtime", "--speed", "2", "--run-id", run_id,
           "--out", str(out), *extra]
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    STARTED.append(proc)
    return proc, log


def wait_for_sim(proc, out, sim_s, speed=2.0, deadline_s=60):
    """Waits until the run has reached `sim_s` of sim time; returns the estimate then.

    timeseries.csv's rows show up in blocks (about 0.5 s of sim each), so the sim time is
    the first block's last row plus the wall time since it appeared × the speed (the run is
    paced by the wall clock): a lower bound, off by the block's write latency only."""
    t = time.monotonic()
    first = None
    while True:
        now = time.monotonic()
        n = rows(out / "timeseries.csv")
        if first is None and n > 0:
            first = (now, n / 100)
        if first is not None:
            est = first[1] + (now - first[0]) * speed
            if est >= sim_s:
                return est
        if proc.poll() is not None:
            fail(f"the launch ended before {sim_s} s of sim (exit {proc.returncode})")
        if now - t > deadline_s:
            fail(f"no {sim_s} s of sim within {deadline_s} s")
        time.sleep(0.001)


def read_mcap(path, what):
    """Messages per topic and the last log time (s) of a finished file, read completely."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            fail(f"{what}: no summary")
        counts, last = {}, 0
        for _schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            last = max(last, message.log_time)
        if summary.statistics.message_count != sum(counts.values()):
            fail(f"{what}: the statistics count {summary.statistics.message_count}, read {sum(counts.values())}")
    return counts, last * 1e-9


def kill_role(binary, scratch, role, at_s):
    name = f"{role}-{at_s}"
    out = scratch / name
    proc, log = start(binary, out, f"kr{os.getpid()}-{role}-{int(at_s * 10)}")
    sim_at_kill = wait_for_sim(proc, out, at_s)
    pids = [p for p, argv in children_of(proc.pid) if len(argv) > 1 and argv[1] == role]
    if len(pids) != 1:
        log.seek(0)
        fail(f"{name}: no {role} process of the launch: {children_of(proc.pid)}\n{log.read()}")
    killed = time.monotonic_ns()
    os.kill(pids[0], signal.SIGKILL)
    rc = proc.wait(timeout=30)
    exited = time.monotonic_ns()
    log.seek(0)
    text = log.read()
    if rc != 1:
        fail(f"{name}: exit code {rc}, expected 1\n{text}")
    if f"the {role} (pid {pids[0]}) was killed by signal 9 (SIGKILL)" not in text:
        fail(f"{name}: the launcher does not name the role and the signal\n{text}")
    fault = json.loads((out / "metrics.json").read_text())["fault"]
    if fault["process"] != role or fault["kind"] != "killed by signal":
        fail(f"{name}: fault object {fault}")
    detection = (fault["detected_mono_ns"] - killed) * 1e-9
    exit_after = (exited - fault["detected_mono_ns"]) * 1e-9
    if not 0 <= detection <= 0.1:
        fail(f"{name}: detected {detection * 1e3:.1f} ms after the kill (bound 100 ms)")
    if exit_after > 1.0:
        fail(f"{name}: the launcher exited {exit_after:.3f} s after the detection (bound 1 s)")
    counts, last = read_mcap(out / "run.mcap", name)
    if counts.get("/plant/truth", 0) < at_s * 1000 or last < at_s - 0.2:
        fail(f"{name}: run.mcap does not reach the kill: {counts}, last {last:.3f} s")
    return sim_at_kill, detection, exit_after, sum(counts.values()), last


def kill_launcher(binary, scratch):
    out = scratch / "launcher"
    proc, log = start(binary, out, f"kl{os.getpid()}")
    wait_for_sim(proc, out, 2.0)
    roles = [p for p, _ in children_of(proc.pid)]
    if len(roles) != 3:
        fail(f"launcher: expected its three roles, found {children_of(proc.pid)}")
    killed = time.monotonic()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    while any(alive(p) for p in roles) and time.monotonic() - killed < 2:
        time.sleep(0.001)
    left = [p for p in roles if alive(p)]
    if left:
        fail(f"launcher: its roles {left} outlive it by 2 s")
    gone = time.monotonic() - killed
    r = subprocess.run([binary, "recover", str(out)], capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"launcher: rcdpr recover failed\n{r.stdout}{r.stderr}")
    if not (out / "run.mcap.partial").is_file():
        fail("launcher: the original run.mcap is not kept as run.mcap.partial")
    counts, last = read_mcap(out / "run.mcap", "the recovered recording")
    # A chunk holds 1 MiB of messages (≈ 0.85 s of this scenario): what was not in a whole
    # chunk at the kill may be lost, the chunks before are not.
    if counts.get("/plant/truth", 0) < 500:
        fail(f"launcher: the recovered recording holds too little: {counts}")
    csv = (out / "timeseries.csv").read_bytes()
    if not csv.endswith(b"\n"):
        fail("launcher: timeseries.csv has a torn last line after recover")
    again = subprocess.run(
        [binary, "launch", SHORT, "--set", "run.duration_s=2", "--set", "failure[0].at_s=1",
         "--out", str(scratch / "again")],
        capture_output=True, text=True)
    if again.returncode != 0:
        fail(f"the launch after a killed launcher failed\n{again.stderr}")
    return gone, sum(counts.values()), last, r.stdout


def main():
    if len(sys.argv) != 3:
        fail(__doc__)
    binary, scratch = sys.argv[1], Path(sys.argv[2])
    print("| role killed | at (sim s, estimated) | detection | launcher exit after detection | messages read | last stamp |")
    print("|---|---:|---:|---:|---:|---:|")
    for role in ["plant", "estimator", "controller"]:
        for at_s in [0.5, 1.0, 2.0]:
            sim, det, ex, n, last = kill_role(binary, scratch, role, at_s)
            print(f"| {role} | {sim:.2f} | {det * 1e3:.1f} ms | {ex * 1e3:.1f} ms | {n} | {last:.3f} s |")
    gone, n, last, report = kill_launcher(binary, scratch)
    print(f"\nkill -9 of the launcher at 2 s: its roles gone {gone * 1e3:.1f} ms later; "
          f"rcdpr recover kept {n} messages up to {last:.3f} s (read by the Python mcap package):")
    print(report, end="")
    print("the next launch succeeded with no clean-up")


if __name__ == "__main__":
    main()
