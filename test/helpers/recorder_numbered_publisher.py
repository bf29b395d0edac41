"""Publish numbered JointState messages at a fixed rate once the recorder matched, then exit.

Usage: recorder_numbered_publisher.py <topic> <rate_hz> <count> [--depth N] [--burst]
Message i has ``header.frame_id = str(i)`` and ``header.stamp`` = i periods after a fixed start.
Reliable, keep_last(depth) (default 10, as the loop's publishers). Waits until a subscription is
matched, publishes on an absolute schedule (a late tick is caught up at once, so the count is
exact), ``--burst`` publishes as fast as possible. Waits for every sample to be acknowledged (or
10 s) and prints ``published <count> late <ticks published more than 1 ms late>``.
SIGINT/SIGTERM stop it early; it then prints ``published <n> (stopped)``.
"""

import argparse
import signal
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState


def main():
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda sig, frame: stop.append(sig))
    parser = argparse.ArgumentParser()
    parser.add_argument('topic')
    parser.add_argument('rate', type=float)
    parser.add_argument('count', type=int)
    parser.add_argument('--depth', type=int, default=10)
    parser.add_argument('--burst', action='store_true')
    args = parser.parse_args()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('recorder_numbered_publisher')
    pub = node.create_publisher(JointState, args.topic,
                                QoSProfile(depth=args.depth,
                                           reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline and not stop:
        time.sleep(0.01)
    if pub.get_subscription_count() == 0:
        print('no subscriber matched', flush=True)
        raise SystemExit(2)
    time.sleep(0.2)
    print('publishing', flush=True)
    period = 1.0 / args.rate
    msg = JointState()
    msg.name = ['joint1', 'joint2']
    msg.position = [0.0, 0.0]
    t0 = time.perf_counter()
    late = sent = 0
    for i in range(args.count):
        if stop:
            break
        if not args.burst:
            due = t0 + i * period
            now = time.perf_counter()
            if due > now:
                time.sleep(due - now)
            elif now - due > 1e-3:
                late += 1
        ns = 1_000_000_000 + round(i * period * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        msg.header.frame_id = str(i)
        msg.position[0] = float(i)
        pub.publish(msg)
        sent += 1
    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
    print(f'published {sent} late {late}' + (' (stopped)' if stop else ''), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
