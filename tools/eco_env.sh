# shellcheck shell=bash
# Source this to use the workspace: venv, colcon overlay, and the ament index of the ROS wheels.
# The wheels install share/ (messages, ament index) under the venv prefix but set no
# AMENT_PREFIX_PATH, so the venv prefix is appended after the overlay.
_eco_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# colcon's and ROS's generated scripts reference unset variables; relax nounset while sourcing.
case $- in *u*) _eco_nounset=1; set +u ;; *) _eco_nounset=0 ;; esac
# A system ROS (the ros:jazzy image) comes first; the venv then sees it through
# --system-site-packages.
if [ -f /opt/ros/jazzy/setup.bash ] && [ -z "${ROS_DISTRO:-}" ]; then
  # shellcheck disable=SC1091
  source /opt/ros/jazzy/setup.bash
fi
# shellcheck disable=SC1091
source "${ECO_VENV:-$_eco_root/.venv}/bin/activate"
# shellcheck disable=SC1091
source "$_eco_root/install/setup.bash"
[ "$_eco_nounset" = 1 ] && set -u
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV" ;;
esac
for _eco_lib in "$_eco_root"/install/*/lib/*/; do
  case "$_eco_lib" in *python3*) continue ;; esac
  case ":$PATH:" in *":${_eco_lib%/}:"*) ;; *) PATH="${_eco_lib%/}:$PATH" ;; esac
done
export PATH ECO_WS="$_eco_root"
unset _eco_root _eco_lib _eco_nounset
