"""Publish recorder test messages once a subscriber (the recorder) matched, then exit.

Usage: publish_recorder_samples.py <start> <count> <topic> [<topic> ...]
Publishes messages start..start+count-1 of each topic of ``recorder_samples.TOPICS``, reliable,
keep_last(1000), 5 ms apart, round-robin over the topics; prints ``published <n>`` at the end.
"""

import os
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from helpers.recorder_samples import TOPICS  # noqa: E402


def main():
    start, count, topics = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
    rclpy.init()
    node = rclpy.create_node('recorder_sample_publisher')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {t: node.create_publisher(TOPICS[t][0], t, qos) for t in topics}
    deadline = time.monotonic() + 30.0
    while (any(p.get_subscription_count() == 0 for p in pubs.values())
           and time.monotonic() < deadline):
        rclpy.spin_once(node, timeout_sec=0.05)
    if any(p.get_subscription_count() == 0 for p in pubs.values()):
        print('no subscriber matched', flush=True)
        sys.exit(2)
    time.sleep(0.3)
    sent = 0
    for i in range(start, start + count):
        for topic, pub in pubs.items():
            pub.publish(TOPICS[topic][1](i))
            sent += 1
        time.sleep(0.005)
    # stay until every reliable sample is acknowledged (or 10 s)
    for pub in pubs.values():
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
    print(f'published {sent}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
