#!/usr/bin/env bash
# Create .venv at the repository root and install aftdo_ros with pinned dependencies.
# Python 3.12 (Jazzy's own Python) when the machine has it, else python3.
set -euo pipefail
cd "$(dirname "$0")/.."

pick_python() {
  if command -v python3.12 >/dev/null 2>&1; then command -v python3.12; return; fi
  local root p
  if command -v pyenv >/dev/null 2>&1; then root=$(pyenv root); else root=${PYENV_ROOT:-$HOME/.pyenv}; fi
  p=$(ls -d "$root"/versions/3.12.*/bin/python3 2>/dev/null | sort -V | tail -n 1 || true)
  if [ -n "$p" ]; then echo "$p"; return; fi
  command -v python3
}

if [ ! -x .venv/bin/python ]; then
  py=$(pick_python)
  echo "setup: creating .venv with $py ($("$py" --version 2>&1))"
  "$py" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r requirements.txt -c constraints.txt
.venv/bin/python -m pip install --quiet --no-deps --no-build-isolation -e .
echo "setup: done ($(.venv/bin/python --version), $(.venv/bin/aftdo --version))"
