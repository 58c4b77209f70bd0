#!/usr/bin/env bash
# Create/refresh the project venv (.venv) with the pinned requirements and the package itself.
# Idempotent: re-installs only when requirements.txt or setup.py changed, and rebuilds the
# cml_maze_interfaces package (action + messages, cmake/g++) into the venv only when it changed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=.venv/.cml_maze_ros_installed
want=$(cat requirements.txt setup.py | sha256sum | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -r requirements.txt
  .venv/bin/python -m pip install --quiet --no-deps -e .
  echo "$want" > "$stamp"
fi
# the interface package is built with cmake and a C/C++ compiler (Debian's, where missing)
if ! command -v cmake >/dev/null || ! command -v g++ >/dev/null; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && apt-get install -y -qq cmake g++ >/dev/null
  fi
fi
.venv/bin/python scripts/build_interfaces.py
