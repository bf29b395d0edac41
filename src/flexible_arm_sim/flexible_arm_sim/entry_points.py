# flexible_arm_sim/entry_points.py - console scripts: signal handlers before the slow imports
"""Console entry points of flexible_arm_sim (``ros2 run flexible_arm_sim <name>``).

This module imports only :mod:`dob_common.spinning` (the runner every executable of the
workspace shares; no rclpy, numpy or model at import time), so SIGINT/SIGTERM are handled from
the first line of ``main``: a signal during the seconds of importing rclpy, numpy and python-
control ends the node cleanly with status 0.
"""

from dob_common.spinning import install_signal_handlers, run_node

__all__ = ['sim_node', 'command_echo']


def _finished(node):
    return node.finished


def sim_node(args=None):
    """Run the simulator node until SIGINT/SIGTERM (or the end of max_duration)."""
    install_signal_handlers()
    return run_node('flexible_arm_sim.sim_node:SimNode', args, done=_finished)


def command_echo(args=None):
    """Run the open-loop commander until SIGINT/SIGTERM."""
    install_signal_handlers()
    return run_node('flexible_arm_sim.command_echo:CommandEcho', args)
