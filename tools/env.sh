# shellcheck shell=bash
# Source this file (bash) to work inside the project's environment:
#   . tools/env.sh
# It puts the venv and the colcon install tree on the paths and sets the
# loopback-only DDS settings. Values you exported before are kept.
_gaze_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$_gaze_root/install/setup.bash" ]; then
  echo "tools/env.sh: no install tree; run tools/setup first" >&2
  # shellcheck disable=SC2317  # the exit is reached when the file is run instead of sourced
  return 1 2>/dev/null || exit 1
fi
export PATH="$_gaze_root/bin:$_gaze_root/.venv/bin:$PATH"
export VIRTUAL_ENV="$_gaze_root/.venv"
# colcon's setup script adds install/ to AMENT_PREFIX_PATH, PYTHONPATH and
# LD_LIBRARY_PATH; the venv root is the prefix of the ROS wheels themselves.
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:-$_gaze_root/.venv}"
# shellcheck disable=SC1091
COLCON_TRACE='' . "$_gaze_root/install/setup.bash"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_gaze_root/src/gaze_common/gaze_common/config/fastdds_localhost.xml}"
export FASTDDS_DEFAULT_PROFILES_FILE="${FASTDDS_DEFAULT_PROFILES_FILE:-$FASTRTPS_DEFAULT_PROFILES_FILE}"
# A domain of its own per user shell, unless one was chosen.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 101 ))}"
export GAZE_ROOT="$_gaze_root"
unset _gaze_root
