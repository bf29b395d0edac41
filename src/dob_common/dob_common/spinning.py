# dob_common/spinning.py - how every executable of the workspace starts and stops
"""Running a node: signal handlers first, the executor choice, a shutdown-safe main loop.

This module imports nothing slow at import time (rclpy is imported inside the functions), so an
executable can install the signal handlers before anything else happens::

    def main(args=None):
        install_signal_handlers()            # first thing: before rclpy and the node's imports
        return run_node('my_pkg.my_node:MyNode', args)

Every executable of the workspace uses it: the simulator, ``command_echo`` and the controller
(:func:`run_node`), the recorder (:func:`run_node` with its own executor, event polling and
close), the container ``compose`` (:func:`dob_common.compose.run_nodes`: several
of these nodes in one process) and the command-line tool ``set_profile`` (:func:`run_tool`).

A node class tells the container how it is run (all optional; its standalone entry point
passes the same to :func:`run_node` as ``done``, ``executor``/``period``, ``between`` and
``finish``):

- ``finished``: an ``rclpy.task.Future`` attribute; once done, the node's work is over
  (``compose`` destroys it, the others go on);
- ``EXECUTOR`` (``'single'``) and ``EXECUTOR_PERIOD`` [s]: the node needs an executor of its
  own, spun in bounded spins of that period (``compose``: by a thread of its own);
- ``between(executor) -> bool``: run after each bounded spin; true ends the process;
- ``finish() -> int``: destroys the node and returns its exit status (default: status 0).
"""

import argparse
import importlib
import os
import re
import signal
import sys

__all__ = ['ArgumentParser', 'Interrupted', 'check_params_files', 'install_signal_handlers',
           'make_executor',
           'refuse', 'run_entry', 'run_node', 'run_tool', 'stop_requested']

#: ``wake``: callables run at every signal while spinning (they end a spin that never idles)
_STATE = {'installed': False, 'spinning': False, 'stop': [], 'wake': []}


class ArgumentParser(argparse.ArgumentParser):
    """argparse of every command-line tool: a usage error is one line and status 2."""

    def error(self, message):
        """Print ``prog: error: message (see prog --help)`` and exit with status 2."""
        self.exit(2, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived during start-up (imports, rclpy.init, node construction)."""


def _on_signal(signum, frame):
    _STATE['stop'].append(signum)
    if not _STATE['spinning']:
        raise Interrupted(signum)     # abort the start-up at once; run_node exits with 0
    for wake in _STATE['wake']:
        wake()


def _interrupted_start():
    """Return True when a signal arrived during start-up (before the loop spins).

    :class:`Interrupted` is raised wherever the start-up is: inside an import it can come back
    as another error (numpy turns it into an ``ImportError``: "PyCapsule_Import could not
    import module datetime"), so after such a signal any start-up error is its consequence.
    """
    return bool(_STATE['stop']) and not _STATE['spinning']


def _unraisable(hook):
    """Return an unraisable-exception hook that is silent about :class:`Interrupted`.

    A signal during start-up can land in code whose exceptions Python only reports (a weakref
    callback of the import machinery): the flag is set, the start-up ends at its next check.
    Every other unraisable exception is reported by ``hook`` as before.
    """
    def report(unraisable):
        if not isinstance(unraisable.exc_value, Interrupted):
            hook(unraisable)
    return report


def install_signal_handlers():
    """Make SIGINT and SIGTERM end the node cleanly (status 0) from now on; idempotent.

    Before spinning the handler raises :class:`Interrupted` (caught by :func:`run_node`),
    which aborts slow imports or the node's construction at once; while spinning it only sets
    a flag that the loop checks between bounded waits. The SIGINT handler is installed even
    when SIGINT was inherited as ignored (``cmd &`` in a non-interactive shell), so the node
    still ends on ``kill -INT``.
    """
    if not _STATE['installed']:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, _on_signal)
        sys.unraisablehook = _unraisable(sys.unraisablehook)
        _STATE['installed'] = True


def stop_requested():
    """Return the signals received so far (empty: none)."""
    return list(_STATE['stop'])


def make_executor(kind=None):
    """Return the executor ``kind``, default ``DOB_EXECUTOR``: ``events`` (default) or ``single``.

    Jazzy's experimental EventsExecutor gave the faster lockstep loop in
    ``benchmarks/bench_ros_loop.py``; ``DOB_EXECUTOR=single`` selects the classic one.
    """
    kind = kind or os.environ.get('DOB_EXECUTOR', 'events')
    if kind == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def _user_errors():
    """Exception types that mean a bad parameter or argument, not a bug."""
    from rclpy.exceptions import ParameterException
    errors = [ValueError, ParameterException]
    try:
        from rclpy._rclpy_pybind11 import RCLError
        errors.append(RCLError)
    except ImportError:       # pragma: no cover - other rclpy builds
        pass
    return tuple(errors)


_RCLPY_VALUE = re.compile(
    r'^Invalid parameter value \((.*)\) for parameter\. Reason: (.*): (\S+)$')


def _reason(err):
    """Return the one-line reason of a refused start (rclpy's wordings made readable)."""
    text = ' '.join(str(err).split()) or type(err).__name__
    match = _RCLPY_VALUE.match(text)          # rclpy's wording for a descriptor refusal
    if match:
        value, reason, name = match.groups()
        text = f"parameter '{name}' = {value} refused: {reason}"
    elif text.startswith('Trying to set parameter') and ': ' in text:
        text = text.rsplit(': ', 1)[0]        # rclpy appends the name a second time
    return text


def refuse(err, status=2, what=None):
    """Print one line (program: [what: ]reason) and end with ``status`` (default 2)."""
    text = _reason(err) if what is None else f'{what}: {_reason(err)}'
    print(f'{os.path.basename(sys.argv[0] or "node")}: {text}', file=sys.stderr, flush=True)
    raise SystemExit(status)


def check_params_files(args):
    """Refuse (one line, status 2) a ``--params-file`` that is no readable regular YAML file.

    rcl opens the file itself and would block for good on a FIFO, or read a device, and its
    parse errors take several lines; an empty file would start the node without a word.
    Checked here before ``rclpy.init`` with :func:`dob_common.files.load_yaml` (its size and
    alias-expansion bounds); the document must be a non-empty mapping (``<node>: ...``).
    """
    from dob_common.files import InputFileError, load_yaml
    args = list(sys.argv if args is None else args)
    for flag, path in zip(args, args[1:]):
        if flag == '--params-file':
            try:
                doc = load_yaml(path)
            except InputFileError as err:
                refuse(f'--params-file {err}')
            if not isinstance(doc, dict) or not doc:
                refuse(f'--params-file {path}: not a ROS parameter file (expected a mapping '
                       '<node>: ros__parameters: ..., got '
                       f'{"nothing" if doc is None else type(doc).__name__})')


def run_node(make_node, args=None, done=None, *, executor=None, period=0.25, between=None,
             finish=None, user_errors=(), shield_construction=False):
    """Init rclpy, build the node, spin it until SIGINT/SIGTERM (or ``done(node)``), clean up.

    Parameters
    ----------
    make_node : callable or str
        Returns the node; or ``'package.module:Class'``, imported here after the signal
        handlers are installed (so a signal during a slow import is honoured).
    args : list of str, optional
        Command-line arguments for ``rclpy.init``.
    done : callable, optional
        ``done(node) -> rclpy.task.Future``: stop spinning when that future completes.
    executor : str, optional
        ``'events'`` or ``'single'`` (:func:`make_executor`; default ``DOB_EXECUTOR``).
    period : float
        Longest single bounded spin [s]: how long a signal may wait for the loop to see it.
    between : callable, optional
        ``between(node, executor) -> bool`` run after every bounded spin (e.g. the recorder's
        event polling); a true result ends the loop.
    finish : callable, optional
        ``finish(node) -> int`` run once after the loop (the executor shut down first); it
        destroys the node and returns the exit status. Default: destroy the node, status 0.
    user_errors : tuple of type, optional
        Further exception types of the construction that are a user's error (refused in
        one line with status 2), e.g. ``OSError`` for an unusable output path.
    shield_construction : bool
        A signal during the node's constructor only sets the flag: the constructor completes,
        the loop does not start and ``finish`` runs (for nodes that own files).

    Returns
    -------
    int
        The exit status: 0, or what ``finish`` returned.

    Notes
    -----
    Start-up refusals: a ``ValueError`` from the constructor (bad parameters), a parameter
    exception of rclpy (an override of the wrong type or outside its declared range) or a
    malformed ``--ros-args`` ends the process with one line ``<program>: <reason>`` on stderr
    and exit status 2, no traceback.

    Signals: SIGINT and SIGTERM end the process with status 0 at any moment after
    :func:`install_signal_handlers` (called first here, and earlier by the entry points).
    While spinning they only set a flag that the loop checks between bounded (``period``)
    spins (``spin_until_future_complete`` with a timeout: the executor runs every callback of
    that time in one call, which cost less CPU per event than a ``spin_once`` per callback).
    rclpy's own handlers are not installed: with rclpy 7.1.6 a signal that lands just before
    an unbounded wait can leave the process asleep for good, and with the EventsExecutor a
    KeyboardInterrupt raised inside a callback surfaces as a RuntimeError (both seen in our
    shutdown tests). The executor is shut down before the node is destroyed (the
    EventsExecutor holds the node's entities and spun in ``destroy_node`` otherwise).
    """
    install_signal_handlers()
    stop = _STATE['stop']
    node = spinner = rclpy = None
    status = 0
    try:
        if isinstance(make_node, str):
            module, _, attr = make_node.partition(':')
            make_node = getattr(importlib.import_module(module), attr)
        import rclpy
        from rclpy.executors import ExternalShutdownException
        from rclpy.signals import SignalHandlerOptions
        errors = _user_errors() + tuple(user_errors)
        check_params_files(args)
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
            if shield_construction:
                _STATE['spinning'] = True       # a signal now: built, then finished at once
            node = make_node()
        except errors as err:
            if _interrupted_start():
                raise Interrupted(_STATE['stop'][0]) from None     # not the user's error
            refuse(err)
        spinner = make_executor(executor)
        spinner.add_node(node)
        _STATE['spinning'] = True
        from rclpy.task import Future
        until = done(node) if done is not None else None
        # bounded spins of many callbacks each: no Python loop iteration per event. Each spin
        # adds a done callback to the future it waits on, so every spin waits on a fresh one,
        # which `until` completes (one callback on `until` for the whole run)
        current = [Future()]
        if until is not None:
            until.add_done_callback(lambda _: current[0].done() or current[0].set_result(True))
        while rclpy.ok() and not stop and not (until is not None and until.done()):
            current[0] = Future()
            if until is not None and until.done():
                break
            spinner.spin_until_future_complete(current[0], timeout_sec=period)
            if between is not None and between(node, spinner):
                break
    except Interrupted:
        pass
    except Exception as err:
        if _interrupted_start():
            pass            # the signal's consequence (an import it broke): status 0
        elif rclpy is None or not (stop or not rclpy.ok()):
            raise           # a real error; during a signal-driven shutdown callbacks may fail
        elif not isinstance(err, ExternalShutdownException):
            print(f'error during shutdown: {err!r}', file=sys.stderr)
    finally:
        _STATE['spinning'] = True       # from here on a signal only sets the flag
        if spinner is not None:
            spinner.shutdown()      # release the node's entities first (EventsExecutor holds them)
        if node is not None:
            if finish is not None:
                status = finish(node)
            else:
                node.destroy_node()
        if rclpy is not None:
            rclpy.try_shutdown()
    return status


def run_entry(target, *args, tool=False):
    """Install the handlers, import ``'package.module:function'`` and return its call's status.

    For an executable whose ``main`` lives in a module that is slow to import: a signal
    during that import ends the process at once with status 0 (a node) or ``128 + signal``
    (``tool=True``: a command that did not do its job), without a traceback.
    """
    install_signal_handlers()
    try:
        module, _, attr = target.partition(':')
        return getattr(importlib.import_module(module), attr)(*args)
    except Interrupted as sig:
        return 128 + int(sig.args[0]) if tool else 0
    except Exception:
        if not _interrupted_start():
            raise
        return 128 + int(_STATE['stop'][0]) if tool else 0      # an import the signal broke


def run_tool(body, *args):
    """Run a command-line tool ``body(*args) -> status`` with the workspace's signal handling.

    The handlers are installed first; SIGINT or SIGTERM at any moment ends the tool at once
    (``rclpy.try_shutdown`` is called) with status ``128 + signal number`` (130, 143): an
    interrupted command did not do its job, and the shell convention says so.

    Returns
    -------
    int
        ``body``'s status, or ``128 + signal`` when interrupted.
    """
    install_signal_handlers()
    try:
        return body(*args)
    except Interrupted as sig:
        if 'rclpy' in sys.modules:
            sys.modules['rclpy'].try_shutdown()
        return 128 + int(sig.args[0])
