#!/usr/bin/env bash
# The MCAP recording read by an independent reader: the Python `mcap` package (the format's
# reference implementation) opens run.mcap of `rcdpr simulate` and of a multi-process
# `rcdpr launch` on the short scenario and checks channels, schemas, message counts, the
# chunks' compression (zstd by default; lz4 and a subset of channels below), a time-window
# read through the chunk index, and that every message decodes with the ROS 2 CDR decoder
# of `mcap-ros2-support` (tests/reference/read_mcap.py). Installs its tools in a venv.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/venv-mcap
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "mcap>=1.6" "mcap-ros2-support>=0.5"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

cargo build --release --locked --bin rcdpr
bin=target/release/rcdpr
"$bin" simulate scenarios/short.toml --out "$tmp/simulate" >/dev/null
"$venv/bin/python" tests/reference/read_mcap.py "$tmp/simulate"
"$bin" launch scenarios/short.toml --out "$tmp/launch" >/dev/null
"$venv/bin/python" tests/reference/read_mcap.py "$tmp/launch"
"$bin" launch scenarios/short.toml --clock realtime --speed 5 --out "$tmp/realtime" >/dev/null
"$venv/bin/python" tests/reference/read_mcap.py "$tmp/realtime"
"$bin" simulate scenarios/short.toml --out "$tmp/lz4" --set record.compression=lz4 >/dev/null
"$venv/bin/python" tests/reference/read_mcap.py "$tmp/lz4"
"$bin" launch scenarios/short.toml --out "$tmp/subset" \
  --set 'record.channels=["plant/measurement", "controller/command"]' >/dev/null
"$venv/bin/python" tests/reference/read_mcap.py "$tmp/subset"
