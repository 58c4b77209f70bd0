#!/usr/bin/env bash
# The main job: set up the venv, then run the four-node ROS 2 graph on a generated
# paper-class maze until the policy h -> k -> t -> h is complete.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((RANDOM % 100 + 1))}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
state=$(mktemp -d)
trap 'rm -rf "$state"' EXIT
.venv/bin/cml-maze solve --seed "${MAZE_SEED:-0}" | tail -n 6
echo "--- the same maze through the ROS 2 node graph (ROS_DOMAIN_ID=$ROS_DOMAIN_ID) ---"
.venv/bin/launcher --exit-on-complete --timeout 120 \
  -p "maze_seed:=${MAZE_SEED:-0}" -p "state_dir:=$state" "$@"
