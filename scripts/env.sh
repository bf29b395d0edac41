# shellcheck shell=bash
# Source me (after scripts/setup_env.sh): `. scripts/env.sh`
# Puts ROS 2 Jazzy (system or wheels), the project venv and the built workspace on this shell.
# ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE stay as you set them (ROS's defaults: domain 0,
# SUBNET), so every shell you source this in sees the same nodes, on this machine and others.
_dob_env_here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=lib/ros_env.sh
. "$_dob_env_here/lib/ros_env.sh"
dob_activate
unset _dob_env_here
