# dob_common/dds.py - confine the workspace's DDS participants to loopback (ROS-free).
"""LOCALHOST that binds loopback only: the Fast DDS profile shipped with the workspace.

Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps (Jazzy) discovers same-host
participants only, but adds a UDPv4 transport without an interface allowlist: every node still
binds UDP sockets on ``0.0.0.0`` and on each interface address. :data:`LOOPBACK_PROFILE` (a
participant profile: UDPv4 with the allowlist ``127.0.0.1``, shared memory, no multicast,
unicast discovery to ``127.0.0.1``) binds nothing but loopback; rmw leaves it alone only when
the discovery range is ``SYSTEM_DEFAULT``. :func:`loopback_env` turns an environment that asks
for LOCALHOST into one that gets it that way (the same discovery: this host only).

The scripts (``scripts/lib/ros_env.sh`` ``dob_ros_isolation``), the experiment runner and the
test harness use it. By hand::

    export FASTRTPS_DEFAULT_PROFILES_FILE=$(python3 -m dob_common.dds)
    export FASTDDS_DEFAULT_PROFILES_FILE=$FASTRTPS_DEFAULT_PROFILES_FILE
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
"""

import os

__all__ = ['LOOPBACK_PROFILE', 'loopback_env']

LOOPBACK_PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                'fastdds_loopback.xml')
_FAST_DDS = ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')


def loopback_env(env):
    """Return a copy of ``env`` whose ROS processes bind loopback only if it asks for LOCALHOST.

    Parameters
    ----------
    env : mapping
        A process environment. Changed only where ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is
        ``LOCALHOST`` and the RMW is Fast DDS (``RMW_IMPLEMENTATION`` unset or rmw_fastrtps):
        ``FASTRTPS_DEFAULT_PROFILES_FILE`` and ``FASTDDS_DEFAULT_PROFILES_FILE`` name
        :data:`LOOPBACK_PROFILE` and the range becomes ``SYSTEM_DEFAULT`` (the profile's).

    Returns
    -------
    dict

    """
    out = dict(env)
    if out.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST' or \
            out.get('RMW_IMPLEMENTATION', '') not in _FAST_DDS:
        return out
    out['FASTRTPS_DEFAULT_PROFILES_FILE'] = LOOPBACK_PROFILE
    out['FASTDDS_DEFAULT_PROFILES_FILE'] = LOOPBACK_PROFILE
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    out.pop('ROS_LOCALHOST_ONLY', None)
    return out


if __name__ == '__main__':
    print(LOOPBACK_PROFILE)
