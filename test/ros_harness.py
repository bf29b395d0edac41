"""Process-level test harness: isolated ROS domains, nodes as real processes, clean stops.

Every ROS process started here runs with LOCALHOST discovery bound to loopback
(:func:`dob_common.dds.loopback_env`) and the
``ROS_DOMAIN_ID`` of the test run (chosen once per pytest process, see :func:`domain_id`), is
started in its own process group, and is stopped by its PID with SIGINT (then SIGTERM, then
SIGKILL). Its stdout/stderr go to a log file that is printed when the test fails.
"""

import os
import signal
import subprocess
import sys
import tempfile
import time

__all__ = ['WORKSPACE', 'domain_id', 'next_domain', 'ros_env', 'NodeProcess',
           'installed_executable', 'wait_for', 'closed_after']

WORKSPACE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

_DOMAIN = None


def _worker():
    """Return ``(index, count)`` of this pytest-xdist worker; ``(0, 1)`` without xdist."""
    name = os.environ.get('PYTEST_XDIST_WORKER', '')
    if not name.startswith('gw'):
        return 0, 1
    return int(name[2:]), max(1, int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1')))


def _range():
    """Return ``(lo, size)``: this worker's domain ids are ``lo + 1 .. lo + size``."""
    index, count = _worker()
    size = 200 // count
    return index * size, size


def spare_domains(n=1):
    """Return the first of ``n`` consecutive domain ids after the current one, in this
    worker's range (for a test that starts runs on domains of their own)."""
    lo, size = _range()
    start = domain_id() + 1
    if start + n - 1 > lo + size:
        start = lo + 1
    return start


def domain_id():
    """Return the current test's ROS domain id (1..200; see :func:`next_domain`).

    The first one is ``DOB_TEST_DOMAIN_ID`` (else one from the pid, or under pytest-xdist from
    the run's id, which all its workers share), plus the xdist worker's index.
    """
    global _DOMAIN
    if _DOMAIN is None:
        env = os.environ.get('DOB_TEST_DOMAIN_ID')
        run = os.environ.get('PYTEST_XDIST_TESTRUNUID')
        if env:
            base = int(env)
        elif run:
            base = int(run, 16) % 200 + 1
        else:
            base = os.getpid() % 200 + 1
        lo, size = _range()
        _DOMAIN = lo + (base - 1) % size + 1
    return _DOMAIN


def next_domain():
    """Move to a fresh ROS domain id (called before every test) and return it.

    A fresh domain per test keeps whatever an earlier test left running (a process still
    shutting down, a late sample) out of the next test's graph.
    Under pytest-xdist with N workers each worker has a range of its own (200 // N ids), so no
    two workers share a domain, also not the spare ones a test takes (:func:`spare_domains`).
    """
    global _DOMAIN
    lo, size = _range()
    _DOMAIN = lo + (domain_id() - lo) % size + 1
    os.environ['ROS_DOMAIN_ID'] = str(_DOMAIN)
    return _DOMAIN


def ros_env(extra=None):
    """Return an environment for a child ROS process: LOCALHOST discovery, our domain id.

    LOCALHOST goes through the workspace's Fast DDS profile (:func:`dob_common.dds.
    loopback_env`; not with ``DOB_DDS_LOOPBACK=0``), so every socket the process binds is on
    127.0.0.1; an ``extra`` that sets ``ROS_AUTOMATIC_DISCOVERY_RANGE`` to another range is left
    as given.
    """
    from dob_common.dds import loopback_env
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id())
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    if extra:
        env.update(extra)
    return loopback_env(env)


def installed_executable(package, executable):
    """Return the path of ``install/<package>/lib/<package>/<executable>`` (what ros2 run runs)."""
    from ament_index_python.packages import get_package_prefix
    path = os.path.join(get_package_prefix(package), 'lib', package, executable)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path} is not an installed executable; build the workspace')
    return path


def wait_for(predicate, timeout, period=0.02):
    """Poll ``predicate()`` until it is true or ``timeout`` [s] passes; return its last value."""
    deadline = time.monotonic() + timeout
    value = predicate()
    while not value and time.monotonic() < deadline:
        time.sleep(period)
        value = predicate()
    return value


def closed_after(factory):
    """Yield a maker ``make(**kwargs) -> factory(**kwargs)``; then close all it made.

    The body of a fixture that hands a test as many rigs as it asks for: ``yield from
    closed_after(lambda **kw: Rig(context, **kw))``.
    """
    made = []

    def make(**kwargs):
        made.append(factory(**kwargs))
        return made[-1]
    yield make
    for obj in made:
        obj.close()


class NodeProcess:
    """One ROS node (or any command) as a child process with its own group and log file.

    Parameters
    ----------
    argv : list of str
        Command line. Use :func:`installed_executable` for nodes, ``sys.executable`` for scripts.
    name : str
        Label for the log file and failure reports.
    env : dict, optional
        Extra environment on top of :func:`ros_env`.
    """

    registry = []

    def __init__(self, argv, name, env=None, cwd=None):
        self.name = name
        self.argv = [str(a) for a in argv]
        fd, self.log_path = tempfile.mkstemp(prefix=f'dob-{name}-', suffix='.log')
        self._log = os.fdopen(fd, 'w')
        self.proc = subprocess.Popen(
            self.argv, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=ros_env(env), cwd=cwd, start_new_session=True)
        self.pid = self.proc.pid
        self.returncode = None
        NodeProcess.registry.append(self)

    @classmethod
    def python(cls, script, args, name, env=None):
        """Start ``script`` with this interpreter (helpers under test/helpers/)."""
        return cls([sys.executable, script] + list(args), name, env=env)

    def alive(self):
        """Return True while the process runs."""
        return self.proc.poll() is None

    def log(self):
        """Return everything the process printed so far."""
        self._log.flush()
        with open(self.log_path) as f:
            return f.read()

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Signal the process (by PID) and wait; escalate to SIGTERM, SIGKILL. Return the code."""
        if self.proc.poll() is None:
            for s, wait in ((sig, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
                try:
                    os.kill(self.pid, s)
                except ProcessLookupError:
                    break
                try:
                    self.proc.wait(wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
        self.returncode = self.proc.wait()
        if not self._log.closed:
            self._log.flush()
        return self.returncode

    def close(self):
        """Stop if running and close the log (the file is kept for failure reports)."""
        self.stop()
        if not self._log.closed:
            self._log.close()
