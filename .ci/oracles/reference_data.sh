#!/usr/bin/env bash
# Regenerate each committed oracle reference with its tool (filterpy, scipy — each script
# installs them in its own venv) and compare it with the committed copy the Rust tests use.
set -euo pipefail
cd "$(dirname "$0")/../.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

check() { # <generator script> <reference file written next to it> [KEY=BOUND round-off keys]
  local gen=$1 ref=$2
  shift 2
  cp "$ref" "$tmp/committed.json"
  python3 "$gen"
  cp "$ref" "$tmp/regenerated.json"
  cp "$tmp/committed.json" "$ref"   # leave the tree as committed
  python3 .ci/oracles/compare_json.py "$tmp/committed.json" "$tmp/regenerated.json" 1e-9 "$@"
}

check estimator/tests/reference/gen_imm_reference.py estimator/tests/reference/imm_reference.json
# The DARE's relative residual is round-off (1e-16..1e-14): bounded, not matched.
check controller/tests/reference/gen_dare_reference.py controller/tests/reference/dare_reference.json residual=1e-12
