# dob_tools/experiments/supervision.py - a run's processes and its readiness on the ROS graph
"""What a run is supervised through: node processes and the ROS graph.

:class:`Proc` is a node as a child process (its own process group and log file, ended by its
PID, and by SIGTERM when the runner dies: ``PR_SET_PDEATHSIG``). The graph helpers wait for
readiness on the ROS graph, never on log wording: a node's published topics, the recorder's
matched publishers, a service that answers, the live parameters (GetParameters).
"""

import os
import signal
import subprocess
import time

#: The recorder's node name.
RECORDER = '/dob_recorder'
#: Niceness of the recorder where the user may raise priorities (root), else left as is.
RECORDER_NICE = -5

__all__ = ['RECORDER', 'RECORDER_NICE', 'RunFailed', 'executable', 'ends_with_parent', 'Proc',
           'wait_for', 'split_name', 'published_topics', 'wait_recorded',
           'wait_recorded_topics', 'raise_priority', 'trigger', 'dump_parameters']


class RunFailed(Exception):
    """A run failed; the message is the one-line reason."""


def executable(package, name):
    from ament_index_python.packages import get_package_prefix, PackageNotFoundError
    try:
        path = os.path.join(get_package_prefix(package), 'lib', package, name)
    except PackageNotFoundError:
        raise RunFailed(f'package {package} not found: build the workspace') from None
    if not os.access(path, os.X_OK):
        raise RunFailed(f'{path} is not an installed executable: build the workspace')
    return path


PR_SET_PDEATHSIG = 1      # <linux/prctl.h>


def ends_with_parent():
    """Return a ``preexec_fn``: the child gets SIGTERM when this process dies, even by SIGKILL.

    ``prctl(PR_SET_PDEATHSIG)`` in the child between fork and exec (kept across exec); libc
    and the function are looked up here, before the fork. A parent that died before the
    call is seen by the pid the child now has as parent: the child ends at once.
    """
    import ctypes
    prctl = ctypes.CDLL(None, use_errno=True).prctl
    parent = os.getpid()

    def preexec():
        prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:
            os._exit(1)
    return preexec


class Proc:
    """A node as a child process: own process group, own log file, stopped by its PID.

    It gets SIGTERM (a clean end) when the runner dies, even by SIGKILL (PR_SET_PDEATHSIG).
    """

    def __init__(self, label, argv, log_path):
        self.label = label
        self.argv = list(argv)
        self.log_path = log_path
        self._log = open(log_path, 'w', encoding='utf-8')
        env = dict(os.environ, PYTHONUNBUFFERED='1')
        self.popen = subprocess.Popen(self.argv, stdout=self._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, env=env,
                                      start_new_session=True, preexec_fn=ends_with_parent())
        self.started = time.monotonic()

    @property
    def returncode(self):
        return self.popen.poll()

    def alive(self):
        return self.popen.poll() is None

    def last_line(self):
        """Last line of the log that says something (for a failure reason)."""
        self._log.flush()
        try:
            with open(self.log_path, encoding='utf-8', errors='replace') as f:
                lines = [ln.strip() for ln in f if ln.strip()]
        except OSError:
            return ''
        return lines[-1] if lines else ''

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Signal by PID, wait, escalate to SIGTERM and SIGKILL; return the exit status."""
        for s, wait in ((sig, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if self.popen.poll() is not None:
                break
            try:
                os.kill(self.popen.pid, s)
            except ProcessLookupError:
                break
            try:
                self.popen.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        code = self.popen.wait()
        self._log.close()
        return code

    def record(self):
        return {'argv': self.argv, 'pid': self.popen.pid, 'exit': self.popen.poll(),
                'log': self.log_path}


def wait_for(predicate, timeout, what, procs, period=0.05):
    """Poll ``predicate()`` until true; fail on the deadline or when a process died."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        for p in procs:
            if not p.alive():
                raise RunFailed(f'{p.label} exited with status {p.returncode} while waiting '
                                f'for {what}: {p.last_line()}')
        if time.monotonic() > deadline:
            raise RunFailed(f'timed out after {timeout:g} s waiting for {what}')
        time.sleep(period)


def split_name(fqn):
    ns, _, name = fqn.rpartition('/')
    return name, ns or '/'


def published_topics(node, fqn):
    """Non-hidden topics the node ``fqn`` publishes (None while it is not in the graph)."""
    name, ns = split_name(fqn)
    if (name, ns) not in node.get_node_names_and_namespaces():
        return None
    try:
        pubs = node.get_publisher_names_and_types_by_node(name, ns)
    except Exception:  # noqa: B902 - the node left the graph between the two calls
        return None
    return sorted(t for t, _ in pubs if not any(p.startswith('_') for p in t.split('/')))


def wait_recorded(node, fqn, procs, timeout):
    """Wait until the recorder has matched every publisher of every topic ``fqn`` publishes.

    The topics come from the ROS graph (what ``fqn`` publishes), the matched counts from the
    recorder's ``~/status`` (:func:`dob_tools.bag.readiness.wait_recorder_ready`). Returns the
    topics.
    """
    topics = wait_for(lambda: published_topics(node, fqn), timeout,
                      f'the publishers of {fqn} in the ROS graph', procs)
    return wait_recorded_topics(node, topics, procs, timeout,
                                lambda: published_topics(node, fqn) or topics)


def wait_recorded_topics(node, topics, procs, timeout, refresh=None):
    """Wait until the recorder has matched every publisher the graph lists for ``topics``."""
    from dob_tools.bag.readiness import wait_recorder_ready

    deadline = time.monotonic() + timeout
    while True:
        try:
            wait_recorder_ready(node, topics, min(2.0, timeout), recorder=RECORDER)
            return topics
        except TimeoutError as err:
            for p in procs:
                if not p.alive():
                    raise RunFailed(f'{p.label} exited with status {p.returncode} while '
                                    f'waiting for the recorder: {p.last_line()}') from None
            if time.monotonic() > deadline:
                raise RunFailed(str(err)) from None
            if refresh is not None:
                topics = refresh()


def raise_priority(pid):
    """Give the recorder RECORDER_NICE if allowed (root); say what it got."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, RECORDER_NICE)
    except PermissionError:
        return f'nice {os.getpriority(os.PRIO_PROCESS, pid)} (not allowed to raise it)'
    return f'nice {RECORDER_NICE}'


def trigger(node, service, procs, timeout):
    """Call the simulator's ``~/start`` (std_srvs/Trigger); return its answer's message."""
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    client = node.create_client(Trigger, service)
    try:
        wait_for(lambda: client.service_is_ready(), timeout, f'the service {service}', procs)
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        try:
            fut = client.call_async(Trigger.Request())
            executor.spin_until_future_complete(fut, timeout_sec=timeout)
        finally:
            executor.remove_node(node)
            executor.shutdown()
        if not fut.done():
            raise RunFailed(f'{service} did not answer within {timeout:g} s')
        answer = fut.result()
        if not answer.success:
            raise RunFailed(f'{service} refused: {answer.message}')
        return answer.message
    finally:
        node.destroy_client(client)


def dump_parameters(node, fqn, timeout=20.0):
    """Every parameter of ``fqn`` through its ListParameters / GetParameters services."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(node, fqn)
    if not client.wait_for_services(timeout_sec=timeout):
        raise RunFailed(f'no parameter services of {fqn} within {timeout:g} s')
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    fut = client.list_parameters()
    executor.spin_until_future_complete(fut, timeout_sec=timeout)
    if not fut.done() or fut.result() is None:
        raise RunFailed(f'{fqn}: no answer to ListParameters')
    names = sorted(fut.result().result.names)
    fut = client.get_parameters(names)
    executor.spin_until_future_complete(fut, timeout_sec=timeout)
    executor.remove_node(node)
    executor.shutdown()
    if not fut.done() or fut.result() is None:
        raise RunFailed(f'{fqn}: no answer to GetParameters')
    out = {}
    for name, value in zip(names, fut.result().values):
        v = parameter_value_to_python(value)
        out[name] = list(v) if hasattr(v, '__len__') and not isinstance(v, str) else v
    return out
