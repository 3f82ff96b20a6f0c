#!/usr/bin/env bash
# The lossless floor of the paper run's recording (see mcap_floor.py): records the paper
# scenario (`rcdpr simulate`, all five channels, zstd chunks) and prints per channel what
# each compression gives. Installs numpy, zstandard and mcap in target/venv-mcap.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/venv-mcap
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "mcap>=1.6" zstandard numpy
cargo build --release --locked --bin rcdpr
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
target/release/rcdpr simulate scenarios/paper.toml --out "$tmp" "$@" >/dev/null
ls -l "$tmp/run.mcap"
"$venv/bin/python" bridge/benches/mcap_floor.py "$tmp/run.mcap"
