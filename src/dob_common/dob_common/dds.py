# dob_common/dds.py - confine the workspace's DDS participants to loopback (ROS-free).
"""Loopback-only DDS sockets: the Fast DDS profile shipped with the workspace.

Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps (Jazzy) discovers same-host
participants only, but adds a UDPv4 transport without an interface allowlist: every node still
binds UDP sockets on ``0.0.0.0`` and on each interface address, whatever a profile says.
:data:`LOOPBACK_PROFILE` (a participant profile: UDPv4 with the allowlist ``127.0.0.1``, shared
memory, no multicast, unicast discovery to ``127.0.0.1``) binds nothing but loopback; rmw leaves
it alone only when the discovery range is ``SYSTEM_DEFAULT``. :func:`loopback_env` swaps an
environment's LOCALHOST for the profile: the same discovery (this host only, the same reach as
rmw's LOCALHOST: see ``docs/testing.md``), no socket outside loopback; its participants and
plain LOCALHOST ones meet. The scripts (``dob_ros_isolation``, ``ros_run.sh``), the experiment
runner and the test harness use it; ``DOB_DDS_LOOPBACK=0`` leaves rmw's LOCALHOST as it is.
By hand::

    export FASTRTPS_DEFAULT_PROFILES_FILE=$(python3 -m dob_common.dds)
    export FASTDDS_DEFAULT_PROFILES_FILE=$FASTRTPS_DEFAULT_PROFILES_FILE
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
"""

import os

__all__ = ['LOOPBACK_PROFILE', 'discovery_range', 'loopback_env']

LOOPBACK_PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                'fastdds_loopback.xml')
_FAST_DDS = ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')
_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def _ours(path):
    """Return True where ``path`` is the shipped profile (the source or an installed copy)."""
    return bool(path) and os.path.basename(path) == 'fastdds_loopback.xml' and \
        os.path.dirname(path).endswith('dob_common')


def loopback_env(env):
    """Return a copy of ``env`` whose ROS processes bind loopback only where it asks for LOCALHOST.

    Parameters
    ----------
    env : mapping
        A process environment. Changed only where ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is
        ``LOCALHOST``, the RMW is Fast DDS (``RMW_IMPLEMENTATION`` unset or rmw_fastrtps) and
        ``DOB_DDS_LOOPBACK`` is not ``0``: ``FASTRTPS_DEFAULT_PROFILES_FILE`` and
        ``FASTDDS_DEFAULT_PROFILES_FILE`` name :data:`LOOPBACK_PROFILE` and the range becomes
        ``SYSTEM_DEFAULT`` (the profile's). With ``DOB_DDS_LOOPBACK=0`` an environment made so
        gets rmw's LOCALHOST back.

    Returns
    -------
    dict

    Examples
    --------
    >>> loopback_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})[
    ...     'ROS_AUTOMATIC_DISCOVERY_RANGE']
    'SYSTEM_DEFAULT'
    >>> loopback_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}

    """
    out = dict(env)
    if out.get('DOB_DDS_LOOPBACK') == '0':          # also undone where it was applied before
        if discovery_range(out) == 'LOCALHOST':
            out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        for key in _PROFILE_VARS:
            if _ours(out.get(key)):
                del out[key]
        return out
    if out.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST' or \
            out.get('RMW_IMPLEMENTATION', '') not in _FAST_DDS:
        return out
    out.update(dict.fromkeys(_PROFILE_VARS, LOOPBACK_PROFILE))
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    out.pop('ROS_LOCALHOST_ONLY', None)
    return out


def discovery_range(env):
    """Return the range ``env`` discovers in: ``LOCALHOST`` also where the profile stands for it.

    Examples
    --------
    >>> discovery_range(loopback_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}))
    'LOCALHOST'

    """
    if env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'SYSTEM_DEFAULT' and \
            _ours(env.get('FASTRTPS_DEFAULT_PROFILES_FILE')):
        return 'LOCALHOST'
    return env.get('ROS_AUTOMATIC_DISCOVERY_RANGE')


if __name__ == '__main__':
    print(LOOPBACK_PROFILE)
