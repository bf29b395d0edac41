# dob_tools/experiments/runner.py - console script `run_experiments`: execute experiment files.
"""Run the experiments of one or more experiment files as ROS processes, recorded as MCAP bags.

Usage::

    run_experiments FILE [FILE ...] --out DIR [--set NAME=VALUE] [--jobs N] [--only NAME]
                    [--rate HZ] [--timing lockstep|realtime] [--composition composed|separate]
                    [--domain-base ID] [--list] [--overwrite]

Every run is executed by a worker process of its own, in a ROS domain of its own
(``--domain-base`` + index), with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` bound to loopback
(:func:`dob_common.dds.loopback_env`); ``--jobs N``
runs N of them side by side (default: the number of cores). A worker starts the recorder, the
controller and the simulator: composed (default for lockstep runs) in one process and one
executor (``ros2 run dob_tools compose``), separate (default for real-time runs) each as a
process of its own; every node process is a process group of its own and ends when the worker
dies, even by SIGKILL. The worker waits for readiness on the ROS graph (never on log wording):

1. the recorder's node is in the graph;
2. the controller's parameter services answer; its live parameters are dumped (GetParameters)
   into the sidecar, so that the report shows what was actually loaded;
3. the simulator starts with ``start_on_trigger:=true``: it publishes nothing and does not
   step;
4. the worker waits until the recorder has matched every publisher of every topic the
   controller and the simulator publish (the graph's publishers against the recorder's
   ``~/status``), then calls the simulator's ``~/start``: the loop's first state is offered
   only now, so the first recorded message of each loop topic carries the run's first stamp;
5. a ``swap`` of a lockstep run is sent before the start with ``set_profile --switch-at`` (the
   controller's ``switch_at``: live at the first state stamped at or after ``at``), of a real-time
   run with ``set_profile --at-time``; its exit status is checked (a refused swap fails the run
   with the controller's reason).

Every exit status is checked: a dead or failing node, a refused swap or a missed readiness
deadline fails the run with its reason. Each run writes ``DIR/<name>/`` (the bag),
``DIR/<name>.json`` (the sidecar, JSON: the run's entry, the processes and their arguments and
exit statuses, the live parameters at start and end, the first stamp and count of every
recorded topic) and ``DIR/logs/<name>/*.log``; ``DIR/experiments.json`` lists all runs.
An ``--out`` that already holds results (``experiments.json``, a run's bag or sidecar) is
refused unless ``--overwrite`` is given; the sidecars and the index are written all or nothing
(temporary file, fsync, rename), so a full or read-only disk ends with one line and leaves no
file that claims success.
"""

import argparse
import concurrent.futures
import json
import os
import signal
import subprocess
import sys
import threading
import time

from dob_common.dds import discovery_range, loopback_env
from dob_common.files import check_regular, InputFileError, MAX_YAML_BYTES, write_atomic

from dob_tools.experiments.plan import (controller_args, controller_joints, PlanError,
                                        recorder_args, simulator_args, simulator_joints)
from dob_tools.experiments.schema import ExperimentFileError, load_experiment_files

__all__ = ['main', 'run_one']


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line and status 2 (no usage block)."""

    def error(self, message):
        self.exit(2, f'{self.prog}: error: {message} (see --help)\n')


SIDECAR_FORMAT = 'dob_experiment_sidecar/1'
CONTROLLER = '/dob_controller'
SIMULATOR = '/flexible_arm_sim'
RECORDER = '/dob_recorder'
RECORDER_CLASS = 'dob_tools.recorder_node:RecorderNode'
CONTROLLER_CLASS = 'dob_controller.controller_node:ControllerNode'
SIMULATOR_CLASS = 'flexible_arm_sim.sim_node:SimNode'
#: The controller's parameter services in a composed run: served in the container's process
#: Topics whose first recorded message must carry the run's first stamp (0 s).
LOOP_TYPES = ('sensor_msgs/msg/JointState', 'rosgraph_msgs/msg/Clock',
              'dob_msgs/msg/ControllerState')


class RunFailed(Exception):
    """A run failed; the message is the one-line reason."""


# ---------------------------------------------------------------------------------------------
# Processes

def _executable(package, name):
    from ament_index_python.packages import get_package_prefix, PackageNotFoundError
    try:
        path = os.path.join(get_package_prefix(package), 'lib', package, name)
    except PackageNotFoundError:
        raise RunFailed(f'package {package} not found: build the workspace') from None
    if not os.access(path, os.X_OK):
        raise RunFailed(f'{path} is not an installed executable: build the workspace')
    return path


PR_SET_PDEATHSIG = 1      # <linux/prctl.h>


def _ends_with_parent():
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


class _Proc:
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
                                      start_new_session=True, preexec_fn=_ends_with_parent())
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


# ---------------------------------------------------------------------------------------------
# Graph readiness

def _wait(predicate, timeout, what, procs, period=0.05):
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


def _split(fqn):
    ns, _, name = fqn.rpartition('/')
    return name, ns or '/'


def _published_topics(node, fqn):
    """Non-hidden topics the node ``fqn`` publishes (None while it is not in the graph)."""
    name, ns = _split(fqn)
    if (name, ns) not in node.get_node_names_and_namespaces():
        return None
    try:
        pubs = node.get_publisher_names_and_types_by_node(name, ns)
    except Exception:  # noqa: B902 - the node left the graph between the two calls
        return None
    return sorted(t for t, _ in pubs if not any(p.startswith('_') for p in t.split('/')))


def _wait_recorded(node, fqn, procs, timeout):
    """Wait until the recorder has matched every publisher of every topic ``fqn`` publishes.

    The topics come from the ROS graph (what ``fqn`` publishes), the matched counts from the
    recorder's ``~/status`` (:func:`dob_tools.bag.readiness.wait_recorder_ready`). Returns the
    topics.
    """
    topics = _wait(lambda: _published_topics(node, fqn), timeout,
                   f'the publishers of {fqn} in the ROS graph', procs)
    return _wait_recorded_topics(node, topics, procs, timeout,
                                 lambda: _published_topics(node, fqn) or topics)


def _wait_recorded_topics(node, topics, procs, timeout, refresh=None):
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


def _raise_priority(pid):
    """Give the recorder RECORDER_NICE if allowed (root); say what it got."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, RECORDER_NICE)
    except PermissionError:
        return f'nice {os.getpriority(os.PRIO_PROCESS, pid)} (not allowed to raise it)'
    return f'nice {RECORDER_NICE}'


def _trigger(node, service, procs, timeout):
    """Call the simulator's ``~/start`` (std_srvs/Trigger); return its answer's message."""
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    client = node.create_client(Trigger, service)
    try:
        _wait(lambda: client.service_is_ready(), timeout, f'the service {service}', procs)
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


def _dump_parameters(node, fqn, timeout=20.0):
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


# ---------------------------------------------------------------------------------------------
# The bag as recorded

def bag_summary(bag_dir):
    """First header stamp (by reception order) and count of every recorded topic.

    Returns
    -------
    dict
        ``topic -> {'type', 'count', 'first_stamp'}`` (``first_stamp`` [s] or None for types
        without a stamp).
    """
    import glob

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    files = sorted(glob.glob(os.path.join(bag_dir, '*.mcap')))
    if not files:
        raise RunFailed(f'the recorder wrote no .mcap file into {bag_dir}')
    out = {}
    with open(files[0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts if summary and summary.statistics \
            else {}
        channels = summary.channels if summary else {}
        for cid, ch in channels.items():
            schema = summary.schemas.get(ch.schema_id)
            out[ch.topic] = {'type': schema.name if schema else '', 'count': counts.get(cid, 0),
                             'first_stamp': None}
        pending = {t for t, v in out.items() if v['count']}
        for _schema, channel, _message, msg in reader.iter_decoded_messages(
                log_time_order=True):
            if channel.topic not in pending:
                continue
            pending.discard(channel.topic)
            stamp = getattr(getattr(msg, 'header', None), 'stamp', None) or getattr(
                msg, 'clock', None)
            if stamp is not None:
                out[channel.topic]['first_stamp'] = stamp.sec + 1e-9 * stamp.nanosec
            if not pending:
                break
    return out


# ---------------------------------------------------------------------------------------------
# One run (worker process)

#: Niceness of the loop's nodes (the recorder must never fall behind the lockstep loop).
LOOP_NICE = 10
#: Niceness of the recorder where the user may raise priorities (root), else left as is.
RECORDER_NICE = -5

#: Attempts of a run whose bag misses the start or samples of the loop (lockstep: identical).
ATTEMPTS = 3


def run_one(run, out_dir, domain, attempts=ATTEMPTS):
    """Execute one run in this process's ROS domain; write its sidecar; return it.

    A run whose bag lacks the loop's first stamp or some messages of a loop topic (a recorder
    that matched late, fell behind or lost a tail) is run again, up to ``attempts`` times in
    all, and fails if it never records completely; the sidecar lists every attempt and why it
    was repeated.

    Parameters
    ----------
    run : dict
        A run of :func:`dob_tools.experiments.schema.load_experiment_files`.
    out_dir : str
        Output directory: ``<name>/`` bag, ``<name>.json`` sidecar, ``logs/<name>/``.
    domain : int
        ROS domain id of this run (also set in the environment by the caller).
    attempts : int
        Attempts at most.

    Returns
    -------
    dict
        The sidecar; ``status`` is ``ok`` or ``failed`` with ``reason``.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    name = run['name']
    car_path = os.path.join(out_dir, f'{name}.json')
    if os.path.exists(car_path):
        os.remove(car_path)
    t0 = time.monotonic()
    history = []
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f'run_experiments_{domain}', context=ctx,
                             start_parameter_services=False)
    try:
        for k in range(1, attempts + 1):
            car = _attempt(node, run, out_dir, domain)
            incomplete = _incomplete(run, car) if car['status'] == 'ok' else None
            history.append({'attempt': k, 'status': car['status'],
                            'reason': car['reason'] or incomplete, 'wall_s': car['wall_s']})
            if car['status'] != 'ok' or not incomplete:
                break
            car['status'], car['reason'] = 'failed', f'bag incomplete: {incomplete}'
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    car['attempts'] = history
    car['wall_s'] = time.monotonic() - t0
    write_atomic(car_path, json.dumps(car, indent=1, default=str))
    return car


def _incomplete(run, car):
    """Why the bag of a finished attempt is not complete (None when it is)."""
    why = []
    if not car['loop_start']['complete']:
        why.append(f'first recorded stamps {car["loop_start"]["late"]} s instead of 0')
    expected = int(round(float(run['duration']) * float(run['rate_hz']))) + 1
    # every loop topic, not only the controller's: a simulator process that ends at once after
    # its last state can take the tail of its topics with it before the recorder has it (seen:
    # 985 of 1001 states recorded, nothing counted lost - a missing tail has no gap)
    for topic, entry in sorted(car['topics'].items()):
        if entry['type'] in LOOP_TYPES and entry['count'] < expected:
            why.append(f'{entry["count"]} of {expected} {topic} messages recorded')
    return '; '.join(why) or None


def _attempt(node, run, out_dir, domain):
    """One attempt of a run: start, wait for readiness, supervise, stop, check; the sidecar."""
    import shutil

    name = run['name']
    bag = os.path.join(out_dir, name)
    logs = os.path.join(out_dir, 'logs', name)
    shutil.rmtree(bag, ignore_errors=True)
    os.makedirs(logs, exist_ok=True)
    composed = composition(run) == 'composed'
    car = {'format': SIDECAR_FORMAT, 'name': name, 'figure': run['figure'],
           'profile': run['profile'], 'side': run['side'], 'run': run,
           'source': run.get('source'), 'domain': domain,
           'discovery_range': discovery_range(os.environ),
           'controller_params': run['controller_params'], 'bag': bag, 'status': 'failed',
           'reason': None, 'processes': {}, 'live_parameters': {}, 'swap_result': None,
           'topics': {}, 'start_order': None, 'composition': composition(run)}
    t0 = time.monotonic()
    procs = {}
    try:
        sim_joints = simulator_joints(run)
        ctl_joints = controller_joints(run)
        car['joints'] = {'controller': ctl_joints, 'simulator': sim_joints}
        ctl_args = controller_args(run, ctl_joints)
        # the simulator waits for ~/start (start_on_trigger): no state, no /clock and no step
        # before the recorder has matched every publisher of both loop nodes, so the first
        # recorded message of every loop topic is the run's first
        sim_args = simulator_args(run, sim_joints) + ['-p', 'start_on_trigger:=true']
        rec_args = recorder_args(bag)

        def start(label, argv):
            # separate processes: the loop's nodes run at a lower priority than the recorder:
            # on a loaded machine the lockstep loop slows down instead of the recorder falling
            # behind it (results do not depend on it; the recorder keeps every message)
            if label in ('controller', 'simulator') and LOOP_NICE and shutil.which('nice'):
                argv = ['nice', '-n', str(LOOP_NICE)] + argv
            procs[label] = _Proc(label, argv, os.path.join(logs, f'{label}.log'))
            if label == 'recorder':
                car['recorder_priority'] = _raise_priority(procs[label].popen.pid)
            return procs[label]

        if composed:
            # one process, one executor: the recorder (built first, finished last), the
            # controller (its parameter services answered in this process) and the simulator
            start('nodes', [_executable('dob_tools', 'compose'), RECORDER_CLASS] + rec_args
                  + ['--', CONTROLLER_CLASS] + ctl_args
                  + ['--', SIMULATOR_CLASS] + sim_args)
            car['start_order'] = ['recorder', 'controller', 'simulator', 'trigger']
        else:
            start('recorder', [_executable('dob_tools', 'recorder_node')] + rec_args)
        _wait(lambda: _split(RECORDER) in node.get_node_names_and_namespaces(), 60.0,
              'the recorder node', list(procs.values()))
        car['recorded_before_start'] = {}
        if not composed:
            start('controller', [_executable('dob_controller', 'controller_node')] + ctl_args)
        car['live_parameters']['start'] = _wait_params(node, procs)
        if run['swap'] is not None:
            # lockstep: scheduled before the start with the controller's switch_at (live at the
            # first state stamped at or after `at`: the same instant in every run); real time
            # (stamps of the wall clock): a live request once /clock reaches `at`, as on an arm
            sw = run['swap']
            scheduled = run['timing'] == 'lockstep'
            sp = start('set_profile', [_executable('dob_tools', 'set_profile'), '--node',
                                       CONTROLLER, '--profile', sw['to'],
                                       '--switch-at' if scheduled else '--at-time',
                                       repr(float(sw['at'])), '--timeout', '120'])
            if scheduled:
                _swap_result(car, run, sp, 180.0)
        if not composed:
            start('simulator', [_executable('flexible_arm_sim', 'sim_node')] + sim_args)
            car['start_order'] = ['controller', 'simulator', 'trigger']
        for label, fqn in (('controller', CONTROLLER), ('simulator', SIMULATOR)):
            car['recorded_before_start'][label] = _wait_recorded(
                node, fqn, list(procs.values()), 60.0)
        car['start'] = _trigger(node, SIMULATOR + '/start', list(procs.values()), 60.0)
        car['startup_s'] = time.monotonic() - t0
        _supervise(node, run, procs, composed)
        if 'set_profile' in procs and car['swap_result'] is None:
            _swap_result(car, run, procs['set_profile'], 30.0)
        car['live_parameters']['end'] = _dump_parameters(node, CONTROLLER)
        for label in ('nodes',) if composed else ('controller', 'recorder'):
            code = procs[label].stop(timeout=30.0)
            if code != 0:
                raise RunFailed(f'{label} ended with status {code} on SIGINT: '
                                f'{procs[label].last_line()}')
        car['topics'] = bag_summary(bag)
        car['loop_start'] = _loop_start(car['topics'])
        car['status'] = 'ok'
    except (RunFailed, PlanError) as err:
        car['reason'] = str(err)
    except KeyboardInterrupt:
        car['reason'] = 'interrupted'
        raise
    except Exception as err:  # noqa: B902 - an internal error still writes the sidecar
        car['reason'] = f'runner error: {type(err).__name__}: {err}'
    finally:
        for p in procs.values():
            if p.alive():
                p.stop()
        car['processes'] = {k: p.record() for k, p in procs.items()}
        car['wall_s'] = time.monotonic() - t0
    return car


def composition(run):
    """``composed`` or ``separate``: the run's key, else composed for lockstep runs."""
    return run.get('composition') or ('composed' if run['timing'] == 'lockstep' else 'separate')


def _swap_result(car, run, sp, timeout):
    """Wait for the swap's ``set_profile``; record its outcome; fail the run if it failed."""
    sw = run['swap']
    try:
        sp.popen.wait(timeout)
    except subprocess.TimeoutExpired:
        raise RunFailed(f'swap to {sw["to"]!r} at {sw["at"]:g} s did not happen (set_profile: '
                        f'{sp.last_line()})') from None
    car['swap_result'] = {'exit': sp.returncode, 'message': sp.last_line()}
    if sp.returncode != 0:
        raise RunFailed(f'swap to {sw["to"]!r} failed (set_profile exit {sp.returncode}): '
                        f'{sp.last_line()}')


def _wait_params(node, procs):
    """Return the controller's live parameters once its services answer."""
    procs_list = list(procs.values())
    _wait(lambda: _published_topics(node, CONTROLLER) is not None, 60.0,
          'the controller node', procs_list)
    return _dump_parameters(node, CONTROLLER, timeout=60.0)


def _supervise(node, run, procs, composed):
    """Wait for the simulator to end the run; fail if a node process dies or the run stalls.

    Composed, the simulator has ended when its node leaves the graph (the container goes on
    until every node has finished); separate, when its process ends.
    """
    limit = 120.0 + 20.0 * float(run['duration'])
    deadline = time.monotonic() + limit
    sim = procs['nodes' if composed else 'simulator']
    watched = ('nodes',) if composed else ('controller', 'recorder')

    def running():
        if composed:
            return _split(SIMULATOR) in node.get_node_names_and_namespaces()
        return sim.alive()
    while running():
        for label in watched:
            p = procs[label]
            if not p.alive():
                raise RunFailed(f'{label} died (status {p.returncode}) during the run: '
                                f'{p.last_line()}')
        sp = procs.get('set_profile')
        if sp is not None and not sp.alive() and sp.returncode != 0:
            raise RunFailed(f'swap to {run["swap"]["to"]!r} failed (set_profile exit '
                            f'{sp.returncode}): {sp.last_line()}')
        if time.monotonic() > deadline:
            raise RunFailed(f'the simulator did not end the run within {limit:g} s wall')
        time.sleep(0.2)
    if composed and not sim.alive():
        raise RunFailed(f'the composed nodes ended with status {sim.returncode} before the '
                        f'end of the run: {sim.last_line()}')
    if not composed and sim.returncode != 0:
        raise RunFailed(f'simulator ended with status {sim.returncode}: {sim.last_line()}')


def _loop_start(topics):
    """Whether every loop topic's first recorded message has the run's first stamp (0 s)."""
    loop = {t: v['first_stamp'] for t, v in topics.items()
            if v['type'] in LOOP_TYPES and v['count']}
    late = {t: s for t, s in loop.items() if s is None or s > 0.0}
    return {'complete': bool(loop) and not late, 'first_stamps': loop, 'late': late}


# ---------------------------------------------------------------------------------------------
# Scheduling

def _worker_main(plan_path):
    with open(plan_path, encoding='utf-8') as f:
        plan = json.load(f)
    try:
        car = run_one(plan['run'], plan['out'], plan['domain'], plan.get('attempts', ATTEMPTS))
    except KeyboardInterrupt:
        print(f'{plan["run"]["name"]}: interrupted', file=sys.stderr)
        return 130
    if car['status'] != 'ok':
        print(f'{car["name"]}: {car["reason"]}', file=sys.stderr)
        return 1
    return 0


def _domain(base, index):
    return (base - 1 + index) % 232 + 1


class _Scheduler:
    """Run workers side by side; forward SIGINT/SIGTERM to them by PID."""

    def __init__(self, runs, out, jobs, domain_base, attempts=ATTEMPTS):
        self.runs, self.out, self.jobs, self.base = runs, out, jobs, domain_base
        self.attempts = attempts
        self.lock = threading.Lock()
        self.live = {}
        self.stopping = False
        self.done = 0

    def _one(self, index, run):
        domain = _domain(self.base, index)
        plan = os.path.join(self.out, 'logs', run['name'], 'plan.json')
        os.makedirs(os.path.dirname(plan), exist_ok=True)
        with open(plan, 'w', encoding='utf-8') as f:
            json.dump({'run': run, 'out': self.out, 'domain': domain,
                       'attempts': self.attempts}, f, indent=1)
        env = loopback_env(dict(os.environ, ROS_DOMAIN_ID=str(domain),
                                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1'))
        env.pop('ROS_LOCALHOST_ONLY', None)
        env.pop('ROS_STATIC_PEERS', None)
        t0 = time.monotonic()
        with self.lock:
            if self.stopping:
                return {'name': run['name'], 'status': 'failed', 'reason': 'interrupted'}
            print(f'   start {run["name"]} (domain {domain})', flush=True)
            proc = subprocess.Popen(
                [sys.executable, '-m', 'dob_tools.experiments.runner', '--worker', plan],
                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                start_new_session=True, preexec_fn=_ends_with_parent())
            self.live[proc.pid] = proc
        output = proc.communicate()[0]
        with self.lock:
            del self.live[proc.pid]
            self.done += 1
            done = self.done
        car_path = os.path.join(self.out, f'{run["name"]}.json')
        try:
            with open(car_path, encoding='utf-8') as f:
                car = json.load(f)
        except (OSError, ValueError):
            car = {'status': 'failed', 'reason': f'worker exit {proc.returncode}, no sidecar: '
                                                 + (output.strip().splitlines() or [''])[-1]}
        wall = time.monotonic() - t0
        status = 'ok' if car.get('status') == 'ok' and proc.returncode == 0 else 'failed'
        note = ''
        if status == 'ok' and not car.get('loop_start', {}).get('complete', False):
            note = f' (first stamps late: {car.get("loop_start", {}).get("late")})'
        print(f'   [{done}/{len(self.runs)}] {run["name"]}: '
              f'{status if status == "ok" else "FAILED: " + str(car.get("reason"))} '
              f'({wall:.0f} s wall, {car.get("composition", "?")}'
              + (f', start-up {car["startup_s"]:.1f} s' if car.get('startup_s') else '')
              + f'){note}', flush=True)
        return {'name': run['name'], 'status': status, 'reason': car.get('reason'),
                'domain': domain, 'wall_s': wall, 'sidecar': car_path}

    def interrupt(self, signum, _frame):
        with self.lock:
            self.stopping = True
            for pid in list(self.live):
                try:
                    os.kill(pid, signal.SIGINT)
                except ProcessLookupError:
                    pass

    def run(self):
        with concurrent.futures.ThreadPoolExecutor(max_workers=self.jobs) as pool:
            futures = [pool.submit(self._one, i, r) for i, r in enumerate(self.runs)]
            return [f.result() for f in futures]


def _unreadable(paths):
    """Return ``'<path>: reason'`` of the first path that is not a readable regular file."""
    for path in paths:
        try:
            check_regular(path, MAX_YAML_BYTES)
        except InputFileError as err:
            return str(err)
    return None


def _check_out(out, runs, overwrite):
    """Return why ``out`` cannot take these runs' results (None: it can; it then exists)."""
    if os.path.lexists(out) and not os.path.isdir(out):
        return f'{out}: exists and is not a directory'
    held = [n for n in ('experiments.json',) if os.path.lexists(os.path.join(out, n))]
    for r in runs:
        held += [n for n in (r['name'], f'{r["name"]}.json')
                 if os.path.lexists(os.path.join(out, n))]
    if held and not overwrite:
        more = f' and {len(held) - 4} more' if len(held) > 4 else ''
        return (f'{out}: holds results ({", ".join(held[:4])}{more}); give --overwrite to '
                'replace them, or another --out')
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as err:
        return f'{out}: cannot create ({err.strerror or err})'
    if not os.access(out, os.W_OK | os.X_OK):
        return f'{out}: not writable'
    return None


def main(argv=None):
    """Entry point of ``run_experiments``; returns the exit status.

    0: every run ok; 1: a run failed (its reason is printed); 2: bad arguments or a malformed
    experiment file (one line per problem); 130: interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ['--worker'] and len(argv) == 2:
        return _worker_main(argv[1])
    parser = _Parser(prog='run_experiments',
                     description=__doc__.splitlines()[0])
    parser.add_argument('files', nargs='+', help='experiment files (dob_experiments/1)')
    parser.add_argument('--out', help='output directory (bags, sidecars, logs)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='value of ${NAME} in the files (e.g. design_dir=results/design)')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                        help='runs side by side, each in its own ROS domain (default: cores)')
    parser.add_argument('--only', action='append', default=[], metavar='NAME',
                        help='run only these runs (repeatable)')
    parser.add_argument('--rate', type=float, default=None, help='rate_hz of every run')
    parser.add_argument('--timing', choices=('lockstep', 'realtime'), default=None,
                        help='timing of every run')
    parser.add_argument('--composition', choices=('composed', 'separate'), default=None,
                        help='composition of every run: its nodes in one process (composed) '
                             "or a process each (default: the run's, else composed for "
                             'lockstep, separate for realtime)')
    parser.add_argument('--domain-base', type=int, default=None,
                        help='ROS domain of the first run; run i gets base + i (default: '
                             '$ROS_DOMAIN_ID, else 100)')
    parser.add_argument('--attempts', type=int, default=ATTEMPTS,
                        help='attempts of a run whose bag misses the start or samples of the '
                             f'loop (default {ATTEMPTS})')
    parser.add_argument('--list', action='store_true', help='print the runs and exit')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace the results an --out already holds (refused without)')
    args = parser.parse_args(argv)
    variables = {}
    for item in args.set:
        key, sep, value = item.partition('=')
        if not sep or not key:
            print(f'run_experiments: error: --set {item!r}: expected NAME=VALUE',
                  file=sys.stderr)
            return 2
        variables[key] = value
    if args.attempts < 1:
        print(f'run_experiments: error: --attempts must be >= 1, got {args.attempts}',
              file=sys.stderr)
        return 2
    if args.jobs < 1:
        print(f'run_experiments: error: --jobs must be >= 1, got {args.jobs}', file=sys.stderr)
        return 2
    if args.rate is not None and not 1.0 <= args.rate <= 20000.0:
        print(f'run_experiments: error: --rate must be in [1, 20000] Hz, got {args.rate:g}',
              file=sys.stderr)
        return 2
    try:
        doc = load_experiment_files(args.files, variables)
    except ExperimentFileError as err:
        for line in err.problems:
            print(f'run_experiments: error: {line}', file=sys.stderr)
        return 2
    runs = doc['runs']
    if args.only:
        names = {r['name'] for r in runs}
        unknown = [n for n in args.only if n not in names]
        if unknown:
            print(f'run_experiments: error: --only {", ".join(unknown)}: no such run '
                  f'(runs: {", ".join(sorted(names))})', file=sys.stderr)
            return 2
        runs = [r for r in runs if r['name'] in args.only]
    for r in runs:
        if args.rate is not None:
            r['rate_hz'] = args.rate
        if args.timing is not None:
            r['timing'] = args.timing
        if args.composition is not None:
            r['composition'] = args.composition
    if args.list:
        for r in runs:
            print(f'{r["name"]}: figure {r["figure"]}, profile {r["profile"]}, '
                  f'{r["duration"]:g} s, {r["timing"]} at {r["rate_hz"]:g} Hz, '
                  f'params {", ".join(r["controller_params"])}')
        return 0
    if not args.out:
        print('run_experiments: error: --out DIR is required', file=sys.stderr)
        return 2
    bad = _unreadable(sorted({p for r in runs for p in r['controller_params']}))
    if bad:
        print(f'run_experiments: error: parameter file {bad}', file=sys.stderr)
        return 2
    base = args.domain_base
    if base is None:
        try:
            base = int(os.environ.get('ROS_DOMAIN_ID', '100'))
        except ValueError:
            base = 100
    if not 0 <= base <= 232:
        print(f'run_experiments: error: --domain-base must be in 0..232, got {base}',
              file=sys.stderr)
        return 2
    out = os.path.abspath(args.out)
    refused = _check_out(out, runs, args.overwrite)
    if refused:
        print(f'run_experiments: error: --out {refused}', file=sys.stderr)
        return 2
    jobs = min(args.jobs, len(runs))
    print(f'run_experiments: {len(runs)} run(s) from {", ".join(doc["sources"])}, {jobs} side by '
          f'side, ROS domains {_domain(base, 0)}..{_domain(base, len(runs) - 1)}, '
          f'output {out}', flush=True)
    sched = _Scheduler(runs, out, jobs, base, args.attempts)
    old = {s: signal.signal(s, sched.interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    t0 = time.monotonic()
    try:
        results = sched.run()
        wall = time.monotonic() - t0
        write_atomic(os.path.join(out, 'experiments.json'), json.dumps(
            {'format': 'dob_experiment_index/1', 'sources': doc['sources'], 'jobs': jobs,
             'wall_s': wall, 'runs': results}, indent=1))
    except OSError as err:
        print(f'run_experiments: error: {err.filename or out}: {err.strerror or err} (no '
              'index written)', file=sys.stderr)
        return 1
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    failed = [r for r in results if r['status'] != 'ok']
    print(f'run_experiments: {len(results) - len(failed)}/{len(results)} ok in {wall:.0f} s '
          f'wall ({jobs} side by side)', flush=True)
    if sched.stopping:
        return 130
    for r in failed:
        print(f'run_experiments: {r["name"]} failed: {r["reason"]}', file=sys.stderr)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
