# dob_tools/experiments/runner.py - one run of an experiment: nodes, readiness, sidecar.
"""One run of an experiment file: its nodes, readiness, the start, the swap and the sidecar.

:func:`run_one` runs one entry (in the worker process the command line starts for it, in a ROS
domain of its own): the recorder, the controller and the simulator, composed in one process or
separate (:func:`composition`), supervised through :mod:`dob_tools.experiments.supervision`,
and writes the run's bag, sidecar and logs. The command line, the scheduling of workers and the
checks of ``--out`` are :mod:`dob_tools.experiments.cli`.
"""

import json
import os
import re
import subprocess
import time

from dob_common.dds import discovery_range
from dob_common.files import write_atomic

from dob_tools.experiments.plan import (controller_args, controller_joints, PlanError,
                                        recorder_args, simulator_args, simulator_joints)
from dob_tools.experiments.supervision import (dump_parameters, executable, Proc,
                                               published_topics, raise_priority, RECORDER,
                                               RunFailed, split_name, trigger, wait_for,
                                               wait_recorded)

__all__ = ['run_one', 'bag_summary', 'composition']


SIDECAR_FORMAT = 'dob_experiment_sidecar/1'
CONTROLLER = '/dob_controller'
SIMULATOR = '/flexible_arm_sim'
RECORDER_CLASS = 'dob_tools.bag.recorder:RecorderNode'
CONTROLLER_CLASS = 'dob_controller.controller_node:ControllerNode'
SIMULATOR_CLASS = 'flexible_arm_sim.sim_node:SimNode'
#: The controller's parameter services in a composed run: served in the container's process
#: Topics whose first recorded message must carry the run's first stamp (0 s).
LOOP_TYPES = ('sensor_msgs/msg/JointState', 'rosgraph_msgs/msg/Clock',
              'dob_msgs/msg/ControllerState')


# ---------------------------------------------------------------------------------------------
# The bag as recorded

def bag_summary(bag_dir):
    """First header stamp (by reception order) and count of every recorded topic.

    Read with the one bag reader (:func:`dob_tools.bag.reader.open_bag`).

    Returns
    -------
    dict
        ``topic -> {'type', 'count', 'first_stamp'}`` (``first_stamp`` [s] or None for types
        without a stamp).
    """
    from dob_tools.bag.errors import BagError
    from dob_tools.bag.reader import open_bag
    try:
        bag = open_bag(bag_dir)
        out = {}
        for t in bag.topics.values():
            out[t.name] = {'type': t.type, 'count': t.count, 'first_stamp': None}
            field = _stamp_field(t)
            if t.count and field:
                stamps = bag.columns(t.name, [field])[field]
                out[t.name]['first_stamp'] = int(stamps[0]) * 1e-9
    except BagError as err:
        raise RunFailed(f'the recorded bag cannot be read: {err}') from None
    return out


def _stamp_field(topic):
    """Return the stamp field of a recorded type (``header.stamp``, a Clock's ``clock``)."""
    if topic.type == 'rosgraph_msgs/msg/Clock':
        return 'clock'
    if re.search(r'^(std_msgs/)?Header header\b', (topic.definition or ('', ''))[1], re.M):
        return 'header.stamp'
    return None


# ---------------------------------------------------------------------------------------------
# One run (worker process)

#: Niceness of the loop's nodes (the recorder must never fall behind the lockstep loop).
LOOP_NICE = 10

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
            procs[label] = Proc(label, argv, os.path.join(logs, f'{label}.log'))
            if label == 'recorder':
                car['recorder_priority'] = raise_priority(procs[label].popen.pid)
            return procs[label]

        if composed:
            # one process, one executor: the recorder (built first, finished last), the
            # controller (its parameter services answered in this process) and the simulator
            start('nodes', [executable('dob_tools', 'compose'), RECORDER_CLASS] + rec_args
                  + ['--', CONTROLLER_CLASS] + ctl_args
                  + ['--', SIMULATOR_CLASS] + sim_args)
            car['start_order'] = ['recorder', 'controller', 'simulator', 'trigger']
        else:
            start('recorder', [executable('dob_tools', 'recorder_node')] + rec_args)
        wait_for(lambda: split_name(RECORDER) in node.get_node_names_and_namespaces(), 60.0,
                 'the recorder node', list(procs.values()))
        car['recorded_before_start'] = {}
        if not composed:
            start('controller', [executable('dob_controller', 'controller_node')] + ctl_args)
        car['live_parameters']['start'] = _wait_params(node, procs)
        if run['swap'] is not None:
            # lockstep: scheduled before the start with the controller's switch_at (live at the
            # first state stamped at or after `at`: the same instant in every run); real time
            # (stamps of the wall clock): a live request once /clock reaches `at`, as on an arm
            sw = run['swap']
            scheduled = run['timing'] == 'lockstep'
            sp = start('set_profile', [executable('dob_tools', 'set_profile'), '--node',
                                       CONTROLLER, '--profile', sw['to'],
                                       '--switch-at' if scheduled else '--at-time',
                                       repr(float(sw['at'])), '--timeout', '120'])
            if scheduled:
                _swap_result(car, run, sp, 180.0)
        if not composed:
            start('simulator', [executable('flexible_arm_sim', 'sim_node')] + sim_args)
            car['start_order'] = ['controller', 'simulator', 'trigger']
        # the nodes, and a set_profile still waiting (a scheduled one has ended, status 0)
        nodes = [p for k, p in procs.items() if k != 'set_profile' or car['swap_result'] is None]
        for label, fqn in (('controller', CONTROLLER), ('simulator', SIMULATOR)):
            car['recorded_before_start'][label] = wait_recorded(node, fqn, nodes, 60.0)
        car['start'] = trigger(node, SIMULATOR + '/start', nodes, 60.0)
        car['startup_s'] = time.monotonic() - t0
        _supervise(node, run, procs, composed)
        if 'set_profile' in procs and car['swap_result'] is None:
            _swap_result(car, run, procs['set_profile'], 30.0)
        car['live_parameters']['end'] = dump_parameters(node, CONTROLLER)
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
    wait_for(lambda: published_topics(node, CONTROLLER) is not None, 60.0,
             'the controller node', procs_list)
    return dump_parameters(node, CONTROLLER, timeout=60.0)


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
            return split_name(SIMULATOR) in node.get_node_names_and_namespaces()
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
