#!/usr/bin/env bash
# The HTML pages opened in a real browser (issue 29, "pages readable"): Debian's Chromium,
# headless, on the pages of small runs — report.html of a `simulate` and of a realtime
# `launch` (the one with the timing table), sweep.html of a two-axis grid and stress.html —
# at 1280x900 and 800x900. pages_probe.py injects a probe into a copy of each page and
# fails it on a script error or when document.documentElement.scrollWidth exceeds the
# viewport's width (a table or figure wider than the window); it first shows it catches a
# 2000 px wide page and a page whose script throws. Full-page screenshots of every page at
# both widths are kept in target/ci-artifacts/pages/ (and the pages beside them).
# Installs Chromium with apt-get when /usr/bin/chromium is not there (CI runs as root).
# RCDPR_BIN=<binary> uses that binary instead of building the release one.
set -euo pipefail
cd "$(dirname "$0")/../.."
start=$(date +%s)
if [ ! -x /usr/bin/chromium ]; then
  apt-get update
  DEBIAN_FRONTEND=noninteractive apt-get install -y chromium
fi
/usr/bin/chromium --version
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

bin=${RCDPR_BIN:-}
if [ -z "$bin" ]; then
  cargo build --release --locked --bin rcdpr
  bin=target/release/rcdpr
fi
scenario=scenarios/short.toml
quiet() { # <log> <command…>: run it, show its output only when it fails
  local log=$1
  shift
  "$@" >"$log" 2>&1 || { cat "$log"; echo "FAIL: $*"; exit 1; }
}
quiet "$tmp/simulate.log" "$bin" simulate "$scenario" --out "$tmp/simulate"
quiet "$tmp/realtime.log" "$bin" launch "$scenario" --clock realtime --speed 20 --out "$tmp/realtime"
quiet "$tmp/sweep.log" "$bin" sweep "$scenario" --seeds 2 --grid model.noise_scale=0.5,1 \
  --grid rates.lqr_hz=50,100 --out "$tmp/sweep"
quiet "$tmp/stress.log" "$bin" stress "$scenario" --channel estimate --delay-ms 0,10 --seeds 1 --out "$tmp/stress"

shots=target/ci-artifacts/pages
rm -rf "$shots"
mkdir -p "$shots"
cp "$tmp/simulate/report.html" "$shots/report-simulate.html"
cp "$tmp/realtime/report.html" "$shots/report-realtime.html"
cp "$tmp/sweep/sweep.html" "$shots/sweep.html"
cp "$tmp/stress/stress.html" "$shots/stress.html"
status=0
python3 .ci/oracles/pages_probe.py /usr/bin/chromium "$shots" 1280x900,800x900 \
  report-simulate="$shots/report-simulate.html" report-realtime="$shots/report-realtime.html" \
  sweep="$shots/sweep.html" stress="$shots/stress.html" || status=$?
echo "pages_chromium: screenshots in $shots ($(($(date +%s) - start)) s)"
if [ "$status" != 0 ]; then
  echo "pages_chromium: FAILED"
  exit "$status"
fi
echo "pages_chromium: every page fits its window, no script error"
