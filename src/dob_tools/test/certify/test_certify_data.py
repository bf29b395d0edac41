"""``certify --data`` on an identification folder whose matrices are the linearised arm's.

The folder is written here as ``identify_joints`` writes it (``identification.json``,
``frfs.npz``), the open-loop matrices taken from :func:`dob_tools.identify.truth.open_loop_truth`
(the ZOH-discretised Jacobian of eq. (19) with a one-sample sensing delay) on the lines of the
identification runs (0.5, 1.5, ..., 149.5 rad/s), the runs' controller the paper's binomial pair.
The verdicts are compared with the model form at the same conditions.
"""

import json
import math
import os

from dob_common import paper
from flexible_arm_sim.params import load_arm_params
import numpy as np
import pytest

from dob_tools.certify.cli import main
from dob_tools.identify.plants import ArmPlant
from dob_tools.identify.truth import open_loop_truth

PARAMS = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', '..',
                      'dob_controller', 'config', 'paper_dob.yaml')
CONDITIONS = [(0.0, (0.0, math.pi)), (20.0, (0.0, 0.0))]
LINES = np.arange(0.5, 150.0, 1.0)


@pytest.fixture(scope='module')
def ident_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp('identified')
    arm = load_arm_params()
    arrays = {}
    for c, (payload, q0) in enumerate(CONDITIONS):
        pv, pq = open_loop_truth(ArmPlant(arm, payload), q0, LINES, 1e-3, 1)
        arrays.update({f'c{c}_mimo_w': LINES, f'c{c}_mimo_motor_velocity': pv,
                       f'c{c}_mimo_link_angle': pq, f'c{c}_posture': np.array(q0)})
    np.savez_compressed(folder / 'frfs.npz', **arrays)
    binomial = [paper.binomial_filter(3, 1, 2, paper.BINOMIAL_CUTOFF[j]) for j in paper.JOINTS]
    record = {'dt': 1e-3, 'payloads': [p for p, _ in CONDITIONS],
              'conditions': [[f'c{c}_j1', f'c{c}_j2'] for c in range(len(CONDITIONS))],
              'joints': [{'name': j} for j in paper.JOINTS],
              'controller': {'kp': [1200.0, 1800.0], 'kd': [1000.0, 900.0],
                             'j_n': [200.0, 130.0], 'b_n': [80.0, 80.0],
                             'filters': [[list(n), list(d)] for n, d in binomial],
                             'dob_enabled': True}}
    (folder / 'identification.json').write_text(json.dumps(record), encoding='utf-8')
    return folder


def _run(capsys, tmp_path, *argv):
    js = tmp_path / 'r.json'
    rc = main([str(a) for a in argv] + ['--json', str(js)])
    out, err = capsys.readouterr()
    return rc, out, err, (json.loads(js.read_text()) if js.exists() else None)


def test_binomial_is_lines_only_with_the_model_margin(ident_dir, tmp_path, capsys):
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--profile', 'binomial', '--data',
                             ident_dir, '--plot', tmp_path / 'd.png')
    assert rc == 1, out + err
    assert out.strip().splitlines()[-1].startswith('NOT CERTIFIED (lines-only)')
    assert rec['certified'] is False and rec['form'] == 'data'
    ws = tmp_path / 'ws.yaml'
    ws.write_text('q1: [0.0]\nq2: [0.0, 3.141592653589793]\npayload: [0.0, 20.0]\n')
    _, _, _, model = _run(capsys, tmp_path, PARAMS, '--profile', 'binomial', '--model', ws)
    by_cond = {(c['payload'], round(c['q2'], 6)): c for c in model['conditions']}
    for c in rec['conditions']:
        m = by_cond[(c['payload'], round(c['q2'], 6))]
        assert c['verdict'] == 'lines-only' and c['unstable_poles'] == 0
        assert abs(c['nyquist_turns']) < 0.1
        # the lines see less than the whole axis: never a smaller margin; 1 rad/s apart they
        # miss the peak at 4.3 rad/s of 20 kg (alpha 0.23 on the lines, 0.185 on the model):
        # why a lines-only verdict never certifies
        assert m['alpha'] <= c['alpha'] <= 1.3 * m['alpha']
    assert (tmp_path / 'd.png').stat().st_size > 10000


def test_optimal_pair_fails_on_the_data_at_20_kg(ident_dir, tmp_path, capsys):
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--profile', 'optimal', '--data',
                             ident_dir)
    assert rc == 1, out + err
    last = out.strip().splitlines()[-1]
    assert last.startswith('NOT CERTIFIED (1 of 2') and 'payload 20 kg' in last
    heavy = [c for c in rec['conditions'] if c['payload'] == 20.0][0]
    assert heavy['verdict'] == 'fail'
    light = [c for c in rec['conditions'] if c['payload'] == 0.0][0]
    assert light['verdict'] == 'lines-only'


def test_the_runs_controller_changes_nothing_for_the_same_candidate(ident_dir, tmp_path,
                                                                    capsys):
    # the candidate equal to the runs' controller: D = 1 on every line, no turn at all
    _, _, _, rec = _run(capsys, tmp_path, PARAMS, '--profile', 'binomial', '--data', ident_dir)
    for c in rec['conditions']:
        assert c['nyquist_turns'] == pytest.approx(0.0, abs=1e-9)


def test_an_older_identification_folder_is_one_line(ident_dir, tmp_path, capsys):
    arrays = dict(np.load(ident_dir / 'frfs.npz'))
    old = tmp_path / 'old'
    old.mkdir()
    np.savez(old / 'frfs.npz', **{k: v for k, v in arrays.items() if 'mimo' not in k})
    (old / 'identification.json').write_text((ident_dir / 'identification.json').read_text())
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--data', old)
    assert rc == 2 and out == '' and rec is None
    assert len(err.strip().splitlines()) == 1 and 'c0_mimo_w: missing' in err


def test_lines_1_rad_s_apart_miss_the_unstable_pair_denser_lines_count_it(tmp_path):
    # the optimal pair's RHP pair at 4.27 rad/s is 0.02 1/s from the axis: the relative
    # determinant passes the origin within a fraction of a line spacing of 1 rad/s
    from dob_tools.certify.data_form import certify_data
    from dob_tools.certify.inputs import load_candidate
    arm = load_arm_params()
    ctrl = load_candidate(PARAMS, 'optimal')[0]
    counts = {}
    for step in (1.0, 0.05):
        folder = tmp_path / f'step{step}'
        folder.mkdir()
        w = np.arange(step / 2, 150.0, step)
        pv, pq = open_loop_truth(ArmPlant(arm, 20.0), (0.0, 0.0), w, 1e-3, 1)
        np.savez(folder / 'frfs.npz', c0_mimo_w=w, c0_mimo_motor_velocity=pv,
                 c0_mimo_link_angle=pq, c0_posture=np.zeros(2))
        binomial = [paper.binomial_filter(3, 1, 2, paper.BINOMIAL_CUTOFF[j])
                    for j in paper.JOINTS]
        (folder / 'identification.json').write_text(json.dumps({
            'dt': 1e-3, 'payloads': [20.0], 'conditions': [['a', 'b']],
            'joints': [{'name': j} for j in paper.JOINTS],
            'controller': {'kp': list(ctrl.kp), 'kd': list(ctrl.kd), 'j_n': list(ctrl.j_n),
                           'b_n': list(ctrl.b_n),
                           'filters': [[list(n), list(d)] for n, d in binomial]}}))
        row = certify_data(ctrl, folder, 0.15)['conditions'][0]
        counts[step] = (row['unstable_poles'], row['nyquist_turns'], row['alpha'])
    assert counts[1.0][0] == 0                       # not seen on the identification's lines
    assert counts[0.05][0] == 2                      # the model's count (test_certify_loop)
    assert counts[0.05][1] == pytest.approx(2.0, abs=0.01)


def test_a_candidate_without_the_runs_integrators_is_refused(ident_dir, tmp_path, capsys):
    text = open(PARAMS, encoding='utf-8').read().replace('dob_enabled: true',
                                                         'dob_enabled: false')
    params = tmp_path / 'pd.yaml'
    params.write_text(text, encoding='utf-8')
    rc, out, err, rec = _run(capsys, tmp_path, params, '--data', ident_dir)
    assert rc == 2 and rec is None and 'poles on the unit circle' in err


def test_reads_what_identify_joints_writes(tmp_path, capsys):
    # one joint of the harness recorded as a bag, identified by identify_joints, certified
    pytest.importorskip('dob_msgs.msg')
    import yaml

    from dob_tools.identify import pipeline as PL
    from dob_tools.identify.bags import write_recording
    from dob_tools.identify.cli import main as identify_main
    from dob_tools.identify.plants import PendulumJointPlant
    from dob_tools.identify.runs import write_sidecar
    from dob_common.plant.model import JointParams
    b1 = paper.binomial_filter(3, 1, 2, paper.BINOMIAL_CUTOFF['joint1'])
    ctrl = {'kp': [1200.0], 'kd': [1000.0], 'j_n': [200.0], 'b_n': [80.0],
            'filters': [tuple(list(c) for c in b1)]}
    jp = JointParams(K_f=12000.0, B=40.0, B_M=40.0, J_M=100.0, J_n=200.0)
    exps = PL.simulate_experiments(lambda m: PendulumJointPlant(jp, 60.0, 40.0, name='shoulder'),
                                   [{'posture': [0.5], 'payload': 0.0}], ctrl, periods=3)
    bag = write_recording(exps[0][1][0], str(tmp_path / 'run_shoulder'))
    live = {'joints': ['shoulder'], 'shoulder.kp': 1200.0, 'shoulder.kd': 1000.0,
            'shoulder.nominal_inertia': 200.0, 'shoulder.nominal_damping': 80.0,
            'shoulder.q_num': list(b1[0]), 'shoulder.q_den': list(b1[1]),
            'shoulder.reference.offset': 0.5, 'shoulder.excitation.type': 'multisine',
            'shoulder.excitation.period': PL.DEFAULT_EXCITATION['period']}
    write_sidecar(bag, live, {'payload': 0.0})
    params = tmp_path / 'ctrl.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {
        k: v for k, v in live.items() if '.excitation.' not in k and '.reference.' not in k}}}))
    out = tmp_path / 'identified'
    assert identify_main([bag, '--out', str(out), '--quiet']) == 0
    capsys.readouterr()
    rc, text, err, rec = _run(capsys, tmp_path, params, '--data', out)
    assert rc == 1 and err == '', err
    row = rec['conditions'][0]
    # the candidate is the runs' controller: nothing turns; the pendulum at q = 0.5 held
    assert row['nyquist_turns'] == pytest.approx(0.0, abs=1e-9)
    assert row['unstable_poles'] == 0 and row['q1'] == pytest.approx(0.5, abs=0.05)
    assert row['verdict'] in ('lines-only', 'fail') and row['lines'] > 50
