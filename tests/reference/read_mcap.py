#!/usr/bin/env python3
"""Reads <dir>/run.mcap with the Python `mcap` package (the format's reference reader) and
decodes every message with `mcap-ros2-support` (the CDR decoder Foxglove's Python tooling
uses), so the file is checked independently of the Rust writer:

- the file opens, the summary section is present, and a full linear read of every record
  succeeds (magic, record framing and CRCs are checked by the reader);
- the metadata record `rcdpr` holds the run id and the protocol version;
- the chunks are compressed as `[record] compression` says (default zstd), the summary
  holds a chunk index per chunk, and a time-window read through the index (random access:
  only the chunks overlapping the window are read) returns exactly the plant ticks of the
  window;
- the data channels of `[record] channels` (default all five), and no other, exist with topic, message encoding `cdr`, a `ros2msg` schema
  named `rcdpr/msg/<Type>` whose first five fields are the header, and channel metadata
  `service`/`type_name`/`protocol`;
- the message counts per channel match the scenario (scenario.toml in <dir>): one
  measurement, truth and estimate per plant tick, one command per LQR tick, one plan per
  feedforward tick (realtime runs: up to 5 % fewer commands and plans, for controller ticks
  skipped while no estimate had arrived); the summary statistics agree with a count of the
  messages read;
- every message decodes with its schema to exactly the bytes it has (the decoded fields'
  sizes add up to the message), with `log_time == t_sim_ns`, `sequence == seq` (low 32
  bits), the protocol version of the metadata, finite pose values, and sequence numbers
  0, 1, 2, ... per channel, except for the estimate channel, whose ticks between estimator
  ticks repeat the last estimate (as the recorder documents); lockstep runs have
  `publish_time == log_time` and zero wall stamps, realtime runs real wall stamps (except
  the estimator's prior the recorder puts on ticks before the first estimate, never sent).

Usage: read_mcap.py <run dir>   (exits non-zero with a message on the first problem)
"""

import math
import sys
import tomllib
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

DATA = {
    "/plant/measurement": "rcdpr::plant::Measurement::v3",
    "/plant/truth": "rcdpr::plant::Truth::v3",
    "/estimator/estimate": "rcdpr::estimator::Estimate::v3",
    "/controller/command": "rcdpr::controller::Command::v3",
    "/controller/plan": "rcdpr::controller::Plan::v3",
}
HEADER = ["seq", "t_sim_ns", "t_wall_send_ns", "protocol", "source"]
SIZES = {"float64": 8, "uint64": 8, "uint32": 4}


def schema_fields(text):
    """(name, type, count) per field line of a ros2msg definition."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ty, name = line.split()[:2]
        count = 1
        if "[" in ty:
            ty, n = ty[:-1].split("[")
            count = int(n)
        out.append((name, ty, count))
    return out


def fail(msg):
    print(f"read_mcap.py: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def expected_counts(scenario):
    rates = scenario.get("rates", {})
    plant_hz = rates.get("plant_hz", 1000.0)
    lqr_every = round(plant_hz / rates.get("lqr_hz", 50.0))
    ff_every = round(plant_hz / rates.get("ff_hz", 2.0))
    if not scenario.get("controller", {}).get("lqr", True):
        ff_every = lqr_every  # feedforward alone re-plans at the LQR rate (§6.3)
    n = round(scenario["run"]["duration_s"] * plant_hz)
    # Plant ticks 0..=n; the controller steps at ticks 0, L, 2L, ... < n.
    return {
        "/plant/measurement": n + 1,
        "/plant/truth": n + 1,
        "/estimator/estimate": n + 1,
        "/controller/command": len(range(0, n, lqr_every)),
        "/controller/plan": len(range(0, n, ff_every)),
    }


def main():
    if len(sys.argv) != 2:
        fail("usage: read_mcap.py <run dir>")
    run_dir = Path(sys.argv[1])
    scenario = tomllib.loads((run_dir / "scenario.toml").read_text())
    path = run_dir / "run.mcap"
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            fail("no summary section")
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        if "rcdpr" not in metadata or not metadata["rcdpr"].get("run_id"):
            fail(f"metadata record 'rcdpr' with run_id missing: {metadata}")
        protocol = metadata["rcdpr"].get("protocol")
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
        record = scenario.get("record", {})
        recorded = ["/" + c for c in record.get("channels", [t[1:] for t in DATA])]
        if sorted(channels) != sorted(recorded):
            fail(f"channels {sorted(channels)}, expected [record] channels {sorted(recorded)}")
        compression = {"zstd": "zstd", "lz4": "lz4", "none": ""}[record.get("compression", "zstd")]
        chunks = summary.chunk_indexes
        if recorded and not chunks:
            fail("no chunk index in the summary")
        for c in chunks:
            if c.compression != compression:
                fail(f"chunk at {c.chunk_start_offset}: compression {c.compression!r}, expected {compression!r}")
        fields = {}
        for topic, type_name in DATA.items():
            if topic not in recorded:
                continue
            c = channels.get(topic)
            if c is None:
                fail(f"channel {topic} missing (have {sorted(channels)})")
            if c.message_encoding != "cdr":
                fail(f"{topic}: message encoding {c.message_encoding!r}, expected 'cdr'")
            s = schemas[c.schema_id]
            short = type_name.split("::")[-2]
            if s.encoding != "ros2msg" or s.name != f"rcdpr/msg/{short}":
                fail(f"{topic}: schema {s.name!r} ({s.encoding}), expected 'rcdpr/msg/{short}' (ros2msg)")
            flds = schema_fields(s.data.decode())
            if [name for name, _, _ in flds[: len(HEADER)]] != HEADER:
                fail(f"{topic}: header fields not first: {flds[:6]}")
            fields[topic] = flds
            md = c.metadata
            if md.get("type_name") != type_name or md.get("protocol") != protocol:
                fail(f"{topic}: channel metadata {md}")
            if not md.get("service", "").endswith(topic):
                fail(f"{topic}: service {md.get('service')!r}")
        realtime = scenario["run"].get("clock", "lockstep") == "realtime"

    counts = {t: 0 for t in channels}
    next_seq = {t: 0 for t in channels}
    sent = {t: False for t in channels}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, obj in reader.iter_decoded_messages(log_time_order=False):
            topic = channel.topic
            size = 4 + sum(SIZES[ty] * n for _, ty, n in fields[topic])
            if len(message.data) != size:
                fail(f"{topic}: message {counts[topic]} has {len(message.data)} bytes, its schema {size}")
            for name, _, n in fields[topic]:
                v = getattr(obj, name)
                if n > 1 and len(v) != n:
                    fail(f"{topic}: {name} has {len(v)} values, schema {n}")
            if message.log_time != obj.t_sim_ns:
                fail(f"{topic}: log_time {message.log_time} != t_sim_ns {obj.t_sim_ns}")
            if message.sequence != obj.seq & 0xFFFFFFFF:
                fail(f"{topic}: sequence {message.sequence} != seq {obj.seq}")
            if str(obj.protocol) != protocol:
                fail(f"{topic}: protocol {obj.protocol} != {protocol}")
            if realtime:
                # The recorder gives ticks before the first estimate the estimator's prior,
                # which was never sent (wall stamp 0); everything else carries its send time.
                prior = topic == "/estimator/estimate" and not sent[topic] and obj.t_wall_send_ns == 0
                if not prior and obj.t_wall_send_ns < 1_600_000_000 * 10**9:
                    fail(f"{topic}: message {counts[topic]}: realtime wall stamp {obj.t_wall_send_ns}")
                if message.publish_time != obj.t_wall_send_ns:
                    fail(f"{topic}: publish_time {message.publish_time} != t_wall_send_ns {obj.t_wall_send_ns}")
                sent[topic] = sent[topic] or not prior
            elif obj.t_wall_send_ns != 0 or message.publish_time != message.log_time:
                fail(f"{topic}: lockstep recording with wall stamp {obj.t_wall_send_ns}")
            if topic == "/plant/measurement" and not all(math.isfinite(x) for x in obj.pose):
                fail(f"{topic}: non-finite pose {list(obj.pose)}")
            if topic != "/estimator/estimate":
                if obj.seq != next_seq[topic]:
                    fail(f"{topic}: seq {obj.seq}, expected {next_seq[topic]}")
                next_seq[topic] += 1
            counts[topic] += 1

    want = {t: n for t, n in expected_counts(scenario).items() if t in recorded}
    for topic, n in want.items():
        got = counts.get(topic, 0)
        # Realtime: the controller skips a tick for which it has no estimate yet (the
        # first one, or under heavy load); the recorder fills every plant tick.
        slack = (n // 20 + 1) if realtime and topic.startswith("/controller/") else 0
        if not (n - slack <= got <= n):
            fail(f"{topic}: {got} messages, expected {n}" + (f" (at least {n - slack} in realtime)" if slack else ""))
    stats = summary.statistics
    if stats is None:
        fail("no statistics record")
    for cid, c in summary.channels.items():
        if stats.channel_message_counts.get(cid, 0) != counts[c.topic]:
            fail(f"{c.topic}: statistics say {stats.channel_message_counts.get(cid)}, read {counts[c.topic]}")
    if stats.message_count != sum(counts.values()):
        fail(f"statistics message_count {stats.message_count} != {sum(counts.values())}")
    # Random access: a window in the middle of the run, read through the chunk index.
    plant_hz = scenario.get("rates", {}).get("plant_hz", 1000.0)
    tick_ns = round(1e9 / plant_hz)
    n = round(scenario["run"]["duration_s"] * plant_hz)
    window = None
    for topic in ("/plant/measurement", "/plant/truth"):
        if topic in recorded and n >= 4:
            k0, k1 = n // 3, n // 3 + max(1, n // 10)
            with open(path, "rb") as f:
                reader = make_reader(f)
                if type(reader).__name__ != "SeekingReader":
                    fail(f"the reader of a seekable file is {type(reader).__name__}, not SeekingReader")
                msgs = reader.iter_messages(topics=[topic], starting_at=k0 * tick_ns, ending_before=k1 * tick_ns)
                got = [m.log_time for _, _, m in msgs]
            if got != [k * tick_ns for k in range(k0, k1)]:
                fail(f"{topic}: window [{k0}, {k1}) ticks read {len(got)} messages through the index")
            window = f"window of {k1 - k0} ticks on {topic} via {len(chunks)} chunk indexes"
            break
    print(
        f"read_mcap.py: OK: {path}: {stats.message_count} messages on {len(channels)} channels "
        + ", ".join(f"{t} {counts[t]}" for t in DATA if t in recorded)
        + f"; chunks {compression or 'uncompressed'}"
        + (f"; {window}" if window else "")
    )


if __name__ == "__main__":
    main()
