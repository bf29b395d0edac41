# shellcheck shell=bash
# Shared environment logic of the workspace scripts. Source it; it defines functions only.
#
#   dob_choose_ros     print the ROS source this machine should use and why:
#                      "sourced <why>" | "system <setup.bash> <why>" | "wheels <why>"
#   dob_activate       put the chosen ROS, the project venv and the built workspace on the
#                      environment of the calling shell (after scripts/setup_env.sh has run)
#   dob_share PKG      print the installed share directory of package PKG (after dob_activate)
#   dob_ros_isolation  LOCALHOST discovery bound to loopback (dob_loopback_profile) and a
#                      ROS_DOMAIN_ID of this process unless one is
#                      set: for tests and benchmarks only (run_tests.sh); the experiment runner
#                      sets its own per run. dob_activate leaves both variables as they are, so
#                      a user's shells share ROS's defaults (domain 0, SUBNET) or what they chose.
#   dob_loopback_profile  a LOCALHOST of this process bound to loopback (ros_run.sh, isolation)
#
# Inputs (environment): ROS_DISTRO (a sourced ROS), DOB_ROS_SETUP (default
# /opt/ros/jazzy/setup.bash), DOB_VENV (default <workspace>/.venv), DOB_FORCE_WHEELS=1 (ignore
# any system ROS and use the PyPI wheels).

DOB_ROOT="${DOB_ROOT:-$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)}"
DOB_VENV="${DOB_VENV:-$DOB_ROOT/.venv}"
DOB_ROS_SETUP="${DOB_ROS_SETUP:-/opt/ros/jazzy/setup.bash}"

dob_choose_ros() {
  if [ "${DOB_FORCE_WHEELS:-0}" = "1" ]; then
    echo "wheels DOB_FORCE_WHEELS=1 was given"
    return 0
  fi
  if [ -n "${ROS_DISTRO:-}" ]; then
    if [ "$ROS_DISTRO" = "jazzy" ]; then
      echo "sourced a ROS 2 Jazzy environment is already sourced (ROS_DISTRO=jazzy)"
      return 0
    fi
    echo "error: a ROS 2 '$ROS_DISTRO' environment is sourced; this workspace needs Jazzy." \
         "Open a shell without it (or source Jazzy)." >&2
    return 1
  fi
  if [ -f "$DOB_ROS_SETUP" ]; then
    echo "system $DOB_ROS_SETUP found $DOB_ROS_SETUP (apt install of ROS 2 Jazzy)"
    return 0
  fi
  echo "wheels no sourced ROS and no $DOB_ROS_SETUP: ROS 2 Jazzy from the PyPI wheels"
}

dob_ros_isolation() {
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  unset ROS_LOCALHOST_ONLY
  dob_loopback_profile
  if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    # a domain per test run (1..100) so concurrent test runs on one machine do not see each other
    export ROS_DOMAIN_ID=$(( ($$ % 100) + 1 ))
  fi
}

dob_loopback_profile() {
  # LOCALHOST bound to 127.0.0.1 only: with Fast DDS, the workspace's profile
  # (src/dob_common/dob_common/fastdds_loopback.xml) and the range SYSTEM_DEFAULT, because under
  # LOCALHOST rmw_fastrtps adds a UDP transport that binds 0.0.0.0 and every interface address
  # (same logic as dob_common.dds.loopback_env). Other RMWs, DOB_DDS_LOOPBACK=0: left as they are.
  if [ "${DOB_DDS_LOOPBACK:-1}" = "0" ]; then return 0; fi
  [ "${ROS_AUTOMATIC_DISCOVERY_RANGE:-}" = "LOCALHOST" ] || return 0
  case "${RMW_IMPLEMENTATION:-}" in
    ""|rmw_fastrtps_cpp|rmw_fastrtps_dynamic_cpp) ;;
    *) return 0 ;;
  esac
  export FASTRTPS_DEFAULT_PROFILES_FILE="$DOB_ROOT/src/dob_common/dob_common/fastdds_loopback.xml"
  export FASTDDS_DEFAULT_PROFILES_FILE="$FASTRTPS_DEFAULT_PROFILES_FILE"
  export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
}

dob_share() {
  python -c 'import sys
from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
try:
    print(get_package_share_directory(sys.argv[1]))
except PackageNotFoundError as err:
    sys.exit(f"error: {err} (is the workspace built? scripts/setup_env.sh)")' "$1"
}

_dob_source() {
  # source a setup file that may read unset variables, keeping the caller's `set -u` state
  local had_u=0
  case $- in *u*) had_u=1 ;; esac
  set +u
  # shellcheck disable=SC1090
  . "$1"
  if [ "$had_u" = 1 ]; then set -u; fi
}

dob_activate() {
  local choice mode
  choice=$(dob_choose_ros) || return 1
  mode=${choice%% *}
  if [ ! -x "$DOB_VENV/bin/python" ]; then
    echo "error: $DOB_VENV does not exist; run scripts/setup_env.sh first" >&2
    return 1
  fi
  if [ "$mode" = "system" ]; then
    _dob_source "$DOB_ROS_SETUP"
  fi
  _dob_source "$DOB_VENV/bin/activate"
  if [ "$mode" = "wheels" ]; then
    export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
    export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  fi
  if [ -f "$DOB_ROOT/install/setup.bash" ]; then
    _dob_source "$DOB_ROOT/install/setup.bash"
  fi
}
