#!/usr/bin/env bash
# The test command: set up the venv, then run the unit tests and the ROS graph tests.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
exec .venv/bin/python -m pytest test -q -rR -p no:cacheprovider "$@"
