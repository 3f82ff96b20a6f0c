"""The live view (`rcdpr launch --live`) read by an independent client of the Foxglove
WebSocket protocol: Python's `websockets` speaking `foxglove.sdk.v1`, run.mcap read by the
Python `mcap` package. Called by live_foxglove.sh with the rcdpr binary and a scratch
directory.

1. A realtime launch of the short scenario with `--live 127.0.0.1:0` and three clients:
   - a reader, connected before the run starts: checks `serverInfo` (the `time`
     capability, the run id), the advertisements against run.mcap's channels and schemas
     (topic, `cdr`, `ros2msg`, the schema text), subscribes to every channel, counts the
     messages per channel against the decimation and compares every one byte for byte with
     the same stamp's message in run.mcap; decodes a measurement from the advertised
     schema and compares it field by field; checks the sim-time broadcasts and the JSON
     status channel;
   - a stalled client (a 4 KiB socket receive buffer) that subscribes to everything and
     then reads nothing for 2 s, and a slow one that reads nothing for 5 s (more than the
     SDK's 1024 queued messages): what each gets is the reader's messages in order, less
     the oldest its queue dropped;
   - a late client connecting mid-run, which must receive every data channel.
   The run must complete.
   And a run serving every sample of the 1 kHz channels to a client that reads nothing for
   5 s: its queue drops the oldest (counted), the run completes, and what it gets is
   run.mcap's messages in order.
2. The same run without `--live`: the stage roles' realtime statistics (deadline misses,
   jitter p99) side by side with run 1's, printed (a loaded machine's noise is large, so
   they are shown, not asserted).
3. Cost: the same run with `--live` and one reader; the recorder thread's CPU time (from
   /proc, schedstat) with and without `--live`, and the SDK's own threads', printed.
"""

import asyncio
import json
import os
import re
import socket
import struct
import subprocess
import sys
import time

import websockets
from mcap.reader import make_reader

BIN = sys.argv[1]
TMP = sys.argv[2]
SCENARIO = "scenarios/short.toml"
DURATION_S = 8.0
RUN_SETS = [
    "--clock", "realtime", "--speed", "1",
    "--set", f"run.duration_s={DURATION_S}", "--set", "failure[0].at_s=4",
]
EVERY = {"plant/measurement": 10, "plant/truth": 10, "estimator/estimate": 10,
         "controller/command": 1, "controller/plan": 1}
SUBPROTOCOL = "foxglove.sdk.v1"
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print(f"FAIL: {what}", flush=True)


def start_launch(out, live, extra=()):
    args = [BIN, "launch", SCENARIO, "--out", out, *RUN_SETS, *extra]
    if live:
        args += ["--live", "127.0.0.1:0"]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_address(proc):
    """The `live: ws://…` line of the launcher's stderr (the rest is kept for the end)."""
    lines = []
    while True:
        line = proc.stderr.readline()
        if not line:
            raise SystemExit("the launcher ended before serving: " + "".join(lines))
        lines.append(line)
        m = re.match(r"live: (ws://\S+)", line)
        if m:
            return m.group(1), lines


class CpuWatch:
    """Polls /proc/<pid>/task/*: the run time (schedstat, ns) of each thread by name,
    keeping the last value seen of each (a thread that exits keeps its last figure)."""

    def __init__(self, pid):
        self.pid = pid
        self.by_tid = {}

    def poll(self):
        base = f"/proc/{self.pid}/task"
        try:
            tids = os.listdir(base)
        except OSError:
            return
        for tid in tids:
            try:
                with open(f"{base}/{tid}/comm") as f:
                    name = f.read().strip()
                with open(f"{base}/{tid}/schedstat") as f:
                    ns = int(f.read().split()[0])
            except OSError:
                continue
            self.by_tid[tid] = (name, ns)

    def seconds(self, prefix):
        return sum(ns for name, ns in self.by_tid.values() if name.startswith(prefix)) * 1e-9


async def watch_cpu(proc, cpu):
    while proc.poll() is None:
        cpu.poll()
        await asyncio.sleep(0.02)


async def finish(proc, lines):
    loop = asyncio.get_running_loop()
    out, err = await loop.run_in_executor(None, proc.communicate)
    return proc.returncode, out, "".join(lines) + err


class Client:
    """One protocol client: the server's info, advertisements and what it received."""

    def __init__(self, url, name, rcvbuf=None):
        self.url, self.name, self.rcvbuf = url, name, rcvbuf
        self.info = None
        self.channels = {}  # id -> advertisement
        self.subs = {}  # subscription id -> channel id
        self.got = {}  # topic -> [(log_time, payload)]
        self.times = []
        self.first_after_stall = None
        self.ws = None

    async def connect(self):
        sock = None
        if self.rcvbuf:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.rcvbuf)
            host, port = self.url.removeprefix("ws://").rsplit(":", 1)
            sock.connect((host, int(port)))
        self.ws = await websockets.connect(
            self.url, subprotocols=[SUBPROTOCOL], max_size=None, max_queue=4 if self.rcvbuf else 1024,
            sock=sock, open_timeout=10)
        check(self.ws.subprotocol == SUBPROTOCOL, f"{self.name}: negotiated {self.ws.subprotocol}")
        # serverInfo, then the advertisement of every channel.
        while self.info is None or len(self.channels) < 6:
            self.handle(await asyncio.wait_for(self.ws.recv(), 10))
        subs = [{"id": i + 1, "channelId": cid} for i, cid in enumerate(sorted(self.channels))]
        self.subs = {s["id"]: s["channelId"] for s in subs}
        await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def handle(self, msg):
        if isinstance(msg, str):
            m = json.loads(msg)
            if m["op"] == "serverInfo":
                self.info = m
            elif m["op"] == "advertise":
                for c in m["channels"]:
                    self.channels[c["id"]] = c
            return
        op = msg[0]
        if op == 1:
            sub, log_time = struct.unpack_from("<IQ", msg, 1)
            topic = self.channels[self.subs[sub]]["topic"]
            self.got.setdefault(topic, []).append((log_time, bytes(msg[13:])))
        elif op == 2:
            self.times.append(struct.unpack_from("<Q", msg, 1)[0])

    async def read(self, stall_at=None, stall_s=0.0):
        """Reads until the server closes; with `stall_at`, stops reading for `stall_s`
        once that many messages have come."""
        n = 0
        try:
            async for msg in self.ws:
                self.handle(msg)
                n += 1
                if stall_at is not None and n == stall_at:
                    await asyncio.sleep(stall_s)
                    stall_at = None
                    self.first_after_stall = n
        except websockets.ConnectionClosed:
            pass

    def count(self, topic):
        return len(self.got.get(topic, []))


def ros2msg_fields(schema):
    """(name, struct code, count) of each field of one of our ros2msg definitions."""
    fields = []
    for line in schema.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ty, name = line.split()
        m = re.fullmatch(r"(float64|uint64|uint32)(?:\[(\d+)\])?", ty)
        assert m, f"unexpected type in the schema: {ty}"
        code = {"float64": "d", "uint64": "Q", "uint32": "I"}[m.group(1)]
        fields.append((name, code, int(m.group(2) or 1)))
    return fields


def decode_cdr(schema, payload):
    """A message of a plain little-endian CDR encapsulation (00 01 00 00): every field of
    the contract is naturally aligned, so the body is the fields in order."""
    assert payload[:4] == b"\x00\x01\x00\x00", payload[:4]
    off, out = 4, {}
    for name, code, n in ros2msg_fields(schema):
        size = struct.calcsize("<" + code)
        # CDR aligns each primitive to its size, counted from after the encapsulation.
        off += (-(off - 4)) % size
        vals = struct.unpack_from(f"<{n}{code}", payload, off)
        off += n * size
        out[name] = vals if n > 1 else vals[0]
    assert off == len(payload), (off, len(payload))
    return out


def read_mcap(path):
    channels, msgs = {}, {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            channels[channel.topic] = (channel, schema)
            msgs.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return channels, msgs


def realtime_stats(metrics_path):
    """Per stage role: deadline misses, jitter p99 and max, ticks (from metrics.json)."""
    with open(metrics_path) as f:
        timing = json.load(f)["timing"]

    def find(v):
        if isinstance(v, dict):
            if "deadline_misses" in v and "jitter_p99_s" in v:
                return v
            for x in v.values():
                r = find(x)
                if r:
                    return r
        return None

    out = {}
    for role in ("plant", "estimator", "controller"):
        s = find(timing.get(role)) or {}
        out[role] = {k: s.get(k) for k in ("ticks", "deadline_misses", "jitter_p99_s", "jitter_max_s")}
    return out


async def live_run():
    out = f"{TMP}/live"
    proc = start_launch(out, live=True)
    url, lines = wait_address(proc)
    print(f"live run serving at {url}", flush=True)
    cpu = CpuWatch(proc.pid)
    watcher = asyncio.create_task(watch_cpu(proc, cpu))
    reader, stalled = Client(url, "reader"), Client(url, "stalled", rcvbuf=4096)
    await reader.connect()
    await stalled.connect()
    r_task = asyncio.create_task(reader.read())
    s_task = asyncio.create_task(stalled.read(stall_at=50, stall_s=2.0))
    # The late client: once the reader has seen half the run.
    while not reader.got.get("/plant/truth") or reader.got["/plant/truth"][-1][0] < DURATION_S / 2 * 1e9:
        if proc.poll() is not None:
            break
        await asyncio.sleep(0.05)
    late = Client(url, "late")
    late_task = None
    if proc.poll() is None:
        await late.connect()
        late_task = asyncio.create_task(late.read())
    code, stdout, stderr = await finish(proc, lines)
    await asyncio.gather(r_task, s_task, *([late_task] if late_task else []))
    await watcher
    check(code == 0, f"the live run completes (exit {code}): {stderr[-2000:]}")
    return out, reader, stalled, late


def in_order_less_dropped(client, reference, what):
    """Checks that what `client` got of each data channel is `reference`'s messages (by
    topic: [(log time, bytes)]) in order, less some (the oldest its queue dropped);
    returns how many it lacks."""
    lost = 0
    for c in EVERY:
        mine, all_ = client.got.get("/" + c, []), reference.get("/" + c, [])
        it = iter(all_)
        check(all(m in it for m in mine), f"/{c}: the {client.name} client's messages are {what}, in order")
        lost += len([m for m in all_ if mine and mine[0][0] <= m[0] <= mine[-1][0]]) - len(mine)
    return lost


def check_live(out, reader, stalled, late):
    channels, msgs = read_mcap(f"{out}/run.mcap")
    info = reader.info
    check("time" in info.get("capabilities", []), f"serverInfo advertises time: {info}")
    with open(f"{out}/metrics.json") as f:
        run_id = json.load(f)["timing"]["run_id"]
    check(info.get("metadata", {}).get("run_id") == run_id, f"serverInfo carries the run id {run_id}: {info}")
    by_topic = {c["topic"]: c for c in reader.channels.values()}
    for topic, (ch, schema) in channels.items():
        if not topic.startswith(("/plant/", "/estimator/", "/controller/")):
            continue
        adv = by_topic.get(topic)
        check(adv is not None, f"{topic} is advertised")
        if adv is None:
            continue
        check(adv["encoding"] == ch.message_encoding == "cdr", f"{topic}: encoding {adv['encoding']}")
        check(adv.get("schemaEncoding") == schema.encoding == "ros2msg", f"{topic}: schema encoding")
        check(adv["schemaName"] == schema.name, f"{topic}: schema name {adv['schemaName']} vs {schema.name}")
        check(adv["schema"] == schema.data.decode(), f"{topic}: schema text as in run.mcap")
    status = by_topic.get("/rcdpr/status")
    check(status is not None and status["encoding"] == "json" and status.get("schemaEncoding") == "jsonschema",
          f"/rcdpr/status is advertised as json with a jsonschema: {status}")

    print("\nper channel: run.mcap, expected live (every n-th from the first received), received")
    for short, every in EVERY.items():
        topic = "/" + short
        rec = msgs[topic]
        got = reader.got.get(topic, [])
        check(len(got) > 0, f"{topic}: the reader received messages")
        if not got:
            continue
        index = {t: i for i, (t, _) in enumerate(rec)}
        first = index.get(got[0][0])
        check(first is not None, f"{topic}: the first live stamp {got[0][0]} is in run.mcap")
        if first is None:
            continue
        # The feed counts every sample the recording gets: the i-th is served if i % every == 0.
        # Up to the last one received: what was still queued when the server closed at the
        # end of the run is not counted (shown as "not delivered").
        expected = [rec[i] for i in range(first, len(rec)) if i % every == 0]
        served = [m for m in expected if m[0] <= got[-1][0]]
        print(f"  {topic:24} {len(rec):6} {len(expected):6} {len(got):6}  (every {every}; "
              f"from t = {got[0][0] * 1e-9:.3f} s; {len(expected) - len(served)} not delivered at the close)")
        check(got == served, f"{topic}: the live messages are run.mcap's every {every}th, byte for byte "
                             f"({len(got)} received, {len(served)} expected)")
        check(len(expected) - len(served) <= 5, f"{topic}: at most a few messages undelivered at the close")

    # One measurement decoded from the advertised schema, field by field against run.mcap.
    t, payload = reader.got["/plant/measurement"][len(reader.got["/plant/measurement"]) // 2]
    schema = by_topic["/plant/measurement"]["schema"]
    live_msg = decode_cdr(schema, payload)
    mcap_payload = dict(msgs["/plant/measurement"])[t]
    mcap_msg = decode_cdr(channels["/plant/measurement"][1].data.decode(), mcap_payload)
    check(live_msg == mcap_msg, "a decoded measurement equals run.mcap's of the same stamp")
    check(live_msg["t_sim_ns"] == t, f"its header stamp {live_msg['t_sim_ns']} is its log time {t}")
    print(f"\nmeasurement at t = {t * 1e-9:.3f} s: pose {live_msg['pose']} (run.mcap: {mcap_msg['pose']})")

    check(len(reader.times) > DURATION_S * 10, f"sim-time broadcasts: {len(reader.times)}")
    check(reader.times == sorted(reader.times), "the sim time never goes back")
    if reader.times:
        print(f"sim-time broadcasts: {len(reader.times)}, last {reader.times[-1] * 1e-9:.3f} s")
    statuses = [json.loads(p) for _, p in reader.got.get("/rcdpr/status", [])]
    phases = sorted({s["phase"] for s in statuses})
    check("running" in phases, f"the status channel said running: {phases}")
    if statuses:
        print(f"status messages: {len(statuses)}, phases {phases}; last: {json.dumps(statuses[-1])[:300]}")

    total = sum(reader.count("/" + c) for c in EVERY)
    lost = in_order_less_dropped(stalled, reader.got, "the reader's")
    print(f"stalled client (2 s without reading): {sum(stalled.count('/' + c) for c in EVERY)} data messages "
          f"of the reader's {total}; {lost} dropped from its queue")
    check(stalled.count("/plant/truth") > 0, "the stalled client received data")
    late_counts = {c: late.count("/" + c) for c in EVERY}
    print(f"late client (connected at t ≈ {DURATION_S / 2} s): {late_counts}")
    check(all(n > 0 for n in late_counts.values()), f"the late client received every data channel: {late_counts}")


async def drops_run():
    """Every sample of the 1 kHz channels served (`[live] every = 1`: about 3000 messages
    a second) to one client that reads nothing for 5 s: more than the loopback socket's
    buffers and the SDK's 1024-message queue hold, so its queue drops the oldest. The run
    completes; what the client gets is run.mcap's messages in order, less the dropped."""
    scenario = f"{TMP}/every1.toml"
    with open(SCENARIO) as f:
        text = f.read()
    with open(scenario, "w") as f:
        f.write(text + '\n[live]\nevery = { "plant/measurement" = 1, "plant/truth" = 1, "estimator/estimate" = 1 }\n')
    out = f"{TMP}/drops"
    proc = subprocess.Popen([BIN, "launch", scenario, "--out", out, *RUN_SETS, "--live", "127.0.0.1:0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url, lines = wait_address(proc)
    slow = Client(url, "slow", rcvbuf=4096)
    await slow.connect()
    task = asyncio.create_task(slow.read(stall_at=50, stall_s=5.0))
    code, _, stderr = await finish(proc, lines)
    await task
    check(code == 0, f"the run with a client stalled for 5 s completes (exit {code}): {stderr[-2000:]}")
    if code != 0:
        return out
    _, msgs = read_mcap(f"{out}/run.mcap")
    lost = in_order_less_dropped(slow, msgs, "run.mcap's")
    got = sum(slow.count("/" + c) for c in EVERY)
    print(f"\nslow client (every sample, 5 s without reading): {got} data messages, {lost} dropped from its "
          f"queue (the oldest), the run completed")
    return out


async def plain_run(name, live):
    """A run with `--live` and one reader, or without `--live`: its recorder CPU."""
    out = f"{TMP}/{name}"
    proc = start_launch(out, live=live)
    lines = []
    reader = None
    if live:
        url, lines = wait_address(proc)
        reader = Client(url, "reader")
        await reader.connect()
    cpu = CpuWatch(proc.pid)
    watcher = asyncio.create_task(watch_cpu(proc, cpu))
    r_task = asyncio.create_task(reader.read()) if reader else None
    code, _, stderr = await finish(proc, lines)
    if r_task:
        await r_task
    await watcher
    check(code == 0, f"the {name} run completes (exit {code}): {stderr[-2000:]}")
    return out, cpu, reader


def print_stats(rows):
    print(f"\n{'':28}" + "".join(f"{name:>22}" for name, _ in rows))
    for role in ("plant", "estimator", "controller"):
        for k in ("deadline_misses", "jitter_p99_s", "jitter_max_s"):
            cells = []
            for _, stats in rows:
                v = stats[role][k]
                cells.append(f"{v:>22}" if not isinstance(v, float) else f"{v * 1e6:>19.1f} µs")
            print(f"{role + ' ' + k:28}" + "".join(cells))


async def main():
    out, reader, stalled, late = await live_run()
    if not failures:
        check_live(out, reader, stalled, late)
    drops_out = await drops_run()
    base_out, base_cpu, _ = await plain_run("no-live", live=False)
    one_out, one_cpu, one_reader = await plain_run("live-one-client", live=True)
    print("\nrealtime statistics (speed 1):")
    print_stats([("live + 3 clients", realtime_stats(f"{out}/metrics.json")),
                 ("no --live", realtime_stats(f"{base_out}/metrics.json")),
                 ("live + 1 client", realtime_stats(f"{one_out}/metrics.json")),
                 ("every=1, 5 s stall", realtime_stats(f"{drops_out}/metrics.json"))])
    print(f"\nCPU time over the {DURATION_S:.0f} s run (schedstat), s:")
    print(f"{'thread':28}{'no --live':>14}{'--live, 1 client':>18}")
    for label, prefix in (("recorder", "recorder"), ("mcap-writer", "mcap-writer"),
                          ("foxglove (tokio workers)", "tokio-rt")):
        print(f"{label:28}{base_cpu.seconds(prefix):>14.3f}{one_cpu.seconds(prefix):>18.3f}")
    n = sum(one_reader.count("/" + c) for c in EVERY) if one_reader else 0
    print(f"(the client received {n} data messages)")
    if failures:
        print(f"\n{len(failures)} check(s) failed")
        sys.exit(1)
    print("\nlive view: every check passed")


asyncio.run(main())
