#!/usr/bin/env python3
"""How the Python plant (examples/python_plant/plant.py) ends when something is wrong, as
the contract says (bridge/README.md, "Start-up", "Heartbeat and shut-down"): each case runs
it as a process, watches its status on the wire and checks its exit code, its message and
its last status (`Failed` with the contract's error code).

Usage: python_plant_faults.py SCENARIO INITIAL_JSON   (a resolved scenario and its initial
state, e.g. from an `rcdpr launch` output directory)

- bad input: a negative mass → exit 2, the key named, no node created;
- protocol: a peer announcing protocol version 4 → exit 3, both versions named, status
  `Failed` error 1;
- peer timeout: no launcher (`--peer-timeout-s 1`) → exit 4 within a few seconds, status
  `Failed` error 2;
- SIGTERM while waiting for the start → exit 130, status `Failed` error 5.
"""
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PLANT_DIR = HERE.parent.parent / "examples" / "python_plant"
sys.path.insert(0, str(PLANT_DIR))
import plant as P  # noqa: E402  (its wire types and ports)


def fail(msg: str) -> None:
    print(f"python plant faults: FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


class Watch:
    """A peer of the run: listens to the plant's status, can announce a hello."""

    def __init__(self, run: str):
        self.wire = P.Wire(run, lossless=True)
        self.status = P.Sub(self.wire.control("plant/status", P.Status, 2), P.Status)
        self.hello = P.Pub(self.wire.control("control/hello", P.Hello, 8), P.Hello)
        self.last = None
        self.hello_as = None  # (protocol, role): re-announced on every poll

    def poll(self):
        for s in self.status.drain():
            self.last = s
        if self.hello_as is not None:
            # Again and again, as a peer does on seeing a new hello (start-up step 3): a
            # subscriber that connected after a send gets history only at the next one.
            self.announce(*self.hello_as)
        return self.last

    def announce(self, protocol: int, role: int) -> None:
        h = P.Hello(magic=P.HELLO_MAGIC, role=role, pid=os.getpid())
        h.header.protocol, h.header.source = protocol, role
        P.ipc("send sample", self.hello.name, self.hello.pub.send_copy, h)
        self.hello.notifier.notify()


def start(scenario: Path, run: str, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(PLANT_DIR / "plant.py"), "plant", str(scenario), "--run-id", run, *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(p: subprocess.Popen, timeout: float, watch: Watch | None = None):
    """Waits for the exit (polling the status meanwhile); returns (code, stderr, seconds)."""
    t0 = time.monotonic()
    while p.poll() is None:
        if time.monotonic() - t0 > timeout:
            p.kill()
            fail(f"the plant did not exit within {timeout} s")
        if watch is not None:
            watch.poll()
        time.sleep(0.02)
    if watch is not None:
        time.sleep(0.05)
        watch.poll()
    return p.returncode, p.stderr.read(), time.monotonic() - t0


def expect(case: str, code: int, err: str, want_code: int, words, watch: Watch | None, want_error: int | None):
    if code != want_code:
        fail(f"{case}: exit code {code}, expected {want_code}; stderr: {err.strip()}")
    for w in words:
        if w not in err:
            fail(f"{case}: the message does not name {w!r}: {err.strip()}")
    if want_error is not None:
        s = watch.last
        if s is None or s.state != P.FAILED or s.error != want_error:
            got = "no status" if s is None else f"state {s.state}, error {s.error}"
            fail(f"{case}: last status {got}, expected Failed (5) with error {want_error}")
    print(f"{case}: exit {code}, {err.strip().splitlines()[-1]}")


def main() -> None:
    scenario, initial = Path(sys.argv[1]), Path(sys.argv[2])
    tag = f"pf{os.getpid()}"
    with tempfile.TemporaryDirectory() as tmp:
        # Bad input: the resolved scenario with a negative end-effector mass.
        text = scenario.read_text()
        bad = Path(tmp) / "scenario.toml"
        body = text.index("[model.body]")
        bad.write_text(text[:body] + text[body:].replace("mass_kg = 0.5", "mass_kg = -0.5", 1))
        (Path(tmp) / "initial.json").write_text(initial.read_text())
        code, err, _ = finish(start(bad, f"{tag}-bad"), 30)
        expect("bad input", code, err, 2, ["model.body.mass_kg", "-0.5"], None, None)

    # A peer of another protocol version.
    run = f"{tag}-proto"
    watch = Watch(run)
    watch.hello_as = (4, P.ROLE_CODES["estimator"])
    code, err, _ = finish(start(scenario, run, "--initial", str(initial)), 30, watch)
    expect("protocol", code, err, 3, ["protocol version 4", "version 3", "estimator"], watch, P.ERR_PROTOCOL)

    # No launcher: the wait for Running times out.
    run = f"{tag}-timeout"
    watch = Watch(run)
    code, err, took = finish(start(scenario, run, "--initial", str(initial), "--peer-timeout-s", "1"), 30, watch)
    expect("peer timeout", code, err, 4, ["timed out", "Running"], watch, P.ERR_PEER_TIMEOUT)
    if took > 10:
        fail(f"peer timeout: exited {took:.1f} s after start with a 1 s timeout")

    # SIGTERM while waiting for the start.
    run = f"{tag}-term"
    watch = Watch(run)
    p = start(scenario, run, "--initial", str(initial))
    t0 = time.monotonic()
    while (watch.poll() is None or watch.last.state != P.READY) and time.monotonic() - t0 < 30:
        time.sleep(0.02)
    if watch.last is None or watch.last.state != P.READY:
        p.kill()
        fail("SIGTERM: the plant never reported Ready")
    p.send_signal(signal.SIGTERM)
    code, err, took = finish(p, 10, watch)
    expect("SIGTERM", code, err, 130, ["SIGTERM"], watch, P.ERR_TERMINATED)
    if took > 2:
        fail(f"SIGTERM: exited {took:.1f} s after the signal")


if __name__ == "__main__":
    main()
