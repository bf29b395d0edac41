"""Experiments as data, end to end: run_experiments, the bags, the sidecars, the analysis.

Real processes (recorder, controller, simulator, set_profile) per run, each run in its own ROS
domain (from this test's domain) with LOCALHOST discovery; bags read back with the mcap library.
"""

import json
import os
import subprocess
import sys

from dob_tools.analysis import analyse, write_report
from dob_tools.experiments.runner import bag_summary
import pytest

from ros_harness import domain_id, ros_env, WORKSPACE

pytestmark = pytest.mark.ros

DATA = os.path.join(os.path.dirname(__file__), 'data')
SHORT = os.path.join(DATA, 'experiments_short.yaml')
EXTRA = os.path.join(DATA, 'experiment_extra.yaml')
PAPER = os.path.join(WORKSPACE, 'src', 'dob_tools', 'config', 'experiments', 'paper.yaml')
LOOP = ('/joint_states', '/motor_states', '/clock', '/effort_command',
        '/dob_controller/controller_state')


def _run(args, base, timeout=600):
    cmd = [sys.executable, '-m', 'dob_tools.experiments.runner'] + [str(a) for a in args] + [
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
    res = _run([SHORT, '--out', par, '--jobs', '2'] + runs, domain_id() + 2)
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
    res = subprocess.run([sys.executable, '-m', 'dob_tools.analysis_cli', str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and 'refused_swap: run failed' in res.stderr


@pytest.mark.slow
def test_a_controller_that_refuses_to_start_fails_the_run(tmp_path):
    res = _run([SHORT, '--out', tmp_path, '--only', 'refused_start'], domain_id())
    assert res.returncode == 1
    car = json.loads((tmp_path / 'refused_start.json').read_text())
    assert car['status'] == 'failed'
    assert car['reason'].startswith('controller exited with status'), car['reason']
    assert 'kp' in car['reason']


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
