# shellcheck shell=bash
# Source this file (bash) to work inside the project's environment:
#   . tools/env.sh
# It puts the venv and the colcon install tree on the paths and sets the
# loopback-only DDS settings and the pinned BLAS kernels. Values you exported
# before are kept. It works in scripts run with `set -euo pipefail` too.
#
# ROS domain: one per checkout, the same in every shell (derived from the
# checkout's path, 120-219), so nodes started by hand in several terminals see
# each other. Export ROS_DOMAIN_ID before sourcing to choose another (the same
# number in two checkouts shares one graph).
_gaze_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$_gaze_root/install/setup.bash" ]; then
  echo "tools/env.sh: no install tree; run tools/setup first" >&2
  unset _gaze_root
  # shellcheck disable=SC2317  # the exit is reached when the file is run instead of sourced
  return 1 2>/dev/null || exit 1
fi
export PATH="$_gaze_root/bin:$_gaze_root/.venv/bin:$PATH"
export VIRTUAL_ENV="$_gaze_root/.venv"
# colcon's setup script adds install/ to AMENT_PREFIX_PATH, PYTHONPATH and
# LD_LIBRARY_PATH; the venv root is the prefix of the ROS wheels themselves.
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:-$_gaze_root/.venv}"
# colcon's scripts read unset variables and use unchecked commands: source them
# with the caller's -u and -e off, then restore the caller's options.
_gaze_flags=$-
set +eu
# shellcheck disable=SC1091
COLCON_TRACE='' . "$_gaze_root/install/setup.bash"
case $_gaze_flags in *e*) set -e ;; esac
case $_gaze_flags in *u*) set -u ;; esac
unset _gaze_flags
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-SUBNET}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_gaze_root/src/gaze_common/gaze_common/config/fastdds_localhost.xml}"
export FASTDDS_DEFAULT_PROFILES_FILE="${FASTDDS_DEFAULT_PROFILES_FILE:-$FASTRTPS_DEFAULT_PROFILES_FILE}"
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  ROS_DOMAIN_ID=$(( 120 + $(printf '%s' "$_gaze_root" | cksum | cut -d' ' -f1) % 100 ))
  _gaze_domain_from="this checkout's own"
else
  _gaze_domain_from="from your environment"
fi
export ROS_DOMAIN_ID
export GAZE_ROOT="$_gaze_root"
# The CPU-dependent numerics pinned (BLAS kernels; gaze_common/numerics.py), so that
# machines that differ only in them run the same trial. Values you exported are kept.
if _gaze_pins=$("$_gaze_root/.venv/bin/python" -m gaze_common.numerics --exports); then
  eval "$_gaze_pins"
else
  echo "tools/env.sh: could not read the numerics pins (gaze_common.numerics); trials may differ across CPUs" >&2
fi
unset _gaze_pins
if [ -z "${GAZE_QUIET:-}" ]; then
  echo "tools/env.sh: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ($_gaze_domain_from; export ROS_DOMAIN_ID=N before sourcing to choose another)" >&2
fi
unset _gaze_root _gaze_domain_from
