#!/usr/bin/env bash
# Regenerates the README's pictures of a shipped scenario: the SVG plot and a screenshot of the
# real Rerun viewer (0.36.3, from the test virtualenv) rendering the run's .rrd under Xvfb with
# Mesa's lavapipe; with --web also one of the web viewer in headless Chromium (WebGL through
# SwiftShader, driven by npm's puppeteer-core). Needs Debian's xvfb and mesa-vulkan-drivers
# (and chromium for --web): apt-get install -y xvfb mesa-vulkan-drivers chromium.
# Usage: bash docs/screenshots.sh [--web]
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/armcheck-target}"
target="$CARGO_TARGET_DIR"
venv="$(bash .ci/setup-readers)"
scenario=p2-2r-ten-points-headroom
out="$(mktemp -d)"
cargo build --release --quiet
"$target/release/armcheck" run "scenarios/$scenario.toml" --out "$out" > /dev/null
cp "$out/$scenario.svg" "docs/$scenario.svg"
display=:77
Xvfb "$display" -screen 0 1600x1000x24 > /dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb 2> /dev/null || true; rm -rf "$out"' EXIT
sleep 2
# The viewer saves a frame after its first layout and exits (status 102 is its normal exit
# after --screenshot-to).
DISPLAY="$display" WGPU_BACKEND=vulkan RERUN_ANALYTICS=false \
  timeout 120 "$venv/bin/rerun" --window-size 1600x1000 \
  --screenshot-to "docs/rerun-$scenario.png" "$out/$scenario.rrd" > /dev/null 2>&1 || true
test -s "docs/rerun-$scenario.png"
echo "docs/$scenario.svg docs/rerun-$scenario.png"
if [ "${1:-}" = "--web" ]; then
  node_dir="$(mktemp -d)"
  (cd "$node_dir" && npm init -y > /dev/null && npm install --silent puppeteer-core@23 > /dev/null)
  RERUN_ANALYTICS=false "$venv/bin/rerun" --serve-web --web-viewer-port 9090 --port 9877 \
    "$out/$scenario.rrd" > /dev/null 2>&1 &
  server=$!
  sleep 6
  NODE_PATH="$node_dir/node_modules" node docs/web_screenshot.js \
    'http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9877%2Fproxy&renderer=webgl' \
    "docs/rerun-web-$scenario.png" 2> /dev/null || true
  kill $server 2> /dev/null || true
  rm -rf "$node_dir"
  test -s "docs/rerun-web-$scenario.png"
  echo "docs/rerun-web-$scenario.png"
fi
