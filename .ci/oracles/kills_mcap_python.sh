#!/usr/bin/env bash
# SIGKILL of each role (plant, estimator, controller) at 0.5, 1 and 2 s of a realtime run,
# and of the launcher itself, done from outside with the built binary; every recording is
# read by the Python `mcap` package, the killed launcher's after `rcdpr recover`
# (tests/reference/kill_roles.py says what is checked; it prints the measured detection and
# exit times). RCDPR_BIN=<binary> uses that binary instead of building the release one.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/venv-mcap
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "mcap>=1.6"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

bin=${RCDPR_BIN:-}
if [ -z "$bin" ]; then
  cargo build --release --locked --bin rcdpr
  bin=target/release/rcdpr
fi
"$venv/bin/python" tests/reference/kill_roles.py "$bin" "$tmp"
