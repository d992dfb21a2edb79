#!/usr/bin/env bash
# A screenshot of TensorBoard's scalars page for a run directory, in headless Chromium (Debian's
# package, installed here if missing): what docs/tensorboard/quickstart_scalars.png shows.
#   bash scripts/tensorboard-screenshot.sh runs/quickstart OUT.png [TAG_REGEX]
set -euo pipefail
logdir=${1:?usage: $0 LOGDIR OUT.png [TAG_REGEX]}
out=${2:?usage: $0 LOGDIR OUT.png [TAG_REGEX]}
tags=${3:-eval/return\$}
command -v tensorboard > /dev/null || pip install -q tensorboard==2.20.0
command -v chromium > /dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium > /dev/null
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
tensorboard --logdir "$logdir" --port "$port" --host 127.0.0.1 > /dev/null 2>&1 &
tb=$!
profile=$(mktemp -d)
trap 'kill $tb 2> /dev/null; rm -rf "$profile"' EXIT
# Until TensorBoard answers with at least one run.
for _ in $(seq 60); do
    runs=$(curl -sf "http://127.0.0.1:$port/data/runs" || true)
    [[ $runs == \[\"* ]] && break
    sleep 1
done
[[ $runs == \[\"* ]] || { echo "tensorboard-screenshot: TensorBoard found no runs in $logdir" >&2; exit 1; }
sleep 3
filter=$(python3 -c 'import sys, urllib.parse; print(urllib.parse.quote(sys.argv[1], safe=""))' "$tags")
# The flags keep Chromium off the network this machine does not have (env/machines/rust.md).
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run --disable-background-networking \
    --disable-component-update --disable-sync --user-data-dir="$profile" --window-size=1600,1200 \
    --virtual-time-budget=25000 --screenshot="$out" \
    "http://127.0.0.1:$port/?darkMode=false#scalars&tagFilter=$filter" 2> /dev/null
echo "$out: TensorBoard's scalars of $logdir (runs: $runs)"
