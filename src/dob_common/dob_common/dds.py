# dob_common/dds.py - confine the workspace's DDS participants to loopback (ROS-free).
"""Loopback-only DDS sockets: the Fast DDS profile shipped with the workspace (opt-in).

Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps (Jazzy) discovers same-host
participants only, but adds a UDPv4 transport without an interface allowlist: every node still
binds UDP sockets on ``0.0.0.0`` and on each interface address, whatever a profile says.
:data:`LOOPBACK_PROFILE` (a participant profile: UDPv4 with the allowlist ``127.0.0.1``, shared
memory, no multicast, unicast discovery to ``127.0.0.1``) binds nothing but loopback; rmw leaves
it alone only when the discovery range is ``SYSTEM_DEFAULT``. The workspace's scripts, runner
and tests run with LOCALHOST, as ROS users expect; with ``DOB_DDS_LOOPBACK=1``
:func:`loopback_env` (and ``dob_ros_isolation`` of the scripts) swaps that LOCALHOST for the
profile: the same discovery (this host only), no socket outside loopback. By hand::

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
    """Return a copy of ``env`` whose ROS processes bind loopback only, if it asks for that.

    Parameters
    ----------
    env : mapping
        A process environment. Changed only where ``DOB_DDS_LOOPBACK`` is ``1``,
        ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is ``LOCALHOST`` and the RMW is Fast DDS
        (``RMW_IMPLEMENTATION`` unset or rmw_fastrtps):
        ``FASTRTPS_DEFAULT_PROFILES_FILE`` and ``FASTDDS_DEFAULT_PROFILES_FILE`` name
        :data:`LOOPBACK_PROFILE` and the range becomes ``SYSTEM_DEFAULT`` (the profile's).

    Returns
    -------
    dict

    """
    out = dict(env)
    if out.get('DOB_DDS_LOOPBACK') != '1' or \
            out.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST' or \
            out.get('RMW_IMPLEMENTATION', '') not in _FAST_DDS:
        return out
    out['FASTRTPS_DEFAULT_PROFILES_FILE'] = LOOPBACK_PROFILE
    out['FASTDDS_DEFAULT_PROFILES_FILE'] = LOOPBACK_PROFILE
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    out.pop('ROS_LOCALHOST_ONLY', None)
    return out


if __name__ == '__main__':
    print(LOOPBACK_PROFILE)
