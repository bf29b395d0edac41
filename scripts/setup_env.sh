#!/usr/bin/env bash
# Set up everything this workspace needs, then build it with colcon. Safe to re-run: a second
# run only checks the pins stamp and lets colcon rebuild what changed.
#
# ROS 2 Jazzy comes from (decided by scripts/lib/ros_env.sh, and printed):
#   1. an already sourced Jazzy environment (ROS_DISTRO=jazzy), else
#   2. /opt/ros/jazzy/setup.bash (apt install), else
#   3. the ros-jazzy-* wheels from PyPI, installed into the project venv (.venv).
# The venv always holds the pinned non-ROS Python packages (requirements/pins.txt); with a
# system ROS it is created with --system-site-packages and keeps the system numpy.
#
# Usage: scripts/setup_env.sh [--no-build] [--decide-only]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=lib/ros_env.sh
. "$here/lib/ros_env.sh"
cd "$DOB_ROOT"

build=1
for arg in "$@"; do
  case "$arg" in
    --no-build) build=0 ;;
    --decide-only) dob_choose_ros; exit $? ;;
    *) echo "usage: $0 [--no-build] [--decide-only]" >&2; exit 2 ;;
  esac
done

choice=$(dob_choose_ros)
mode=${choice%% *}
echo "[setup] ROS 2 Jazzy source: $mode (${choice#* })"

# ---- interpreter ----------------------------------------------------------------------------
if [ "$mode" = "wheels" ]; then
  py="${PYTHON:-}"
  if [ -z "$py" ]; then
    for cand in python3 python3.12 python3.11; do
      if "$cand" -c 'import sys; sys.exit(sys.version_info[:2] not in ((3, 11), (3, 12)))' \
          >/dev/null 2>&1; then
        py=$cand; break
      fi
    done
    [ -n "$py" ] || { echo "error: no Python 3.11 or 3.12 found (set PYTHON=...)" >&2; exit 1; }
  fi
else
  # a system ROS is built for the system interpreter
  py="${PYTHON:-/usr/bin/python3}"
  [ "$mode" = "sourced" ] && py="${PYTHON:-$(command -v python3)}"
fi
pyver=$("$py" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
case "$pyver" in
  3.11|3.12) ;;
  *) echo "error: $py is Python $pyver; ROS 2 Jazzy needs Python 3.11 or 3.12" >&2; exit 1 ;;
esac
if ! "$py" -c 'import sysconfig, os, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))'; then
  echo "error: Python.h of $py is missing; install the Python headers (e.g. apt-get install python${pyver}-dev)" >&2
  exit 1
fi
command -v cmake >/dev/null || { echo "error: cmake not found (apt-get install cmake)" >&2; exit 1; }
command -v cc >/dev/null || command -v gcc >/dev/null \
  || { echo "error: no C compiler (apt-get install build-essential)" >&2; exit 1; }

# ---- virtual environment and pinned packages ---------------------------------------------------
pins="$DOB_ROOT/requirements/pins.txt"
stamp_id=$(cat "$pins" "$here/setup_env.sh" | sha256sum | cut -c1-16)
stamp="$DOB_VENV/.dob-setup-$mode-$pyver-$stamp_id"
if [ -f "$stamp" ]; then
  echo "[setup] venv $DOB_VENV is up to date with requirements/pins.txt"
else
  t0=$(date +%s)
  if [ -d "$DOB_VENV" ] && ! "$DOB_VENV/bin/python" -c 'import sys' >/dev/null 2>&1; then
    rm -rf "$DOB_VENV"
  fi
  if [ ! -x "$DOB_VENV/bin/python" ]; then
    echo "[setup] creating venv $DOB_VENV with $py (Python $pyver)"
    if [ "$mode" = "wheels" ]; then
      "$py" -m venv "$DOB_VENV"
    else
      "$py" -m venv --system-site-packages "$DOB_VENV"
    fi
  fi
  req=$(mktemp); con=$(mktemp)
  # scope column: `# wheels` lines only when ROS comes from PyPI
  if [ "$mode" = "wheels" ]; then
    sed -n 's/^\([^#[:space:]][^[:space:]]*\)[[:space:]]*#[[:space:]]*\(all\|wheels\).*/\1/p' "$pins" > "$req"
  else
    sed -n 's/^\([^#[:space:]][^[:space:]]*\)[[:space:]]*#[[:space:]]*all.*/\1/p' "$pins" > "$req"
    # keep the numpy the system ROS was built against (a system without numpy leaves the
    # constraints file empty on purpose: pip then installs the pinned one)
    if "$DOB_VENV/bin/python" -c 'import numpy' 2>/dev/null; then
      "$DOB_VENV/bin/python" -c 'import numpy; print("numpy==" + numpy.__version__)' > "$con"
    fi
  fi
  echo "[setup] installing $(wc -l < "$req") pinned packages (pip, quiet) ..."
  "$DOB_VENV/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip
  "$DOB_VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" -c "$con"
  rm -f "$req" "$con"
  if [ "$mode" = "wheels" ]; then
    # Quirk of the ros-jazzy wheels: their CMake exports hard-code the wheel build machine's
    # Python paths (/opt/python/cp3XX-cp3XX/...). Point them at this venv's interpreter.
    # Wheels without such paths leave nothing to patch (grep status 1); a grep error fails.
    pyinc=$("$DOB_VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
    npinc=$("$DOB_VENV/bin/python" -c 'import numpy; print(numpy.get_include())')
    rc=0
    cmakes=$(grep -rlE '/opt/python/cp3[0-9]+-cp3[0-9]+' --include='*.cmake' "$DOB_VENV/share") \
      || rc=$?
    if [ "$rc" -gt 1 ]; then
      echo "[setup] FAILED: could not search $DOB_VENV/share for the wheels' CMake exports" >&2
      exit 1
    fi
    if [ -n "$cmakes" ]; then
      echo "$cmakes" | xargs -d "\n" sed -i -E \
        -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/lib/python3\.[0-9]+/site-packages/numpy/_core/include#${npinc}#g" \
        -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+#${pyinc}#g"
    fi
    echo "[setup] patched the wheels' CMake exports to $pyinc"
  fi
  rm -f "$DOB_VENV"/.dob-setup-*
  touch "$stamp"
  echo "[setup] packages installed in $(( $(date +%s) - t0 )) s"
fi

# ---- build ---------------------------------------------------------------------------------------
if [ "$build" = 1 ]; then
  (
    set +u
    if [ "$mode" = "system" ]; then . "$DOB_ROS_SETUP"; fi
    . "$DOB_VENV/bin/activate"
    if [ "$mode" = "wheels" ]; then
      export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
      export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
    fi
    set -u
    t0=$(date +%s)
    mkdir -p "$DOB_ROOT/log"
    echo "[setup] colcon build (src/) ..."
    if ! colcon build --base-paths src --parallel-workers 2 \
        --cmake-args -DPython3_EXECUTABLE="$VIRTUAL_ENV/bin/python" -DBUILD_TESTING=OFF \
        --event-handlers console_cohesion- summary+ > "$DOB_ROOT/log/setup_build.log" 2>&1; then
      tail -n 60 "$DOB_ROOT/log/setup_build.log" >&2
      echo "error: colcon build failed; full log: log/setup_build.log" >&2
      exit 1
    fi
    echo "[setup] built in $(( $(date +%s) - t0 )) s; source with: . scripts/env.sh"
  )
fi
