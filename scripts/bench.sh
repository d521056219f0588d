#!/usr/bin/env bash
# Run every benchmark once, in sequence (each prints medians and side-by-side ratios).
# `scripts/bench.sh graph [ARGS]`: only the graph benchmark, the separate and the composed
# graph side by side (aftdo bench graph --modes separate,composed ARGS).
# DDS stays on loopback with a private domain.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 90) + 5 ))}"
if [ "${1:-}" = graph ]; then
  shift
  exec .venv/bin/aftdo bench graph --modes separate,composed "$@"
fi
for name in plant sim campaign recorder graph; do
  echo "=== aftdo bench $name ==="
  .venv/bin/aftdo bench "$name"
done
