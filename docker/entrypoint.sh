#!/usr/bin/env bash
# The image's entry point, on both bases: refresh the overlay when /ros2_ws is a mounted
# checkout, source the workspace (tools/eco_env.sh sources /opt/ros/jazzy first where the
# base has it), then run the command.
set -eo pipefail
cd /ros2_ws
# A mounted workspace may lack install/ or be newer than it; make setup is a no-op otherwise.
if ! make --no-print-directory setup >/tmp/eco-setup.log 2>&1; then
  tail -20 /tmp/eco-setup.log >&2
  echo "eco-entrypoint: make setup failed in /ros2_ws (the last lines are above)" >&2
  exit 1
fi
# shellcheck disable=SC1091
source tools/eco_env.sh
exec "$@"
