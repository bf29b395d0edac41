"""Running a node: the executor choice and a shutdown-safe main loop (the only rclpy here)."""

import os
import signal

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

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
    SIGINT and SIGTERM only set a flag that the loop checks between bounded (0.25 s) waits; the
    node then shuts down as usual. rclpy's own handlers are not installed: with rclpy 7.1.6 a
    signal that lands just before an unbounded wait can leave the process asleep for good, and
    with the EventsExecutor a KeyboardInterrupt raised inside a callback surfaces as a
    RuntimeError (both seen in our shutdown tests).
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda sig, frame: stop.append(sig))
    node = executor = None
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and not stop and not (done is not None and done(node)):
            executor.spin_once(timeout_sec=0.25)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as err:
        if node is not None:
            raise
        rclpy.logging.get_logger('startup').fatal(str(err))
        raise SystemExit(2)
    except Exception:
        if rclpy.ok() and not stop:
            raise           # a real error; during a signal-driven shutdown callbacks may fail
    finally:
        if executor is not None:
            executor.shutdown()     # release the node's entities first (EventsExecutor holds them)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
