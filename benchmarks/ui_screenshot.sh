#!/usr/bin/env bash
# A screenshot of an experiment's runs page in the MLflow UI, as `harness ui` prints it (chart
# view), taken by headless Chromium. Usage:
#     benchmarks/ui_screenshot.sh EXPERIMENT OUT.png [PORT]
# e.g. benchmarks/ui_screenshot.sh power-check-hopper-ppo docs/images/mlflow-ui.png
set -euo pipefail
experiment=$1
out=$2
port=${3:-5079}
chromium=$(command -v chromium || command -v chromium-browser || command -v google-chrome)
log=$(mktemp)
setsid .venv/bin/harness ui --port "$port" >"$log" 2>&1 &
ui=$!
trap 'kill -- -"$ui" 2>/dev/null || true; rm -f "$log"' EXIT INT TERM
for _ in $(seq 1 120); do
    curl -s -o /dev/null "http://127.0.0.1:$port/" && break
    sleep 2
done
url=$(sed -n "s|^    $experiment: ||p" "$log")
test -n "$url" || { echo "no experiment $experiment in the store (harness ui printed:)"; cat "$log"; exit 2; }
# the charts fetch their metrics after the page loads: a long virtual-time budget lets them draw
"$chromium" --headless=new --no-sandbox --disable-gpu --disable-dev-shm-usage --hide-scrollbars \
    --window-size=1800,900 --virtual-time-budget=120000 --run-all-compositor-stages-before-draw \
    --screenshot="$out" "$url"
