#!/usr/bin/env bash
# The live view (`rcdpr launch --live`, issue 29) read by an independent Foxglove WebSocket
# client: Python's `websockets` speaking `foxglove.sdk.v1`, run.mcap read by the Python
# `mcap` package (.ci/oracles/live_foxglove.py says what it checks): the advertisements are
# run.mcap's channels, every live message is run.mcap's of the same stamp byte for byte at
# the configured decimation, a client stalled for 2 s does not stop the run, a client
# connecting mid-run gets every channel, a client stalled 5 s while every sample is served
# loses the oldest (its queue's) and the run completes; prints the stage roles' realtime statistics and
# the recorder thread's CPU time with and without `--live`. Installs its tools in a venv.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/venv-live
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "websockets>=13" "mcap>=1.6"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

cargo build --release --locked --bin rcdpr
"$venv/bin/python" .ci/oracles/live_foxglove.py target/release/rcdpr "$tmp"
