"""Experiments as data, end to end: run_experiments, the bags, the sidecars, the analysis.

Real processes (recorder, controller, simulator, set_profile) per run, each run in its own ROS
domain (from this test's domain) with LOCALHOST discovery; bags read back with the mcap library.
"""

import json
import os
import signal
import subprocess
import sys

from dob_tools.analysis import analyse, write_report
from dob_tools.experiments.runner import bag_summary
import pytest

from ros_harness import domain_id, ros_env, spare_domains, wait_for, WORKSPACE

pytestmark = pytest.mark.ros

DATA = os.path.join(os.path.dirname(__file__), 'data')
SHORT = os.path.join(DATA, 'experiments_short.yaml')
EXTRA = os.path.join(DATA, 'experiment_extra.yaml')
PAPER = os.path.join(WORKSPACE, 'src', 'dob_tools', 'config', 'experiments', 'paper.yaml')
LOOP = ('/joint_states', '/motor_states', '/clock', '/effort_command',
        '/dob_controller/controller_state')


def _run(args, base, timeout=600):
    cmd = [sys.executable, '-m', 'dob_tools.experiments.cli'] + [str(a) for a in args] + [
        '--domain-base', str(base), '--attempts', '5']
    return subprocess.run(cmd, env=ros_env(), capture_output=True, text=True, timeout=timeout)


def _metrics(out):
    return {name: e['joints'] for name, e in analyse(str(out))['experiments'].items()}


@pytest.mark.slow
def test_sequential_and_concurrent_runs_give_identical_metrics(tmp_path):
    """Lockstep: two runs one after the other and side by side (--jobs 2) are bit-identical."""
    runs = ['--only', 'step_motor_binomial', '--only', 'step_motor_optimal']
    seq, par = tmp_path / 'seq', tmp_path / 'par'
    res = _run([SHORT, '--out', seq, '--jobs', '1'] + runs, domain_id())
    assert res.returncode == 0, res.stdout + res.stderr
    res = _run([SHORT, '--out', par, '--jobs', '2'] + runs, spare_domains(2))
    assert res.returncode == 0, res.stdout + res.stderr
    ms, mp = _metrics(seq), _metrics(par)
    assert set(ms) == {'step_motor_binomial', 'step_motor_optimal'}
    for name in ms:
        assert set(ms[name]) == {'joint1', 'joint2'}
        for joint in ms[name]:
            assert ms[name][joint]['max_deviation'] > 1e-6     # the step moved the arm
        assert ms[name] == mp[name]                             # identical, not just close
    cars = {name: json.loads((par / f'{name}.json').read_text()) for name in ms}
    assert len({c['domain'] for c in cars.values()}) == 2       # a domain of its own each
    for name, car in cars.items():
        assert car['status'] == 'ok' and car['discovery_range'] == 'LOCALHOST'
        # nothing before the start is lost: the first recorded message of every loop topic
        # carries the run's first stamp, read from the bag by an independent reader
        topics = bag_summary(str(par / name))
        for topic in LOOP:
            assert topics[topic]['first_stamp'] == 0.0, (name, topic, topics[topic])
        assert topics['/dob_controller/controller_state']['count'] == 2 * 500 + 1
        # what was loaded, from the controller's parameter services
        live = car['live_parameters']['start']
        assert live['active_profile'] == car['profile']
        assert live['joint1.q_den'] == live[f'profile.{car["profile"]}.joint1.q_den']


@pytest.mark.slow
def test_a_refused_swap_fails_the_run_with_the_controllers_reason(tmp_path):
    res = _run([SHORT, '--out', tmp_path, '--only', 'refused_swap'], domain_id())
    assert res.returncode == 1
    car = json.loads((tmp_path / 'refused_swap.json').read_text())
    assert car['status'] == 'failed'
    assert 'swap' in car['reason'] and 'no_such_profile' in car['reason']
    assert car['processes']['set_profile']['exit'] == 1
    assert 'refused_swap failed' in res.stderr and 'Traceback' not in res.stderr
    # the analysis reports the failed run and exits non-zero, it does not hide it
    res = subprocess.run([sys.executable, '-m', 'dob_tools.analysis.cli', str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and 'refused_swap: run failed' in res.stderr


@pytest.mark.slow
def test_a_controller_that_refuses_to_start_fails_the_run(tmp_path):
    res = _run([SHORT, '--out', tmp_path, '--only', 'refused_start'], domain_id())
    assert res.returncode == 1
    car = json.loads((tmp_path / 'refused_start.json').read_text())
    assert car['status'] == 'failed'
    # composed (the default of a lockstep run): the container names the refusing node
    assert car['reason'].startswith('nodes exited with status 2'), car['reason']
    assert 'ControllerNode' in car['reason'] and 'kp' in car['reason'], car['reason']
    res = _run([SHORT, '--out', tmp_path / 'sep', '--only', 'refused_start',
                '--composition', 'separate'], spare_domains(1))
    assert res.returncode == 1
    car = json.loads((tmp_path / 'sep' / 'refused_start.json').read_text())
    assert car['reason'].startswith('controller exited with status'), car['reason']
    assert 'kp' in car['reason']


def _descendants(pid):
    """Return the PIDs of every living descendant of ``pid`` (from /proc; not zombies)."""
    children = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as f:
                fields = f.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if fields[0] != 'Z':
            children.setdefault(int(fields[1]), []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def _alive(pid):
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.parametrize('composition, node', [('composed', 'compose'),
                                               ('separate', 'sim_node')])
def test_the_nodes_of_a_run_end_when_the_runner_is_killed(tmp_path, composition, node):
    """SIGKILL of run_experiments: its worker and every node it started end (PDEATHSIG)."""
    # an hour of simulated time: the run cannot end by itself within the test
    long_run = tmp_path / 'long.yaml'
    long_run.write_text('format: dob_experiments/1\nparameter_files:\n'
                        '  paper: package://dob_controller/config/paper_dob.yaml\n'
                        'runs:\n  - {name: long, profile: binomial, duration: 3600.0, '
                        'rate_hz: 500.0, controller_params: [paper]}\n')
    cmd = [sys.executable, '-m', 'dob_tools.experiments.cli', long_run, '--out',
           tmp_path / 'out', '--composition', composition, '--domain-base', str(domain_id())]
    runner = subprocess.Popen([str(c) for c in cmd], env=ros_env(), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    pids = []
    try:
        def started():
            pids = _descendants(runner.pid)
            for pid in pids:
                try:
                    with open(f'/proc/{pid}/cmdline', 'rb') as f:
                        argv = f.read().split(b'\0')
                    # the executable itself (a worker's own argv says --composition composed)
                    if any(os.path.basename(a) == node.encode() for a in argv[:2]):
                        return pids
                except OSError:
                    pass
            return None
        pids = wait_for(started, 120.0, period=0.1) or []
        assert pids, 'the nodes of the run did not start'
        assert len(pids) >= 2                       # the worker and the nodes it started
        os.kill(runner.pid, signal.SIGKILL)
        runner.wait(10.0)
        assert wait_for(lambda: not any(_alive(p) for p in pids), 60.0), \
            [p for p in pids if _alive(p)]
    finally:                                        # what is left (a failure): by PID
        for pid in [runner.pid] + _descendants(runner.pid) + [p for p in pids if _alive(p)]:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _messages(bag):
    """``topic -> [each message, decoded: its repr]`` of the loop topics, read with rosbags.

    Decoded, not raw: the CDR padding bytes after a string or a bool are not part of the
    message (the serialiser leaves them as it finds them). A message equal to the one before
    it is left out: the simulator re-offers its first state until the controller answers
    (lockstep), and a controller in a process of its own answers it a few milliseconds later
    than one in the simulator's process. The controller's ``compute_time`` (wall time of its
    cycle) is set to 0.
    """
    import importlib

    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    def get_message(msgtype):                       # 'pkg/msg/Name' -> the rclpy class
        pkg, _, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in LOOP]
        out = {t: [] for t in LOOP}
        for conn, _, raw in reader.messages(connections=conns):
            msg = deserialize_message(bytes(raw), get_message(conn.msgtype))
            if conn.msgtype == 'dob_msgs/msg/ControllerState':
                msg.compute_time = 0.0
            text = repr(msg)
            if not out[conn.topic] or out[conn.topic][-1] != text:
                out[conn.topic].append(text)
    return out


@pytest.mark.slow
def test_composed_and_separate_runs_give_identical_metrics_and_bags(tmp_path):
    """Lockstep: the nodes in one process or a process each - the same numbers, bit for bit.

    The swap run included: its switch is scheduled (``switch_at``) before the start.
    """
    comp, sep = tmp_path / 'composed', tmp_path / 'separate'
    runs = ['--only', 'step_motor_binomial', '--only', 'swap_binomial_to_optimal']
    res = _run([SHORT, '--out', comp, '--jobs', '1'] + runs, domain_id())
    assert res.returncode == 0, res.stdout + res.stderr
    res = _run([SHORT, '--out', sep, '--jobs', '1', '--composition', 'separate'] + runs,
               spare_domains(2))
    assert res.returncode == 0, res.stdout + res.stderr
    cars = {m: json.loads((d / 'step_motor_binomial.json').read_text())
            for m, d in (('composed', comp), ('separate', sep))}
    assert [c['composition'] for c in cars.values()] == ['composed', 'separate']
    assert set(cars['composed']['processes']) == {'nodes'}
    assert {'recorder', 'controller', 'simulator'} <= set(cars['separate']['processes'])
    # the controller's parameter services answered in the composed process too
    live = {m: c['live_parameters'] for m, c in cars.items()}
    assert live['composed'] == live['separate'] and set(live['composed']) == {'start', 'end'}
    assert cars['composed']['live_parameters']['end']['active_profile'] == 'binomial'
    mc, ms = _metrics(comp), _metrics(sep)
    assert mc['step_motor_binomial']['joint1']['max_deviation'] > 1e-6
    assert mc == ms                                         # identical, not just close
    # the bags hold the same loop messages, byte for byte, complete from the first stamp
    bc = _messages(str(comp / 'step_motor_binomial'))
    bs = _messages(str(sep / 'step_motor_binomial'))
    for topic in LOOP:
        assert len(bc[topic]) == 2 * 500 + 1, topic
        assert bc[topic] == bs[topic], topic
    swaps = {m: json.loads((d / 'swap_binomial_to_optimal.json').read_text())
             for m, d in (('composed', comp), ('separate', sep))}
    assert all(c['status'] == 'ok' and c['swap_result']['exit'] == 0 for c in swaps.values())
    assert mc['swap_binomial_to_optimal'] == ms['swap_binomial_to_optimal']
    bc = _messages(str(comp / 'swap_binomial_to_optimal'))
    bs = _messages(str(sep / 'swap_binomial_to_optimal'))
    for topic in LOOP:
        assert bc[topic] == bs[topic], (topic, len(bc[topic]), len(bs[topic]), next(
            (i for i, (x, y) in enumerate(zip(bc[topic], bs[topic])) if x != y), None))


@pytest.mark.slow
def test_one_more_experiment_is_one_entry_and_reaches_the_report(tmp_path):
    listed = _run([PAPER, EXTRA, '--list', '--set', f'design_dir={tmp_path}'], domain_id())
    assert listed.returncode == 0, listed.stderr
    names = [line.split(':')[0] for line in listed.stdout.splitlines()]
    assert names[-1] == 'extra_link_sine' and len(names) == len(set(names)) >= 12
    out = tmp_path / 'bags'
    res = _run([PAPER, EXTRA, '--out', out, '--only', 'extra_link_sine', '--set',
                f'design_dir={tmp_path}'], domain_id())
    assert res.returncode == 0, res.stdout + res.stderr
    results = analyse(str(out))
    exp = results['experiments']['extra_link_sine']
    assert exp['metric'] == 'amplitude' and exp['figure'] is None
    assert set(exp['joints']) == {'joint1', 'joint2'}
    assert all(m['amplitude'] > 0 for m in exp['joints'].values())
    write_report(results, str(tmp_path / 'report'))
    report = (tmp_path / 'report' / 'report.md').read_text()
    assert '| extra_link_sine |' in report
    assert os.path.isfile(tmp_path / 'report' / 'runs_errors.png')


def test_malformed_experiment_file_is_one_line_per_key(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('format: dob_experiments/1\nruns:\n'
                   '  - {name: a, profile: optimal, duration: -1, colour: red,\n'
                   '     disturbance: {side: top, terms: [{joint: j, type: ramp}]}}\n')
    res = _run([bad, '--out', tmp_path / 'o'], domain_id(), timeout=60)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert 'Traceback' not in res.stderr
    for key in ('runs[0] (a).duration', 'runs[0] (a).colour', 'runs[0] (a).disturbance.side',
                'runs[0] (a).disturbance.terms[0].type', 'runs[0] (a).controller_params'):
        assert sum(key + ':' in line for line in lines) == 1, (key, lines)
    assert all(line.startswith(f'run_experiments: error: {bad}: ') for line in lines)
    assert not (tmp_path / 'o').exists()
