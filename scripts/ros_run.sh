#!/usr/bin/env bash
# Start an installed executable of this workspace like `ros2 run`:
#   scripts/ros_run.sh <package> <executable> [args ...]   e.g. ... --ros-args --params-file f.yaml
# Uses `ros2 run` when the ros2 command exists (apt install of ROS 2), otherwise runs the very
# same installed executable install/<package>/lib/<package>/<executable> with the same arguments.
# The process is exec'd, so its PID is this script's PID and SIGINT/SIGTERM reach the node
# directly (`ros2 run` does not forward signals: stop it through its process group).
# Under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST it binds loopback only (dob_loopback_profile).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=lib/ros_env.sh
. "$here/lib/ros_env.sh"
if [ $# -lt 2 ]; then
  echo "usage: $0 <package> <executable> [args ...]" >&2
  exit 2
fi
dob_activate
dob_loopback_profile          # a LOCALHOST asked for binds loopback only
pkg=$1; exe=$2; shift 2
if [ "${DOB_NO_ROS2_CLI:-0}" != "1" ] && command -v ros2 >/dev/null 2>&1; then
  exec ros2 run "$pkg" "$exe" "$@"
fi
prefix=$(python -c 'import sys
from ament_index_python.packages import get_package_prefix
print(get_package_prefix(sys.argv[1]))' "$pkg" 2>/dev/null) || {
  echo "error: package '$pkg' not found; did scripts/setup_env.sh build the workspace?" >&2
  exit 1
}
path="$prefix/lib/$pkg/$exe"
[ -x "$path" ] || { echo "error: no executable '$exe' in $prefix/lib/$pkg" >&2; exit 1; }
exec "$path" "$@"
