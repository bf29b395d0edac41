"""Publish the sample messages of one dob_msgs type until N were matched, then exit.

Usage: publish_samples.py <Type> <topic> <count>
"""

import os
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from msg_samples import SAMPLES  # noqa: E402


def main():
    type_name, topic, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
    msg_type, make = SAMPLES[type_name]
    rclpy.init()
    node = rclpy.create_node('sample_publisher')
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(msg_type, topic, qos)
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.3)
    for i in range(count):
        pub.publish(make(i))
        time.sleep(0.01)
    time.sleep(1.0)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
