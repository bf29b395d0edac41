# shellcheck shell=bash
# Source me (after scripts/setup_env.sh): `. scripts/env.sh`
# Puts ROS 2 Jazzy (system or wheels), the project venv and the built workspace on this shell,
# with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of its own unless one is set.
_dob_env_here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=lib/ros_env.sh
. "$_dob_env_here/lib/ros_env.sh"
dob_activate
unset _dob_env_here
