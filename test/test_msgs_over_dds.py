"""dob_msgs messages cross DDS between two processes with every field intact."""

import os
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from helpers.msg_samples import as_dict, SAMPLES
from ros_harness import NodeProcess

pytestmark = pytest.mark.ros

HELPERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'helpers')


@pytest.mark.parametrize('type_name', sorted(SAMPLES))
def test_message_round_trip_between_processes(rclpy_context, type_name):
    msg_type, make = SAMPLES[type_name]
    count = 5
    node = rclpy.create_node('sample_listener', context=rclpy_context)
    received = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(msg_type, 'samples', received.append, qos)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    pub = NodeProcess.python(os.path.join(HELPERS, 'publish_samples.py'),
                             [type_name, 'samples', str(count)], name='publisher')
    deadline = time.monotonic() + 30.0
    while len(received) < count and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    pub.stop()
    node.destroy_node()
    assert len(received) == count, pub.log()
    for i, msg in enumerate(received):
        assert as_dict(msg) == as_dict(make(i))
    # the publisher was another process: its PID is not ours
    assert pub.pid != os.getpid()
