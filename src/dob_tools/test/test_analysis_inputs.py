"""The analysis uses what each run used: its arm, its gains and filters, its pairing.

- the linear prediction follows the arm file and payload the run's simulator was started
  with (read from the sidecar), not the paper's joints;
- gains, nominal model and filters are read through the controller's parameter table, and the
  binomial cutoff is right for any filter order;
- two runs of one filter in one comparison group are refused, never silently replaced.
"""

import json
import os

from dob_common import paper
from dob_common.qfilter import QFilter
import numpy as np
import pytest
from test_analysis import RATE, sines, W10, write_bag
import yaml

from dob_tools.analysis import analyse, controller_settings, run_prediction
from dob_tools.analysis.cli import main
from dob_tools.analysis.compare import compare
from dob_tools.loop_analysis import disturbance_response, PAPER_JOINTS

ARM = os.path.join(os.path.dirname(__file__), '..', '..', 'flexible_arm_sim', 'config',
                   'paper_arm.yaml')

pytestmark = pytest.mark.filterwarnings('ignore::DeprecationWarning')


def _live():
    """Live parameters of the paper controller, holding q = 0, profile binomial."""
    path = os.path.join(os.path.dirname(__file__), '..', '..', 'dob_controller', 'config',
                        'paper_dob.yaml')
    with open(path) as f:
        live = yaml.safe_load(f)['/**']['ros__parameters']
    for j in live['joints']:
        live[f'{j}.reference.type'] = 'hold'
        live[f'{j}.q_num'] = live[f'profile.binomial.{j}.q_num']
        live[f'{j}.q_den'] = live[f'profile.binomial.{j}.q_den']
    live['active_profile'] = 'binomial'
    return live


def _sidecar(sim_argv=(), live=None):
    live = _live() if live is None else live
    run = {'metrics': [{'type': 'max_deviation', 't_step': 3.0}], 'swap': None,
           'disturbance': {'side': 'motor', 'terms': [
               {'joint': '*', 'type': 'step', 'amplitude': 1.0, 't0': 3.0}]}}
    return {'name': 'r', 'run': run,
            'joints': {'controller': list(live['joints']), 'simulator': list(live['joints'])},
            'live_parameters': {'start': live},
            'processes': {'simulator': {'argv': ['sim_node', '--ros-args', *sim_argv]}}}


def _arm_file(tmp_path, **joint1):
    with open(ARM) as f:
        arm = yaml.safe_load(f)
    arm['joints'][0].update(joint1)
    path = tmp_path / 'arm.yaml'
    path.write_text(yaml.safe_dump(arm))
    return str(path)


def _independent(joint, J, side='motor'):
    """Peak step response of the loop of one joint, computed here from the paper's model."""
    import control
    filt = QFilter(*paper.binomial_filter(3, 1, 2, paper.BINOMIAL_CUTOFF[joint.name]))
    G = disturbance_response(joint, J, filt, side)
    t = np.linspace(0.0, 10.0, 10001)
    return float(np.max(np.abs(control.step_response(G, t).outputs)))


def test_default_arm_gives_the_paper_joints():
    pred = run_prediction(_sidecar())
    for jm in PAPER_JOINTS:
        J = float(jm.link_inertia(0.0))
        assert pred[jm.name]['J'] == pytest.approx(J, rel=1e-12)
        assert pred[jm.name]['predicted'] == pytest.approx(_independent(jm, J), rel=1e-9)
        assert pred[jm.name]['arm'].endswith('paper_arm.yaml')


def test_a_changed_arm_changes_the_prediction(tmp_path):
    base = run_prediction(_sidecar())
    soft = _arm_file(tmp_path, K_f=3000.0, J_M=50.0)
    pred = run_prediction(_sidecar(['-p', f'arm_config:={soft}']))
    assert pred['joint1']['arm'] == soft
    assert abs(pred['joint1']['predicted'] / base['joint1']['predicted'] - 1.0) > 0.01
    assert pred['joint2']['predicted'] == base['joint2']['predicted']   # joint 2 unchanged
    jm = PAPER_JOINTS[0]
    import dataclasses
    changed = dataclasses.replace(jm, K_f=3000.0, J_M=50.0)
    J = float(jm.link_inertia(0.0))
    assert pred['joint1']['predicted'] == pytest.approx(_independent(changed, J), rel=1e-9)


def test_payload_and_posture_of_the_run_set_the_link_inertia():
    live = _live()
    live['joint2.reference.offset'] = np.pi / 2      # held at q2 = pi/2: cos q2 = 0
    pred = run_prediction(_sidecar(['-p', 'payload:=10.0'], live))
    base, _, p_base, _ = paper.two_link_inertia()['joint1']
    assert pred['joint1']['J'] == pytest.approx(base + 10.0 * p_base, rel=1e-9)
    assert pred['joint2']['J'] == pytest.approx(22.5 + 10.0, rel=1e-9)


def test_no_prediction_for_a_moving_reference():
    live = _live()
    live['joint1.reference.type'] = 'sine'
    assert run_prediction(_sidecar(live=live)) == {}


def test_an_unreadable_arm_file_is_named(tmp_path):
    with pytest.raises(ValueError, match='nowhere.yaml'):
        run_prediction(_sidecar(['-p', f'arm_config:={tmp_path / "nowhere.yaml"}']))


def test_settings_through_the_parameter_table_and_cutoff_of_any_order():
    live = _live()
    num4, den4 = paper.binomial_filter(4, 1, 3, 2.5)
    live['profile.binomial.joint1.q_num'], live['profile.binomial.joint1.q_den'] = num4, den4
    live['not.a.parameter'] = 1.0
    del live['joint2.reference.type']
    s = controller_settings(live)
    assert s['binomial_cutoffs']['joint1'] == pytest.approx(2.5, rel=1e-12)
    assert den4[1] / den4[0] / 3 == pytest.approx(10.0 / 3)   # the n = 3 formula was wrong
    assert s['binomial_cutoffs']['joint2'] == pytest.approx(paper.BINOMIAL_CUTOFF['joint2'])
    assert s['kp'] == {j: paper.TABLE_B1[j]['kp'] for j in paper.JOINTS}
    assert s['reference']['joint2']['type'] == 'hold'        # the table's default
    assert 'not.a.parameter' not in json.dumps(s)


@pytest.mark.slow
def test_two_runs_of_one_filter_in_a_group_are_refused(tmp_path):
    out = str(tmp_path / 'bags')
    os.makedirs(out)
    n = int(15 * RATE)
    for name, prof, amp in (('a', 'binomial', 0.03), ('b', 'binomial', 0.02),
                            ('c', 'optimal', 0.01)):
        write_bag(out, name, n, sines([amp, amp], W10, n),
                  {'figure': 'fig10', 'profile': prof, 'side': 'motor',
                   'compare': {'group': 'g', 'filter': prof},
                   'metrics': [{'type': 'amplitude', 'frequency': W10}]})
    res = analyse(out)
    assert set(res['experiments']) == {'a', 'b', 'c'}
    rows = [r for r in res['comparison'] if r['group'] == 'g']
    assert rows and all(r['binomial'] is None and r['ratio'] is None for r in rows)
    assert all('2 binomial runs (a, b)' in r['flags'][0] for r in rows)
    assert len(res['refused']) == 1 and "'g'" in res['refused'][0]
    assert main([out, '--out', str(tmp_path / 'rep')]) == 1
    assert '2 binomial runs (a, b)' in (tmp_path / 'rep' / 'report.md').read_text()


def test_a_proper_pair_is_not_refused():
    exps = {n: {'name': n, 'group': 'g', 'filter': f, 'figure': None, 'side': None,
                'metric': 'amplitude', 'joints': {'j': {'amplitude': v}}}
            for n, f, v in (('a', 'binomial', 2.0), ('b', 'optimal', 1.0))}
    rows, refused = compare(exps)
    assert refused == [] and rows[0]['ratio'] == 2.0
