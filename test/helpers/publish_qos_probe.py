"""Publish std_msgs/String on /qos_probe at 50 Hz with the given reliability, for N seconds.

Usage: ``publish_qos_probe.py reliable|best_effort SECONDS``; prints 'probe publishing' once
the publisher exists. Used by test_recorder_events.py.
"""

import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String


def main():
    """Publish until the time is up (or SIGINT)."""
    reliability = {'reliable': ReliabilityPolicy.RELIABLE,
                   'best_effort': ReliabilityPolicy.BEST_EFFORT}[sys.argv[1]]
    seconds = float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('qos_probe_' + sys.argv[1])
    pub = node.create_publisher(String, '/qos_probe', QoSProfile(depth=10,
                                                                 reliability=reliability))
    print('probe publishing', flush=True)
    end = time.monotonic() + seconds
    k = 0
    try:
        while time.monotonic() < end:
            pub.publish(String(data=str(k)))
            k += 1
            time.sleep(0.02)
    except KeyboardInterrupt:
        pass
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
