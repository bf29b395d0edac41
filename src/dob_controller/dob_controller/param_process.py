# dob_controller/param_process.py - the controller's parameter services, in a process of their own
"""The controller's parameter services, answered by a child process (issue 9, point 5).

A parameter request costs the process that answers it: rclpy's service handling, the
completion and validation of the request (discretisation, eigenvalues), the parameter event.
Answered by a thread of the controller (:mod:`dob_controller.param_server`), all of it holds
the interpreter lock that the control thread needs for the next state: with 100 profile swaps
a second the controller's p99 state-to-command latency doubled
(``benchmarks/bench_param_changes.py``). Here a child process answers them:

- **the child** (``python -m dob_controller.param_process FD``) holds a *mirror* of the
  controller: the same :class:`~dob_controller.controller_node.ControllerNode` class, with
  the controller's parameters (values and descriptors) but no topics and no loop, under the
  hidden name ``_<node>_parameters``. It offers the six services in the controller's name
  (``/<ns>/dob_controller/set_parameters``, ...; :class:`ParameterServer`), runs the
  controller's own callbacks on every request (so the rules are the same code), publishes the
  parameter events in the controller's name, and hands every accepted outcome - the cycle's
  ready :class:`~dob_controller.controller_node._Update` and the discretised observer bank -
  to the controller over a socket pair (pickled);
- **the controller** (:class:`ParameterProcess`) starts the child with a snapshot of its
  parameters, waits until the services are offered, and takes each outcome in a thread that
  sleeps in ``recv`` (its only work per request: unpickling, some tens of microseconds); the
  cycle makes it live at its next boundary, as before.

The child runs on the default scheduler (forked from ``SCHED_OTHER``), in a
session of its own (a terminal's Ctrl-C reaches the controller, which then ends it), and ends
when the controller closes the socket or dies (``PR_SET_PDEATHSIG``). If the child ends
unexpectedly the controller says so and starts a new one with the parameters then in force.

Logs of the child carry the controller's logger name and go to the same console; they are not
published on ``/rosout`` (the child has no node of that name).
"""

import collections
import ctypes
import itertools
from multiprocessing.connection import Connection
import os
import signal
import socket
import subprocess
import sys
import threading
import time

__all__ = ['ParameterProcess']

_READY_TIMEOUT = 120.0      # [s] for the child to offer the services (imports on a loaded box)
_STOP_TIMEOUT = 1.0         # [s] for the child to end once its socket is closed
_RESTARTS = 3               # unexpected ends followed by a new child
_TAKEN_TIMEOUT = 10.0       # [s] for the controller to take an accepted outcome
_UPDATES_KEPT = 32          # outcomes both sides remember: one seen again is sent as its id


def _parameter_snapshot(node):
    """Return ``[(name, type, value)]`` of every set parameter of ``node``."""
    from rclpy.exceptions import ParameterUninitializedException
    out = []
    for name in node.list_parameters([], 0).names:
        try:
            p = node.get_parameter(name)
        except ParameterUninitializedException:
            continue                            # declared without a value: the same there
        if p.type_.value != 0:                  # NOT_SET: nothing to hand over
            out.append((p.name, p.type_.value, p.value))
    return out


def _make_ordinary():
    """Put the calling thread on SCHED_OTHER; return its ``(policy, param)`` if it was not."""
    if not hasattr(os, 'sched_getscheduler'):
        return None
    policy = os.sched_getscheduler(0)
    if policy == os.SCHED_OTHER:
        return None
    before = (policy, os.sched_getparam(0))
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return before


class ParameterProcess:
    """Start and keep the child that serves ``node``'s parameter services.

    Parameters
    ----------
    node : ControllerNode
        Created with ``start_parameter_services=False`` and without parameter callbacks
        (the child runs them).
    on_update : callable
        ``on_update(update, plan, state_timeout, reference_timeout, forwarded)``, called in
        this object's thread for every accepted request.
    """

    def __init__(self, node, on_update):
        self._node = node
        self._on_update = on_update
        self._stopping = False
        self._snapshot = {
            'fqn': node.get_fully_qualified_name(), 'name': node.get_name(),
            'namespace': node.get_namespace(), 'logger': node.get_logger().name,
            'level': int(node.get_logger().get_effective_level()),
            'parameters': _parameter_snapshot(node)}
        self._current = {name: (t, v) for name, t, v in self._snapshot['parameters']}
        self._updates = collections.OrderedDict()   # id -> (update, timeouts) of the child
        self._start()
        self._thread = threading.Thread(target=self._receive, name='parameter_updates',
                                        daemon=True)
        self._thread.start()

    @property
    def thread_id(self):
        """Native id of the thread that takes the child's outcomes."""
        return self._thread.native_id

    @property
    def pid(self):
        """Process id of the child."""
        return self._proc.pid

    def _start(self):
        """Start a child, hand it the snapshot, wait until its services are offered."""
        mine, theirs = socket.socketpair()
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(p for p in sys.path if p)
        # the child inherits the policy of the thread that forks it: a replacement is started
        # from the SCHED_FIFO thread that takes outcomes (and the whole controller may run
        # under chrt) - fork it from SCHED_OTHER, so that it never preempts the loop
        before = _make_ordinary()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, '-m', 'dob_controller.param_process', str(theirs.fileno())],
                pass_fds=[theirs.fileno()], env=env, stdin=subprocess.DEVNULL,
                start_new_session=True)
        finally:
            theirs.close()
            if before is not None:
                os.sched_setscheduler(0, *before)
        self._sock = mine
        self._updates.clear()                       # a new child remembers none
        self._conn = Connection(os.dup(mine.fileno()))
        snapshot = dict(self._snapshot,
                        parameters=[(n, t, v) for n, (t, v) in self._current.items()])
        try:
            self._conn.send(snapshot)
            deadline = time.monotonic() + _READY_TIMEOUT
            while not self._conn.poll(0.1):         # short polls: a signal is seen at once
                if self._proc.poll() is not None:
                    raise RuntimeError('the parameter process ended at start-up with status '
                                       f'{self._proc.returncode}')
                if time.monotonic() > deadline:
                    raise RuntimeError('the parameter process offered no services within '
                                       f'{_READY_TIMEOUT:g} s')
            kind, why = self._conn.recv()
            if kind != 'ready':
                raise ValueError(f'parameter services: {why}')
        except BaseException:
            self._end_child(kill=True)
            raise

    def _receive(self):
        restarts = 0
        while True:
            try:
                msg = self._conn.recv()
            except (EOFError, OSError):
                if self._stopping:
                    return
                status = self._proc.wait()
                if restarts >= _RESTARTS:
                    self._node.get_logger().error(
                        f'the parameter process ended (status {status}) {restarts + 1} times: '
                        'parameters cannot be changed now; the loop goes on with the values '
                        'in force')
                    return
                restarts += 1
                self._sock.close()
                self._conn.close()
                self._node.get_logger().error(
                    f'the parameter process ended unexpectedly (status {status}): starting '
                    'a new one with the parameters in force')
                try:
                    self._start()
                except Exception as err:  # noqa: B902 - said, and the loop goes on
                    self._node.get_logger().error(f'no parameter services: {err}')
                    return
                self._node.get_logger().info('parameter services offered again (a client '
                                             'may need to retry a request it sent meanwhile)')
                continue
            try:
                kind, uid, body, accepted, forwarded = msg
                for name, t, v in accepted:
                    self._current[name] = (t, v)
                if kind == 'update':
                    update, plan, timeouts = body
                    self._updates[uid] = (update, timeouts)
                    while len(self._updates) > _UPDATES_KEPT:
                        self._updates.popitem(last=False)
                else:                                   # 'again': an outcome sent before
                    (update, timeouts), plan = self._updates[uid], None
                self._on_update(update, plan, *timeouts, forwarded)
            except Exception as err:  # noqa: B902 - one bad outcome must not end the thread
                self._node.get_logger().error(f'accepted parameters not applied: {err!r}')
            try:
                self._conn.send(True)       # taken: the child answers the request now
            except OSError:
                pass                        # the child ended: seen at the next recv

    def _end_child(self, kill=False):
        try:
            self._sock.shutdown(socket.SHUT_RDWR)   # the child's recv ends (and ours)
        except OSError:
            pass                                    # already closed by the other side
        if kill:
            self._proc.kill()
        try:
            self._proc.wait(_STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._sock.close()

    def shutdown(self):
        """End the child (at most ``_STOP_TIMEOUT`` s, then killed) and the thread."""
        if self._stopping:
            return
        self._stopping = True
        self._end_child()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=1.0)
        self._conn.close()


# ---- the child ---------------------------------------------------------------------------
class _EventsAs:
    """Parameter-event publisher of the mirror: publishes in the controller's name.

    Until ``owner`` is set (the mirror's own declarations, already announced by the
    controller) nothing is published.
    """

    def __init__(self, publisher):
        self._pub = publisher
        self.owner = None

    def publish(self, msg):
        if self.owner is None:
            return
        msg.node = self.owner
        self._pub.publish(msg)


def _mirror(conn, snap, taken):
    """Build the controller's parameter mirror and its services (see the module docstring)."""
    from rclpy.logging import get_logger
    from rclpy.parameter import Parameter

    from dob_controller.controller_node import ControllerNode
    from dob_controller.param_server import ParameterServer

    class Mirror(ControllerNode):
        _RUNS_LOOP = False

        def __init__(self):
            self._sent = collections.OrderedDict()  # parameter values -> id of the outcome
            self._ids = itertools.count()
            self._handed = 0                        # outcomes sent (taken.count: taken)
            self._owner_logger = get_logger(snap['logger'])
            self._owner_logger.set_level(snap['level'])
            self._accepted, self._forward = [], []
            overrides = [Parameter(n, Parameter.Type(t), v) for n, t, v in snap['parameters']]
            super().__init__(node_name=f'_{snap["name"]}_parameters',
                             namespace=snap['namespace'], parameter_overrides=overrides,
                             use_global_arguments=False, enable_rosout=False)
            self._events.owner = snap['fqn']
            self._server = ParameterServer(self, base=snap['fqn'], host=self)

        def _node_ready(self):
            self._events = _EventsAs(self._parameter_event_publisher)
            self._parameter_event_publisher = self._events

        def get_logger(self):
            return self._owner_logger

        def on_post_set(self, parameters):
            ours = {s.name for s in self.specs} | {'joints', 'profiles'}
            self._accepted += [(p.name, p.type_.value, p.value) for p in parameters]
            self._forward += [p for p in parameters if p.name not in ours]   # use_sim_time
            super().on_post_set(parameters)

        def _hand_over(self, update, plan):
            # an outcome of the same parameter values as one sent before (a tool swapping
            # profiles back and forth) is sent as its id: unpickling a whole update and its
            # observer bank costs the controller's interpreter about 0.1 ms
            self._pending = update
            accepted, forwarded = self._accepted, self._forward
            self._accepted, self._forward = [], []
            key = tuple(sorted((k, _frozen(v)) for k, v in self._values().items()))
            uid = self._sent.get(key)
            if uid is not None:
                conn.send(('again', uid, None, accepted, forwarded))
                self._wait_taken()
                return
            uid = self._sent[key] = next(self._ids)
            while len(self._sent) > _UPDATES_KEPT:
                self._sent.popitem(last=False)
            conn.send(('update', uid, (update, plan, (self.state_timeout,
                                                      self.reference_timeout)),
                       accepted, forwarded))
            self._wait_taken()

        def _wait_taken(self):
            # the request is answered once the controller holds the outcome: a client that
            # got "successful" finds it live from the next cycle, as with a thread
            self._handed += 1
            with taken:
                done = taken.wait_for(lambda: taken.count >= self._handed, _TAKEN_TIMEOUT)
            if not done:
                self.get_logger().warning(
                    f'the controller took no accepted outcome within {_TAKEN_TIMEOUT:g} s: '
                    'answering the request anyway')

    return Mirror()


def _frozen(value):
    """Return a hashable form of a plain parameter value (lists become tuples)."""
    return tuple(value) if isinstance(value, list) else value


def _die_with_parent():
    """Ask Linux for SIGTERM when the controller ends (even by SIGKILL)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)               # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass                                        # not Linux: the closed socket ends us
    if os.getppid() == 1:                           # the controller is already gone
        sys.exit(0)


def _child(fd):
    """Serve the parameters handed over on socket ``fd`` until it closes; return the status."""
    def stop(signum, frame):
        raise SystemExit(0)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    _die_with_parent()
    conn = Connection(fd)
    mirror = None
    rclpy = None
    try:
        snap = conn.recv()
        import rclpy
        from rclpy.signals import SignalHandlerOptions
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        taken = threading.Condition()
        taken.count = 0                             # outcomes the controller has taken
        try:
            mirror = _mirror(conn, snap, taken)
        except Exception as err:  # noqa: B902 - told to the controller, which refuses
            conn.send(('error', str(err)))
            return 1
        conn.send(('ready', None))
        while True:             # the controller's acknowledgements, until EOF (it closed)
            conn.recv()
            with taken:
                taken.count += 1
                taken.notify_all()
    except (EOFError, OSError):
        pass
    finally:
        if mirror is not None:
            mirror.destroy_node()
        if rclpy is not None:
            rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(_child(int(sys.argv[1])))
