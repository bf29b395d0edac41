"""One ROS participant of a discovery test: publish our name, count the peers we hear.

Usage: discovery_peer.py NAME N_EXPECTED TIMEOUT_S
Prints ``heard K of N: names`` and the node names of the graph once it heard N - 1 other peers
(or at the timeout), then keeps publishing until SIGINT/SIGTERM so that later peers can still
hear it; exits 0.
"""

import signal
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String


def main():
    name, expected, timeout = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(name)
    heard = set()
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    pub = node.create_publisher(String, '/discovery_peers', qos)
    node.create_subscription(String, '/discovery_peers',
                             lambda m: heard.add(m.data) if m.data != name else None, qos)
    msg = String(data=name)
    node.create_timer(0.1, lambda: pub.publish(msg))
    t0 = time.monotonic()
    reported = False
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
        if not reported and (len(heard) >= expected - 1 or time.monotonic() - t0 > timeout):
            nodes = sorted(n for n, _ in node.get_node_names_and_namespaces())
            print(f'heard {len(heard)} of {expected - 1}: {sorted(heard)}; graph {nodes}',
                  flush=True)
            reported = True
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
