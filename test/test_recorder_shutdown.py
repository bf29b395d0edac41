"""RecorderNode.close() writes what the middleware delivered but the executor never ran."""

import time

from mcap.reader import make_reader
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader

from helpers.recorder_samples import joint_state

pytestmark = pytest.mark.ros


def test_close_after_shutdown_drains_queued_messages(tmp_path):
    from sensor_msgs.msg import JointState

    from dob_tools.bag.recorder import RecorderNode
    rclpy.init()
    try:
        pub_node = rclpy.create_node('drain_publisher')
        pub = pub_node.create_publisher(
            JointState, '/drain_js', QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        rec = RecorderNode(parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'drain')),
            Parameter('topics', value=['/drain_js'])])
        deadline = time.monotonic() + 10.0
        while not rec.writer.has_topic('/drain_js') and time.monotonic() < deadline:
            rec._on_discovery_timer()       # the timer's work, without spinning the executor
            time.sleep(0.05)
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        for i in range(50):
            pub.publish(joint_state(i))
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
        rclpy.shutdown()                    # what SIGINT does; no callback ever ran
        rec.close()
    finally:
        rclpy.try_shutdown()
    with Reader(tmp_path / 'drain') as reader:
        assert [(c.topic, c.msgcount) for c in reader.connections] == [('/drain_js', 50)]
    with open(tmp_path / 'drain' / 'drain_0.mcap', 'rb') as f:
        times = [(m.publish_time, m.log_time) for _, _, m in make_reader(f).iter_messages()]
    # publish_time is the publisher's source timestamp, log_time the (later) reception time
    assert len(times) == 50 and all(0 < p <= r for p, r in times)
    assert any(p < r for p, r in times)
