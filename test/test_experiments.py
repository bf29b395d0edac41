"""Experiments end to end: the runner script, the bag, the analysis; lockstep is repeatable."""

import json
import os
import subprocess

from dob_tools.analysis import analyse
import pytest

from ros_harness import ros_env, WORKSPACE

RUNNER = os.path.join(WORKSPACE, 'scripts', 'run_experiment.sh')


def _run(out, name):
    res = subprocess.run(
        ['bash', RUNNER, '--name', name, '--out', str(out), '--figure', 'fig11',
         '--profile', 'binomial', '--reference', 'hold', '--disturbance', 'step',
         '--side', 'motor', '--step-time', '0.5', '--duration', '2.0', '--rate', '500.0'],
        env=ros_env(), capture_output=True, text=True, timeout=300)
    log = out / f'{name}.log'
    assert res.returncode == 0, res.stdout + res.stderr + (log.read_text() if log.exists()
                                                           else '')
    return res


def _metrics(out):
    results = analyse(str(out))
    (exp,) = results['experiments']
    assert 'error' not in exp, exp['error']
    return exp['joints']


@pytest.mark.slow
def test_same_experiment_twice_in_lockstep_gives_identical_metrics(tmp_path):
    a, b = tmp_path / 'a', tmp_path / 'b'
    _run(a, 'step_motor')
    _run(b, 'step_motor')
    ma, mb = _metrics(a), _metrics(b)
    assert set(ma) == {'joint1', 'joint2'}
    for joint in ma:
        assert ma[joint]['max_deviation'] > 1e-6          # the step really moved the arm
        assert ma[joint] == mb[joint]                      # bit-identical, not just close
    car = json.loads((a / 'step_motor.json').read_text())
    assert car['timing_mode'] == 'lockstep' and car['side'] == 'motor'
    # the bag is a rosbag2 directory with the controller diagnostics of every cycle
    meta = (a / 'step_motor' / 'metadata.yaml').read_text()
    assert '/dob_controller/controller_state' in meta
