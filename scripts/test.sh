#!/usr/bin/env bash
# Run the whole test suite in .venv with DDS kept on loopback and a private domain.
# Extra arguments go to pytest. pytest's exit 5 (no tests collected) is a failure here.
# Workers: AFTDO_TEST_WORKERS (default 1: this process) pytest-xdist processes, each test
# file on one worker (its module fixtures run once), realtime-marked tests alone
# (test/conftest.py). Two workers are opt-in: in a fresh clone they were slower than one
# (README "Tests").
set -uo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 90) + 5 ))}"
export MPLBACKEND=Agg
if [ -d test/js/node_modules/@mcap/core ]; then
  export AFTDO_FOXGLOVE_NODE_MODULES="${AFTDO_FOXGLOVE_NODE_MODULES:-$PWD/test/js/node_modules}"
fi
workers="${AFTDO_TEST_WORKERS:-1}"
xdist=()
if [ "$workers" -gt 1 ]; then
  xdist=(-n "$workers" --dist loadfile --no-loadscope-reorder)
fi
.venv/bin/python -m pytest "${xdist[@]}" "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
  echo "test.sh: pytest collected no tests (exit 5): treating as failure" >&2
  exit 1
fi
exit "$rc"
