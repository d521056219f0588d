#!/usr/bin/env bash
# Create .venv at the repository root and install aftdo_ros with pinned dependencies.
# Python 3.12 (Jazzy's own Python) when the machine has it, else python3.
set -euo pipefail
cd "$(dirname "$0")/.."

pick_python() {
  # pyenv's 3.12 first (a bare python3.12 may be a pyenv shim that refuses to run),
  # then any python3.12 that runs, then python3.
  local root p
  if command -v pyenv >/dev/null 2>&1; then root=$(pyenv root); else root=${PYENV_ROOT:-$HOME/.pyenv}; fi
  for p in $(ls -d "$root"/versions/3.12.*/bin/python3 2>/dev/null | sort -rV) python3.12 python3; do
    if "$p" -c 'import sys, venv; assert sys.version_info >= (3, 10)' >/dev/null 2>&1; then
      command -v "$p"; return
    fi
  done
  echo "setup: no Python >= 3.10 with venv found" >&2
  return 1
}

if [ ! -x .venv/bin/python ]; then
  py=$(pick_python)
  echo "setup: creating .venv with $py ($("$py" --version 2>&1))"
  "$py" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r requirements.txt -r requirements-dev.txt -c constraints.txt
.venv/bin/python -m pip install --quiet --no-deps --no-build-isolation -e .
# tf2_msgs (live /tf) has no pip wheel: built from vendor/tf2_msgs when missing
bash scripts/build_tf2_msgs.sh
# Optional third bag reader for the tests: Foxglove's TypeScript stack (npm).
if command -v npm >/dev/null 2>&1; then
  npm ci --prefix test/js --no-audit --no-fund --loglevel=error >/dev/null \
    || echo "setup: warning: npm ci in test/js failed; the Foxglove reader test will be skipped" >&2
fi
echo "setup: done ($(.venv/bin/python --version), $(.venv/bin/aftdo --version))"
