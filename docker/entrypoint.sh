#!/usr/bin/env bash
# Source ROS, refresh the overlay when /ros2_ws is a mounted checkout, then run the command.
set -eo pipefail
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
cd /ros2_ws
# A mounted workspace may lack install/ or be newer than it; make setup is a no-op otherwise.
make --no-print-directory setup >/tmp/eco-setup.log 2>&1 || { cat /tmp/eco-setup.log; exit 1; }
# shellcheck disable=SC1091
source tools/eco_env.sh
exec "$@"
