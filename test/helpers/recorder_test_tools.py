"""Shared pieces of the recorder process tests: start the recorder, read bags, CPU load."""

import os
import sys

from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

from ros_harness import installed_executable, NodeProcess, wait_for

HELPERS = os.path.dirname(os.path.abspath(__file__))
NUMBERED = os.path.join(HELPERS, 'recorder_numbered_publisher.py')

__all__ = ['burn_cpu', 'frames', 'numbered', 'start_recorder']


def start_recorder(output, *params, env=None, wait=True, argv_prefix=()):
    """Start the installed recorder_node with ``-p`` params; wait for 'recording to'."""
    argv = list(argv_prefix) + [installed_executable('dob_tools', 'recorder_node'),
                                '--ros-args', '-p', f'output:={output}']
    for param in params:
        argv += ['-p', param]
    rec = NodeProcess(argv, name='recorder', env=env)
    if wait:
        assert wait_for(lambda: 'recording to' in rec.log() or not rec.alive(), 30.0), rec.log()
        assert rec.alive(), rec.log()
    return rec


def numbered(topic, rate, count, *extra):
    """Start the numbered publisher (returns at once; it waits for the recorder to match)."""
    return NodeProcess.python(NUMBERED, [topic, str(rate), str(count), *extra],
                              name='numbered')


def burn_cpu(n=1):
    """Start ``n`` CPU-bound processes (stopped by the harness after the test)."""
    return [NodeProcess([sys.executable, '-c', 'while True: pass'], name=f'burn{i}')
            for i in range(n)]


def frames(bag, topic):
    """Return the ``header.frame_id`` of every message of ``topic``, read with rosbags."""
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [store.deserialize_cdr(raw, c.msgtype).header.frame_id
                for c, _, raw in reader.messages(connections=conns)]
