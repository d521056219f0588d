#!/usr/bin/env bash
# Run the whole test suite in .venv with DDS kept on loopback and a private domain.
# Extra arguments go to pytest. pytest's exit 5 (no tests collected) is a failure here.
# First the numba disk cache is filled (scripts/warm_numba.py, a few seconds once it is
# warm), so the test processes and their graphs' node processes load the kernels instead
# of all compiling them at once; AFTDO_TEST_WARM=0 skips that.
# Workers: AFTDO_TEST_WORKERS (default 1: this process) pytest-xdist processes: the graph
# tests one after the other on one worker, each other test file on one worker (its module
# fixtures run once), realtime-marked tests alone (test/conftest.py, README "Tests").
set -uo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 90) + 5 ))}"
export MPLBACKEND=Agg
if [ -d test/js/node_modules/@mcap/core ]; then
  export AFTDO_FOXGLOVE_NODE_MODULES="${AFTDO_FOXGLOVE_NODE_MODULES:-$PWD/test/js/node_modules}"
fi
if [ "${AFTDO_TEST_WARM:-1}" != 0 ]; then
  .venv/bin/python scripts/warm_numba.py || exit 1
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
