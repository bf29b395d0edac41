"""Hold reliable JointState publishers on the given topics until SIGINT/SIGTERM; publish nothing.

Usage: recorder_hold_publisher.py <topic> [<topic> ...]
Prints ``holding <topics>`` once the publishers exist. A second publisher for readiness tests.
"""

import signal
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState


def main():
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda sig, frame: stop.append(sig))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('recorder_hold_publisher')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(JointState, t, qos) for t in sys.argv[1:]]
    print(f'holding {[p.topic_name for p in pubs]}', flush=True)
    while not stop:
        time.sleep(0.05)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
