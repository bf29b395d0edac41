"""Spinning a node: the executor choice and a shutdown-safe loop (the only rclpy here)."""

import os

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor

__all__ = ['make_executor', 'spin']


def make_executor():
    """Return the executor named by ``DOB_EXECUTOR``: ``events`` (default) or ``single``.

    Jazzy's experimental EventsExecutor gave the faster lockstep loop in
    ``benchmarks/bench_ros_loop.py``; ``DOB_EXECUTOR=single`` selects the classic one.
    """
    if os.environ.get('DOB_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor()
    return EventsExecutor()


def spin(node, done=None):
    """Spin ``node`` until the context shuts down (SIGINT/SIGTERM) or ``done()`` is true.

    Waits are bounded (0.25 s): with rclpy 7.1.6 a signal that lands between the executor's
    context check and an unbounded wait can leave the process asleep for good (seen in our
    shutdown tests).
    """
    executor = make_executor()
    executor.add_node(node)
    while rclpy.ok() and not (done is not None and done()):
        executor.spin_once(timeout_sec=0.25)
