"""Running a node: the executor choice and a shutdown-safe main loop (the only rclpy here)."""

import os

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor

__all__ = ['make_executor', 'run_node']


def make_executor():
    """Return the executor named by ``DOB_EXECUTOR``: ``events`` (default) or ``single``.

    Jazzy's experimental EventsExecutor gave the faster lockstep loop in
    ``benchmarks/bench_ros_loop.py``; ``DOB_EXECUTOR=single`` selects the classic one.
    """
    if os.environ.get('DOB_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor()
    return EventsExecutor()


def run_node(make_node, args=None, done=None):
    """Init rclpy, build the node, spin it until SIGINT/SIGTERM (or ``done(node)``), clean up.

    Parameters
    ----------
    make_node : callable
        Returns the node (a ``ValueError`` from it, e.g. bad parameters, ends the process with
        the reason logged and exit status 2).
    args : list of str, optional
        Command-line arguments for ``rclpy.init``.
    done : callable, optional
        ``done(node) -> bool``: stop spinning when it returns true.

    Notes
    -----
    Waits are bounded (0.25 s): with rclpy 7.1.6 a signal that lands between the executor's
    context check and an unbounded wait can leave the process asleep for good (seen in our
    shutdown tests). Callbacks that fail while a signal shuts the context down are ignored.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and not (done is not None and done(node)):
            executor.spin_once(timeout_sec=0.25)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as err:
        if node is not None:
            raise
        rclpy.logging.get_logger('startup').fatal(str(err))
        raise SystemExit(2)
    except Exception:
        if rclpy.ok():
            raise           # a real error; during a signal-driven shutdown callbacks may fail
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
