"""``identify_joints``: bags of the controller state and their sidecars -> the design spec.

A one-joint run of the harness is written as a rosbag2 MCAP bag of ``ControllerState`` (the
topic the controller publishes and the recorder records) with the sidecar ``run_experiments``
writes beside it (the controller's live parameters, the simulator's payload), read back by
the command and identified; bad inputs end with one line and status 1.
"""

import json

import os
import subprocess
import sys

from dob_common.plant.model import JointParams
import numpy as np
import pytest

from dob_tools.design.spec import load_spec
from dob_tools.identify import pipeline as PL
from dob_tools.identify.bags import read_recording, write_recording
from dob_tools.identify.cli import main
from dob_tools.identify.plants import PendulumJointPlant
from dob_tools.identify.runs import write_sidecar

pytestmark = pytest.mark.ros    # starts processes (CLIs, fresh interpreters)

pytestmark = pytest.mark.slow

pytest.importorskip('dob_msgs.msg')
B1 = ([8.2, 22.413333333333334, 20.421037037037038],
      [1.0, 8.2, 22.413333333333334, 20.421037037037038])
CTRL = {'kp': [1200.0], 'kd': [1000.0], 'j_n': [200.0], 'b_n': [80.0], 'filters': [B1]}
#: The controller's live parameters at the start of the run (sidecar live_parameters.start).
LIVE = {'joints': ['shoulder'], 'shoulder.kp': 1200.0, 'shoulder.kd': 1000.0,
        'shoulder.nominal_inertia': 200.0, 'shoulder.nominal_damping': 80.0,
        'shoulder.q_num': B1[0], 'shoulder.q_den': B1[1], 'shoulder.reference.type': 'hold',
        'shoulder.reference.offset': 0.5, 'shoulder.excitation.type': 'multisine',
        'shoulder.excitation.period': PL.DEFAULT_EXCITATION['period']}


@pytest.fixture(scope='module')
def bag_setup(tmp_path_factory):
    """One condition of a one-joint plant: one bag and its sidecar."""
    d = tmp_path_factory.mktemp('ident')
    jp = JointParams(K_f=12000.0, B=40.0, B_M=40.0, J_M=100.0, J_n=200.0)
    exps = PL.simulate_experiments(lambda m: PendulumJointPlant(jp, 60.0, 40.0, name='shoulder'),
                                   [{'posture': [0.5], 'payload': 0.0}], CTRL, periods=3)
    rec = exps[0][1][0]
    bag = write_recording(rec, str(d / 'run_shoulder'))
    write_sidecar(bag, LIVE, {'payload': 3.0})
    return d, rec, bag


def test_bag_round_trip(bag_setup):
    """The bag holds exactly the recorded series (an independent MCAP reader sees them)."""
    _, rec, bag = bag_setup
    back = read_recording(bag)
    assert back.names == rec.names
    for f in ('position', 'motor_velocity', 'total_torque', 'excitation'):
        np.testing.assert_array_equal(getattr(back, f), getattr(rec, f))
    np.testing.assert_allclose(back.t, rec.t, atol=1e-9)


def test_identify_joints_writes_a_spec_the_designer_loads(bag_setup):
    """Bags -> spec: J_M + J within 3 % of 160 kg m^2; the condition is the sidecar's."""
    d, _, bag = bag_setup
    out = d / 'out'
    assert main([bag, '--out', str(out), '--quiet']) == 0
    rec = json.load(open(out / 'identification.json'))
    assert rec['payloads'] == [3.0] and rec['postures'] == [[0.5]]
    assert rec['period'] == PL.DEFAULT_EXCITATION['period']
    spec = load_spec(str(out / 'identified_design.yaml'))
    j = spec['joints'][0]
    assert j['name'] == 'shoulder'
    plant = j['plant']
    J = plant['J'] if not isinstance(plant['J'], list) else plant['J'][0]
    J_M = plant['J_M'] if not isinstance(plant['J_M'], list) else plant['J_M'][0]
    assert abs(J + J_M - 160.0) / 160.0 < 0.03


def _variant(d, bag, name, edit):
    """Return a copy of the bag as ``d/name``, its sidecar changed by ``edit(sidecar)``."""
    import shutil
    copy = d / name
    if not copy.exists():
        shutil.copytree(bag, copy)
    car = json.load(open(bag + '.json'))
    car['name'] = car['run']['name'] = name
    edit(car)
    (d / f'{name}.json').write_text(json.dumps(car))
    return str(copy)


def _live(**changes):
    def edit(car):
        car['live_parameters']['start'].update(changes)
    return edit


@pytest.mark.parametrize('args, needle', [
    (lambda d, b: [str(d / 'nope')], 'nope.json'),
    (lambda d, b: [b, b], 'already excited'),
    (lambda d, b: [_variant(d, b, 'leaky', _live(**{'shoulder.excitation.period': 12.5665}))],
     'whole number'),
    (lambda d, b: [_variant(d, b, 'none', _live(**{'shoulder.excitation.type': 'none'}))],
     'exactly one joint'),
    (lambda d, b: [_variant(d, b, 'sine', _live(**{'shoulder.reference.type': 'sine'}))],
     'holds the arm'),
    (lambda d, b: [_variant(d, b, 'failed', lambda c: c.update(status='failed'))],
     'a failed run'),
    (lambda d, b: [_variant(d, b, 'nolive', lambda c: c.pop('live_parameters'))],
     'live_parameters.start: missing'),
    (lambda d, b: [_variant(d, b, 'nokp', lambda c: c['live_parameters']['start'].pop(
        'shoulder.kp'))], 'shoulder.kp: missing'),
    (lambda d, b: [_variant(d, b, 'elbow', _live(joints=['elbow'], **{
        f'elbow.{k.split(".", 1)[1]}': v for k, v in LIVE.items() if k != 'joints'}))],
     'differ'),
    (lambda d, b: [b, _variant(d, b, 'slow', _live(**{'shoulder.excitation.period': 25.132}))],
     'period differs'),
], ids=['no sidecar', 'twice', 'leaky period', 'no excitation', 'no hold', 'failed run',
        'no live parameters', 'no gain', 'other joints', 'two periods'])
def test_bad_input_one_line(bag_setup, args, needle):
    """Each bad input: status 1, one line on stderr naming the reason, no traceback."""
    d, _, bag = bag_setup
    code = 'import sys; from dob_tools.identify.cli import main; sys.exit(main(sys.argv[1:]))'
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    proc = subprocess.run([sys.executable, '-c', code, *args(d, bag), '--out',
                           str(d / 'bad'), '--quiet'], capture_output=True, text=True,
                          timeout=300, env=env)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 1 and len(lines) == 1 and 'Traceback' not in proc.stderr, \
        proc.stderr
    assert needle in lines[0]
    assert not (d / 'bad' / 'identified_design.yaml').exists()


def test_conditions_come_from_the_sidecars_not_the_argument_order(bag_setup):
    """Two payloads given in either order: the same conditions, ordered by payload."""
    d, _, bag = bag_setup
    heavy = _variant(d, bag, 'heavy', lambda c: c['run']['simulator'].update(payload=20.0))
    records = []
    for k, order in enumerate(([heavy, bag], [bag, heavy])):
        out = d / f'order{k}'
        assert main(order + ['--out', str(out), '--quiet', '--certify-scales', '']) == 0
        records.append(json.load(open(out / 'identification.json')))
    for rec in records:
        assert rec['payloads'] == [3.0, 20.0]
        assert rec['conditions'] == [[bag], [heavy]]
    assert records[0]['fits'] == records[1]['fits']


def test_study_record_and_report(bag_setup):
    """identify_joints writes the study and the FRFs; the report writes Markdown and PNGs."""
    from dob_tools.identify.report import write_report
    d, _, bag = bag_setup
    out = d / 'out_study'
    assert main([bag, '--out', str(out), '--quiet', '--certify-scales', '0.1']) == 0
    rec = json.load(open(out / 'identification.json'))
    row = rec['study']['joints'][0]
    assert row['name'] == 'shoulder' and row['bound_11']['peak'] > 0
    assert [g['scale'] for g in row['gain_scales']][0] == 1.0
    assert [r['payloads'] for r in row['payload_subsets']] == [[3.0]]
    assert rec['study']['certify_search']['tried'][0]['scale'] == 0.1
    path = write_report(str(out), str(d / 'report'))
    text = open(path).read()
    assert 'data bound of (11)' in text and 'shoulder' in text
    for png in ('bode.png', 'delta.png', 'filters.png'):
        assert (d / 'report' / png).stat().st_size > 1000


def test_report_shows_the_slow_mode_runs_beside_the_figure_runs(tmp_path):
    """Growth runs get their own table (both runs, each joint) and stay out of the Fig. table."""
    from dob_tools.identify.report_runs import fig_table, growth_section
    g = {'early': 0.002, 'late': 0.015, 'ratio': 7.5, 'rate': 0.0201, 'grows': True}
    d = {'early': 0.002, 'late': 1e-7, 'ratio': 5e-5, 'rate': -0.5, 'grows': False}
    res = {'experiments': {
        'fig10_motor_paper_optimal': {'figure': 'fig10', 'side': 'motor', 'filter': 'optimal',
                                      'metric': 'amplitude',
                                      'joints': {'j1': {'amplitude': 1e-3}}},
        'slow_mode_paper_optimal': {'name': 'slow_mode_paper_optimal', 'profile': 'optimal',
                                    'metric': 'growth',
                                    'metrics': {'growth': {'j1': g, 'j2': g}}},
        'fig10_motor_data_certified': {'figure': 'fig10', 'side': 'motor',
                                       'metric': 'amplitude',
                                       'joints': {'j1': {'amplitude': 2.5e-4}}},
        'slow_mode_data_certified': {'name': 'slow_mode_data_certified', 'profile': 'certified',
                                     'metric': 'growth',
                                     'metrics': {'growth': {'j1': d, 'j2': d}}}}}
    fig = fig_table(res)
    assert len(fig) == 3 and 'fig10' in fig[2] and '| 0.00025 | 0.250 |' in fig[2]
    (tmp_path / 'growth.png').write_bytes(b'png')
    text = '\n'.join(growth_section(res, str(tmp_path), str(tmp_path / 'report')))
    assert text.count('| grows |') == 2 and text.count('| decays |') == 2
    assert '+0.0201' in text and '-0.5' in text and '](../growth.png)' in text
    assert growth_section({'experiments': {}}, str(tmp_path), str(tmp_path)) == []


@pytest.mark.parametrize('extra, needle', [
    (['--certify-scales', '0,x'], '--certify-scales'),
    (['--certify-scales', '1.5'], '(0, 1]'),
    (['--wu-order', '0'], '--wu-order'),
], ids=['bad scales', 'scale > 1', 'wu order'])
def test_bad_options_one_line(bag_setup, extra, needle):
    """Bad options: status 1, one line, nothing written."""
    d, _, bag = bag_setup
    code = 'import sys; from dob_tools.identify.cli import main; sys.exit(main(sys.argv[1:]))'
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    out = d / f'bad_{abs(hash(needle))}'
    proc = subprocess.run([sys.executable, '-c', code, bag, *extra, '--out', str(out),
                           '--quiet'], capture_output=True, text=True, timeout=300, env=env)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 1 and len(lines) == 1 and 'Traceback' not in proc.stderr, \
        proc.stderr
    assert needle in lines[0]
    assert not (out / 'identified_design.yaml').exists()


@pytest.mark.parametrize('doc', [{'rows': []}, {'profile': 'b', 'noise_budget': 's',
                                                'workspace': 'w', 'frequency': 0.5,
                                                'rows': [], 'chosen': 3},
                                 {'profile': 'b', 'noise_budget': 's', 'workspace': 'w',
                                  'frequency': 0.5, 'rows': [1], 'chosen': None},
                                 {'profile': 'b', 'noise_budget': 's', 'workspace': 'w',
                                  'frequency': 0.5, 'rows': [], 'chosen': None, 'data': 7}],
                         ids=['keys missing', 'chosen out of range', 'row not a record',
                              'data not folders'])
def test_report_refuses_a_malformed_search_record(tmp_path, capsys, doc):
    """--search: JSON that is not a certify_search record is one line, nothing written."""
    from dob_tools.identify.report import main as report_main
    path = tmp_path / 'search.json'
    path.write_text(json.dumps(doc))
    assert report_main(['--identified', str(tmp_path), '--search', str(path),
                        '--out', str(tmp_path / 'out')]) == 1
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'not a certify_search --json record' in err
    assert not (tmp_path / 'out').exists()
