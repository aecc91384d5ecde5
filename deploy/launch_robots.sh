#!/usr/bin/env bash
# Start N robot processes against a router that a sim already listens on.
#   deploy/launch_robots.sh RUN_ID ENDPOINT N [FIRST_ID]
# e.g. deploy/launch_robots.sh r1a2b3c4d tcp/10.0.0.5:7447 4
# The sim prints RUN_ID when started with `ridgelink run ... --external`.
# The ridgelink command: $RIDGELINK if set (may have arguments), else
# `ridgelink` on PATH, else this checkout's .venv/bin/ridgelink.
# Ctrl-C (or SIGTERM) stops every robot started here, by PID.
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 RUN_ID ENDPOINT N [FIRST_ID]" >&2
  exit 2
fi
run=$1 endpoint=$2 n=$3 first=${4:-0}
here=$(cd "$(dirname "$0")/.." && pwd)
if [ -n "${RIDGELINK:-}" ]; then
  ridgelink=$RIDGELINK
elif command -v ridgelink >/dev/null 2>&1; then
  ridgelink=ridgelink
elif [ -x "$here/.venv/bin/ridgelink" ]; then
  ridgelink=$here/.venv/bin/ridgelink
else
  echo "$0: no ridgelink command: put it on PATH, set RIDGELINK, or run make venv in $here" >&2
  exit 2
fi
pids=()
stop() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap stop INT TERM
for ((i = first; i < first + n; i++)); do
  $ridgelink robot --id "$i" --run "$run" --connect "$endpoint" &
  pids+=($!)
done
status=0
for p in "${pids[@]}"; do wait "$p" || status=$?; done
exit $status
