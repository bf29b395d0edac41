"""Subscribe raw to topics, keep every message's bytes; dump them as JSON lines on SIGINT.

Usage: recorder_raw_sink.py <out.jsonl> <topic>=<pkg/msg/Type>[=transient_local] ...
Reliable, keep_last(10000) (transient local where asked). Prints ``ready`` once subscribed.
On SIGINT/SIGTERM: keeps spinning until 0.5 s pass without a message, then writes one line
``{"topic": ..., "data": <hex>}`` per message in arrival order and, per topic, one line
``{"qos": topic, "publishers": [[reliability, durability], ...]}`` from the ROS graph.
"""

import importlib
import json
import signal
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions


def main():
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda sig, frame: stop.append(sig))
    out_path, specs = sys.argv[1], sys.argv[2:]
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('recorder_raw_sink')
    got = []
    last = [time.monotonic()]
    topics = []
    for spec in specs:
        parts = spec.split('=')
        topic, type_name = parts[0], parts[1]
        pkg, kind, name = type_name.split('/')
        cls = getattr(importlib.import_module(f'{pkg}.{kind}'), name)
        latched = len(parts) > 2 and parts[2] == 'transient_local'
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                     else DurabilityPolicy.VOLATILE))

        def keep(data, topic=topic):
            got.append((topic, data))
            last[0] = time.monotonic()

        node.create_subscription(cls, topic, keep, qos, raw=True)
        topics.append(topic)
    print('ready', flush=True)
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    qos_seen = {}
    while not stop or time.monotonic() - last[0] < 0.5:
        executor.spin_once(timeout_sec=0.05)
        for topic in topics:
            pubs = node.get_publishers_info_by_topic(topic)
            if pubs:
                qos_seen[topic] = [[p.qos_profile.reliability.name.lower(),
                                    p.qos_profile.durability.name.lower()] for p in pubs]
        if stop and time.monotonic() - last[0] >= 0.5:
            break
    with open(out_path, 'w') as f:
        for topic, data in got:
            f.write(json.dumps({'topic': topic, 'data': data.hex()}) + '\n')
        for topic, pubs in qos_seen.items():
            f.write(json.dumps({'qos': topic, 'publishers': pubs}) + '\n')
    print(f'received {len(got)}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
