"""``switch_at``: a change accepted early becomes live at the first state stamped at or after it.

A controller process answers states that this process publishes with stamps it chooses: the
profile switch requested (with ``set_profile --switch-at`` and with a plain atomic request) long
before the instant is live exactly from the first state stamped at or after ``switch_at`` -
whatever the wall-clock time the request took - and the same in two controllers.
"""

import subprocess

import pytest
from rclpy.parameter import Parameter

from helpers.controller_rig import PERIOD_NS
from ros_harness import installed_executable, ros_env

pytestmark = pytest.mark.ros


def _profile_by_stamp(r, stamps):
    """Publish one state per stamp; return ``{stamp: (active_profile, filter_swaps)}``."""
    seen = {}
    for ns in stamps:
        count = r.states_seen
        r.publish_state(ns)
        assert r.spin(30.0, lambda: r.states_seen > count and any(
            s.header.stamp.sec * 10**9 + s.header.stamp.nanosec == ns for s in r.states[-20:]))
        state = next(s for s in reversed(r.states)
                     if s.header.stamp.sec * 10**9 + s.header.stamp.nanosec == ns)
        seen[ns] = (state.active_profile, state.filter_swaps)
    return seen


@pytest.mark.parametrize('how', ['set_profile', 'atomic request'])
def test_a_scheduled_switch_lands_on_its_stamp(rig, how):
    runs = []
    for _ in range(2):
        r = rig()
        r.wait_ready()
        assert r.send_good()
        k0 = r.k
        at_ns = (k0 + 40) * PERIOD_NS                 # 40 states from now
        if how == 'set_profile':
            res = subprocess.run([installed_executable('dob_tools', 'set_profile'),
                                  '--profile', 'binomial', '--switch-at', repr(at_ns * 1e-9)],
                                 capture_output=True, text=True, timeout=120, env=ros_env())
            assert res.returncode == 0, res.stdout + res.stderr
        else:
            res = r.set_atomically([Parameter('switch_at', value=at_ns * 1e-9),
                                    Parameter('active_profile', value='binomial')])
            assert res.successful, res.reason
        stamps = [(k0 + i) * PERIOD_NS for i in range(1, 60)]
        seen = _profile_by_stamp(r, stamps)
        r.k = k0 + len(stamps)                          # the rig's own clock goes on from here
        swaps = seen[stamps[0]][1]
        assert all(seen[ns] == ('optimal', swaps) for ns in stamps if ns < at_ns), seen
        assert all(seen[ns] == ('binomial', swaps + 1) for ns in stamps if ns >= at_ns), seen
        runs.append([(ns - k0 * PERIOD_NS, seen[ns][0]) for ns in stamps])
        # a change made after the instant is live at the next state again
        assert r.set_atomically([Parameter('active_profile', value='optimal')]).successful
        assert r.last_state().active_profile == 'optimal'
        assert r.ctl.stop() == 0
    assert runs[0] == runs[1]
