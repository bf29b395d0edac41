"""``identify_joints``: bags of the controller state -> the design spec.

A one-joint run of the harness is written as a rosbag2 MCAP bag of ``ControllerState`` (the
topic the controller publishes and the recorder records), read back by the command and
identified; bad inputs end with one line and status 1.
"""

import os
import subprocess
import sys

from flexible_arm_sim.model import JointParams
import numpy as np
import pytest
import yaml

from dob_tools.design.spec import load_spec
from dob_tools.identify import pipeline as PL
from dob_tools.identify.bags import read_recording, write_recording
from dob_tools.identify.cli import main
from dob_tools.identify.plants import PendulumJointPlant

pytestmark = pytest.mark.slow

pytest.importorskip('dob_msgs.msg')
B1 = ([8.2, 22.413333333333334, 20.421037037037038],
      [1.0, 8.2, 22.413333333333334, 20.421037037037038])
CTRL = {'kp': [1200.0], 'kd': [1000.0], 'j_n': [200.0], 'b_n': [80.0], 'filters': [B1]}


@pytest.fixture(scope='module')
def bag_setup(tmp_path_factory):
    """One condition of a one-joint plant, one bag, and the controller parameter file."""
    d = tmp_path_factory.mktemp('ident')
    jp = JointParams(K_f=12000.0, B=40.0, B_M=40.0, J_M=100.0, J_n=200.0)
    exps = PL.simulate_experiments(lambda m: PendulumJointPlant(jp, 60.0, 40.0, name='shoulder'),
                                   [{'posture': [0.5], 'payload': 0.0}], CTRL, periods=3)
    rec = exps[0][1][0]
    bag = write_recording(rec, str(d / 'run_shoulder'))
    params = {'/**': {'ros__parameters': {
        'joints': ['shoulder'], 'shoulder.kp': 1200.0, 'shoulder.kd': 1000.0,
        'shoulder.nominal_inertia': 200.0, 'shoulder.nominal_damping': 80.0,
        'shoulder.q_num': B1[0], 'shoulder.q_den': B1[1]}}}
    ppath = d / 'ctrl.yaml'
    ppath.write_text(yaml.safe_dump(params))
    return d, rec, bag, str(ppath)


def test_bag_round_trip(bag_setup):
    """The bag holds exactly the recorded series (an independent MCAP reader sees them)."""
    _, rec, bag, _ = bag_setup
    back = read_recording(bag)
    assert back.names == rec.names
    for f in ('position', 'motor_velocity', 'total_torque', 'excitation'):
        np.testing.assert_array_equal(getattr(back, f), getattr(rec, f))
    np.testing.assert_allclose(back.t, rec.t, atol=1e-9)


def test_identify_joints_writes_a_spec_the_designer_loads(bag_setup):
    """Bags -> spec: J_M + J within 3 % of 160 kg m^2, the designer loads the spec."""
    d, _, bag, ppath = bag_setup
    out = d / 'out'
    assert main([bag, '--controller-params', ppath, '--out', str(out), '--quiet']) == 0
    spec = load_spec(str(out / 'identified_design.yaml'))
    j = spec['joints'][0]
    assert j['name'] == 'shoulder'
    plant = j['plant']
    J = plant['J'] if not isinstance(plant['J'], list) else plant['J'][0]
    J_M = plant['J_M'] if not isinstance(plant['J_M'], list) else plant['J_M'][0]
    assert abs(J + J_M - 160.0) / 160.0 < 0.03


@pytest.mark.parametrize('args, needle', [
    (lambda d, b, p: [str(d / 'nope'), '--controller-params', p], 'no such file'),
    (lambda d, b, p: [b, '--controller-params', str(d / 'missing.yaml')], 'missing.yaml'),
    (lambda d, b, p: [b, '--controller-params', p, '--period', 'nan'], '--period'),
    (lambda d, b, p: [b, '--controller-params', p, '--period', '12.5665'], 'whole number'),
], ids=['no bag', 'no params', 'nan period', 'leaky period'])
def test_bad_input_one_line(bag_setup, args, needle):
    """Each bad input: status 1, one line on stderr, no traceback."""
    d, _, bag, ppath = bag_setup
    code = 'import sys; from dob_tools.identify.cli import main; sys.exit(main(sys.argv[1:]))'
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    proc = subprocess.run([sys.executable, '-c', code, *args(d, bag, ppath), '--out',
                           str(d / 'bad'), '--quiet'], capture_output=True, text=True,
                          timeout=300, env=env)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 1 and len(lines) == 1 and 'Traceback' not in proc.stderr, \
        proc.stderr
    assert needle in lines[0]


def test_study_record_and_report(bag_setup):
    """identify_joints writes the study and the FRFs; the report writes Markdown and PNGs."""
    from dob_tools.identify.report import write_report
    d, _, bag, ppath = bag_setup
    out = d / 'out_study'
    assert main([bag, '--controller-params', ppath, '--out', str(out), '--quiet',
                 '--payloads', '0', '--certify-scales', '0.1']) == 0
    import json
    rec = json.load(open(out / 'identification.json'))
    row = rec['study']['joints'][0]
    assert row['name'] == 'shoulder' and row['bound_11']['peak'] > 0
    assert [g['scale'] for g in row['gain_scales']][0] == 1.0
    assert rec['study']['certify_search']['tried'][0]['scale'] == 0.1
    path = write_report(str(out), str(d / 'report'))
    text = open(path).read()
    assert 'data bound of (11)' in text and 'shoulder' in text
    for png in ('bode.png', 'delta.png', 'filters.png'):
        assert (d / 'report' / png).stat().st_size > 1000


@pytest.mark.parametrize('extra, needle', [
    (['--profile', 'nope'], "profile 'nope'"),
    (['--certify-scales', '0,x'], '--certify-scales'),
    (['--certify-scales', '1.5'], '(0, 1]'),
    (['--payloads', '0,10'], '--payloads lists 2'),
], ids=['unknown profile', 'bad scales', 'scale > 1', 'payload count'])
def test_bad_options_one_line(bag_setup, extra, needle):
    """Bad new options: status 1, one line, nothing written."""
    d, _, bag, ppath = bag_setup
    code = 'import sys; from dob_tools.identify.cli import main; sys.exit(main(sys.argv[1:]))'
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    out = d / f'bad_{abs(hash(needle))}'
    proc = subprocess.run([sys.executable, '-c', code, bag, '--controller-params', ppath,
                           *extra, '--out', str(out), '--quiet'], capture_output=True,
                          text=True, timeout=300, env=env)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 1 and len(lines) == 1 and 'Traceback' not in proc.stderr, \
        proc.stderr
    assert needle in lines[0]
    assert not (out / 'identified_design.yaml').exists()
