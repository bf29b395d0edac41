# dob_tools/entry_points.py - executables: signal handlers before the slow imports
"""Entry points of dob_tools' ROS executables (``ros2 run dob_tools <name>``).

This module imports only :mod:`dob_common.spinning` (no rclpy at import time), so SIGINT and
SIGTERM are handled from the first line: a signal while rclpy loads ends ``recorder_node``
cleanly with status 0 and ``set_profile`` at once with 128 + the signal number.
"""

import os
import sys

from dob_common.spinning import install_signal_handlers, run_entry

__all__ = ['compose', 'recorder_node', 'set_profile']


def compose(argv=None):
    """Run several nodes in one process (:func:`dob_common.compose.run_nodes`).

    ``compose pkg.mod:Class [--ros-args ...] [-- pkg.mod:Class [--ros-args ...]] ...``
    """
    install_signal_handlers()
    # one BLAS thread before numpy is imported (as controller_node): small matrices, and idle
    # OpenBLAS workers spin
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    return run_entry('dob_common.compose:run_nodes', sys.argv[1:] if argv is None else argv)


def recorder_node(args=None):
    """Record until SIGINT/SIGTERM (:func:`dob_tools.bag.recorder.main`)."""
    return run_entry('dob_tools.bag.recorder:main', args)


def set_profile(argv=None):
    """Switch or load Q-filters on a running controller (:func:`dob_tools.set_profile.main`)."""
    return run_entry('dob_tools.set_profile:main', argv, tool=True)
