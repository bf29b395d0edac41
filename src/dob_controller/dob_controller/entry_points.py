# dob_controller/entry_points.py - executables: signal handlers before the slow imports
"""Entry points of dob_controller (``ros2 run dob_controller <name>``).

This module imports only :mod:`dob_common.spinning` (the runner every executable of the
workspace shares; no rclpy, numpy or scipy at import time), so SIGINT/SIGTERM are handled from
the first line of ``controller_node``: a signal during the seconds of importing rclpy and numpy
ends the node cleanly with status 0.
"""

import os

from dob_common.spinning import install_signal_handlers, run_node

__all__ = ['controller_node']


def controller_node(args=None):
    """Run the controller node until SIGINT/SIGTERM."""
    install_signal_handlers()
    # one BLAS thread (before numpy is imported): the controller's matrices are 2n x 2n at most,
    # and idle OpenBLAS workers spin - with realtime_priority they would spin on SCHED_FIFO
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    return run_node('dob_controller.controller_node:ControllerNode', args)
