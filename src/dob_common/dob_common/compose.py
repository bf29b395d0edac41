# dob_common/compose.py - the container: several of the workspace's nodes in one process
"""The container ``compose``: any number of nodes in one process and one executor.

The rclpy counterpart of ``ros2 component standalone``, with the start-up, signals and refusals
of :mod:`dob_common.spinning` (whose private state it shares: one set of signal handlers per
process). Imports nothing slow at import time.
"""

import importlib
import re
import sys

from dob_common.spinning import (_interrupted_start, _STATE, _user_errors, check_params_files,
                                 install_signal_handlers, Interrupted, make_executor, refuse)

__all__ = ['parse_compose_args', 'run_nodes']


_TARGET = re.compile(r'^[A-Za-z_][\w.]*:[A-Za-z_]\w*$')


def parse_compose_args(argv):
    """Split ``TARGET [--ros-args ...] [-- TARGET [--ros-args ...]] ...`` into nodes.

    Returns
    -------
    list of (str, list of str)
        ``('package.module:Class', ['--ros-args', ...])`` per node, in the given order.

    Raises
    ------
    ValueError
        One line: no node, an empty node between two ``--``, a malformed target, or
        arguments of a node that do not start with ``--ros-args``.

    Examples
    --------
    >>> parse_compose_args(['a.b:C', '--ros-args', '-p', 'x:=1', '--', 'd.e:F'])
    [('a.b:C', ['--ros-args', '-p', 'x:=1']), ('d.e:F', [])]
    >>> parse_compose_args(['a.b:C', '-p', 'x:=1'])
    Traceback (most recent call last):
    ...
    ValueError: a.b:C: '-p': the arguments of a node start with --ros-args
    """
    nodes, current = [], []
    for token in list(argv) + ['--']:
        if token != '--':
            current.append(token)
            continue
        if not current:
            raise ValueError('expected package.module:Class [--ros-args ...] '
                             + ('after "--"' if nodes else '(no node given)'))
        target, rest = current[0], current[1:]
        if not _TARGET.match(target):
            raise ValueError(f'{target!r}: expected package.module:Class')
        if rest and rest[0] != '--ros-args':
            raise ValueError(f'{target}: {rest[0]!r}: the arguments of a node start with '
                             '--ros-args')
        nodes.append((target, rest))
        current = []
    return nodes


def _load(target):
    """Import ``package.module:Class``; ValueError (one line) when it is not there."""
    module, _, attr = target.partition(':')
    try:
        return getattr(importlib.import_module(module), attr)
    except ImportError as err:
        raise ValueError(f'{target}: cannot import {module} ({err})') from None
    except AttributeError:
        raise ValueError(f'{target}: module {module} has no {attr}') from None


def _spin_alone(node, halt, failed, errors):
    """Thread body: spin ``node`` on an executor of its own (``node.EXECUTOR``) until ``halt``."""
    from rclpy.task import Future
    executor = make_executor(node.EXECUTOR)
    executor.add_node(node)
    period = getattr(node, 'EXECUTOR_PERIOD', 0.25)
    between = getattr(node, 'between', None)
    try:
        while not halt.is_set():
            executor.spin_until_future_complete(Future(), timeout_sec=period)
            if between is not None and between(executor):
                failed.set()
                break
    except Exception as err:  # noqa: B902 - reported by the main thread, status 1
        errors.append(err)
        failed.set()
    finally:
        for wake in list(_STATE['wake']):      # end the main thread's spin
            wake()
        executor.shutdown()


def _finish(node):
    """Destroy ``node`` its own way (``finish()`` or ``destroy_node()``); return its status."""
    finish = getattr(node, 'finish', None)
    if finish is not None:
        return int(finish())
    node.destroy_node()
    return 0


def run_nodes(argv, period=0.25):
    """Run several nodes in one process and one executor until SIGINT/SIGTERM; clean up.

    The container ``compose``: ``argv`` is ``TARGET [--ros-args ...] [-- TARGET ...]``
    (:func:`parse_compose_args`). Each node is built as ``Class(cli_args=its --ros-args,
    use_global_arguments=False)``: its own name, remaps, parameters, parameter files, logger
    and services, exactly the node of ``ros2 run``; every message still goes over DDS.

    One EventsExecutor (:func:`make_executor`) spins every node, except a node that asks for
    an executor of its own (``EXECUTOR``, the recorder: the EventsExecutor ignores callback
    groups and would take the messages its taker thread takes), which a thread of its own
    spins with its ``between``. A node whose ``finished`` future completes is destroyed (it
    leaves the graph); the process ends when every node has finished, on SIGINT/SIGTERM, or
    when a node's ``between`` says so. The nodes are then finished in the reverse order of
    the command line (the first, e.g. a recorder, last: it takes what the others published).

    Returns
    -------
    int
        0; 2 with one line ``compose: <target>: <reason>`` when a node refuses to start (the
        nodes built before it are finished first, nothing is left running); otherwise the
        first non-zero status of a node's ``finish`` (1 for an error in a node's thread).
    """
    import threading
    install_signal_handlers()
    built, alone, errors = [], [], []
    halt, failed = threading.Event(), threading.Event()
    shared = rclpy = refused = None
    status = 0
    try:
        try:
            classes = [(t, a, _load(t)) for t, a in parse_compose_args(argv)]
            for _, a, _ in classes:
                check_params_files(a)
        except ValueError as err:
            if _interrupted_start():
                raise Interrupted(_STATE['stop'][0]) from None
            refuse(err)
        import rclpy
        from rclpy.signals import SignalHandlerOptions
        user_errors = _user_errors() + (OSError,)
        # no global arguments: every --ros-args of the command line belongs to one node
        rclpy.init(args=sys.argv[:1], signal_handler_options=SignalHandlerOptions.NO)
        _STATE['spinning'] = True   # a signal now: the node being built completes, then all end
        for target, args, cls in classes:
            try:
                node = cls(cli_args=args, use_global_arguments=False)
            except user_errors as err:
                refused = (err, target)
                break
            built.append({'target': target, 'node': node, 'status': None})
            if _STATE['stop']:
                break
        if refused is None and not _STATE['stop']:
            shared = make_executor()
            for entry in built:
                if getattr(entry['node'], 'EXECUTOR', None):
                    alone.append(threading.Thread(
                        target=_spin_alone, args=(entry['node'], halt, failed, errors),
                        name=f'spin {entry["node"].get_name()}', daemon=True))
                    alone[-1].start()
                else:
                    shared.add_node(entry['node'])
            _spin_shared(shared, built, failed, period)
    except Interrupted:
        pass
    except Exception:
        if not _interrupted_start():
            raise           # a real error (the nodes built so far are finished first)
    finally:
        _STATE['spinning'] = True       # from here on a signal only sets the flag
        halt.set()
        for thread in alone:
            thread.join()
        if shared is not None:
            shared.shutdown()       # release the nodes' entities first
        for entry in reversed(built):
            if entry['status'] is None:
                try:
                    entry['status'] = _finish(entry['node'])
                except Exception as err:  # noqa: B902 - the other nodes are still finished
                    print(f'compose: {entry["target"]}: error while finishing: {err!r}',
                          file=sys.stderr, flush=True)
                    entry['status'] = 1
        for err in errors:
            print(f'compose: error in the thread of a node: {err!r}', file=sys.stderr,
                  flush=True)
        codes = [e['status'] for e in built if e['status']] + [1 for _ in errors]
        status = codes[0] if codes else 0
        if rclpy is not None:
            rclpy.try_shutdown()
    if refused is not None:
        refuse(refused[0], what=refused[1])
    return status


def _spin_shared(shared, built, failed, period):
    """Spin until a signal, a node's failure or the end of every node; retire finished nodes."""
    import rclpy
    from rclpy.task import Future
    current = [Future()]

    def wake(_=None):
        current[0].done() or current[0].set_result(True)

    # the lockstep loop of nodes in one executor never lets it idle, and a bounded spin of
    # this EventsExecutor ends only when idle or stopped: a signal or a failing node's thread
    # completes the future the spin waits on
    _STATE['wake'].append(wake)

    def finished(entry):
        fut = getattr(entry['node'], 'finished', None)
        return isinstance(fut, Future) and fut

    for entry in built:
        if finished(entry):
            finished(entry).add_done_callback(wake)
    while rclpy.ok() and not _STATE['stop'] and not failed.is_set():
        current[0] = Future()
        for entry in built:
            if entry['status'] is None and finished(entry) and finished(entry).done():
                shared.remove_node(entry['node'])       # its work is over: it leaves
                shared.spin_until_future_complete(Future(), timeout_sec=0.01)   # let go of it
                entry['status'] = _finish(entry['node'])
        if all(e['status'] is not None for e in built):
            break
        shared.spin_until_future_complete(current[0], timeout_sec=period)
