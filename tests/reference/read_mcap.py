#!/usr/bin/env python3
"""Reads <dir>/run.mcap with the Python `mcap` package (the format's reference reader) and
checks that it is a valid recording of the run in <dir>, independently of the Rust writer:

- the file opens, the summary section is present, and a full linear read of every record
  succeeds (magic, record framing and CRCs are checked by the reader);
- the metadata record `rcdpr` holds the run id and the protocol version;
- the five data channels exist with topic, message encoding `json`, a `jsonschema` schema
  named by the contract's type name, and channel metadata `service`/`type_name`/`protocol`;
- the message counts per channel match the scenario (scenario.toml in <dir>): one
  measurement, truth and estimate per plant tick, one command per LQR tick, one plan per
  feedforward tick (realtime runs: up to 5 % fewer commands and plans, for controller ticks
  skipped while no estimate had arrived); the summary statistics agree with a count of the
  messages read;
- every message decodes as JSON with the header fields first, `log_time == t_sim_ns`,
  `sequence == seq` (low 32 bits) and sequence numbers 0, 1, 2, ... per channel, except for
  the estimate channel, whose ticks between estimator ticks repeat the last estimate (as
  the recorder documents); and the first messages of each channel validate against the
  channel's JSON Schema (`jsonschema` package).

Usage: read_mcap.py <run dir>   (exits non-zero with a message on the first problem)
"""

import json
import sys
import tomllib
from pathlib import Path

import jsonschema
from mcap.reader import make_reader

DATA = {
    "/plant/measurement": "rcdpr::plant::Measurement::v1",
    "/plant/truth": "rcdpr::plant::Truth::v1",
    "/estimator/estimate": "rcdpr::estimator::Estimate::v1",
    "/controller/command": "rcdpr::controller::Command::v1",
    "/controller/plan": "rcdpr::controller::Plan::v1",
}
HEADER = ["seq", "t_sim_ns", "t_wall_send_ns", "protocol", "source"]
VALIDATE_FIRST = 50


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
        for topic, type_name in DATA.items():
            c = channels.get(topic)
            if c is None:
                fail(f"channel {topic} missing (have {sorted(channels)})")
            if c.message_encoding != "json":
                fail(f"{topic}: message encoding {c.message_encoding!r}, expected 'json'")
            s = schemas[c.schema_id]
            if s.encoding != "jsonschema" or s.name != type_name:
                fail(f"{topic}: schema {s.name!r} ({s.encoding}), expected {type_name!r} (jsonschema)")
            md = c.metadata
            if md.get("type_name") != type_name or md.get("protocol") != protocol:
                fail(f"{topic}: channel metadata {md}")
            if not md.get("service", "").endswith(topic):
                fail(f"{topic}: service {md.get('service')!r}")

        counts = {t: 0 for t in channels}
        next_seq = {t: 0 for t in channels}
        validators = {}
        for t, c in channels.items():
            validators[t] = jsonschema.Draft202012Validator(json.loads(schemas[c.schema_id].data))
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            topic = channel.topic
            try:
                obj = json.loads(message.data)
            except ValueError as e:
                fail(f"{topic}: message {counts[topic]} is not JSON: {e}")
            if list(obj)[: len(HEADER)] != HEADER:
                fail(f"{topic}: header fields not first: {list(obj)[:6]}")
            if message.log_time != obj["t_sim_ns"]:
                fail(f"{topic}: log_time {message.log_time} != t_sim_ns {obj['t_sim_ns']}")
            if message.sequence != obj["seq"] & 0xFFFFFFFF:
                fail(f"{topic}: sequence {message.sequence} != seq {obj['seq']}")
            if topic != "/estimator/estimate":
                if obj["seq"] != next_seq[topic]:
                    fail(f"{topic}: seq {obj['seq']}, expected {next_seq[topic]}")
                next_seq[topic] += 1
            if counts[topic] < VALIDATE_FIRST:
                errors = list(validators[topic].iter_errors(obj))
                if errors:
                    fail(f"{topic}: message {counts[topic]} violates its schema: {errors[0].message}")
            counts[topic] += 1

    want = expected_counts(scenario)
    realtime = scenario["run"].get("clock", "lockstep") == "realtime"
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
    print(
        f"read_mcap.py: OK: {path}: {stats.message_count} messages on {len(channels)} channels "
        + ", ".join(f"{t} {counts[t]}" for t in DATA)
    )


if __name__ == "__main__":
    main()
