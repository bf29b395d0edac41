"""The recorder still sees its subscriptions' DDS events, which it runs a few times a second.

The event handlers (matched, incompatible QoS) stay out of the executor's wait set between
polls (with rmw_fastrtps such a wait set wakes at every message); these tests show the events
still arrive: a matched publisher is logged, and a publisher whose QoS the recorder cannot
match (best effort against the reliable subscription it chose) is named with the policy.
"""

import os

import pytest

from ros_harness import installed_executable, NodeProcess, wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PROBE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'helpers',
                     'publish_qos_probe.py')


def test_matched_and_incompatible_qos_events_reach_the_log(tmp_path):
    reliable = NodeProcess.python(PROBE, ['reliable', '60'], name='probe-reliable')
    assert wait_for(lambda: 'probe publishing' in reliable.log(), 30.0), reliable.log()
    rec = NodeProcess([installed_executable('dob_tools', 'recorder_node'), '--ros-args',
                       '-p', f'output:={tmp_path / "bag"}', '-p', 'topics:=[/qos_probe]'],
                      name='recorder-events')
    assert wait_for(lambda: '/qos_probe: 1 publisher(s) matched' in rec.log()
                    or not rec.alive(), 30.0), rec.log()
    assert 'subscribed to /qos_probe [std_msgs/msg/String] (reliable' in rec.log()
    NodeProcess.python(PROBE, ['best_effort', '60'], name='probe-best-effort')
    assert wait_for(lambda: 'offers incompatible QoS (RELIABILITY)' in rec.log()
                    or not rec.alive(), 30.0), rec.log()
    assert rec.alive(), rec.log()
    assert rec.stop() == 0, rec.log()
