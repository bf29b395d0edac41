"""``certify --data`` on an identification folder whose matrices are the linearised arm's.

The folder is written as ``identify_joints`` writes it (``identification.json`` with the
fitted models ``fits``, ``frfs.npz``) by :func:`certify_synthetic.write_folder`, on the lines of
the identification runs (0.5, 1.5, ..., 149.5 rad/s), the runs' controller the paper's binomial
pair, the fitted models the linearisation's own parameters 1 % off.
The verdicts are compared with the model form at the same conditions and with closed-loop
eigenvalues computed here from the simulator's own step and the deployed observer bank.
"""

import json
import math
import os

from certify_synthetic import ARM, BIN, DENSE, DT, OPT, RUNS, write_folder
from dob_common import paper
from dob_common.dob import DobBank
import numpy as np
import pytest

from dob_tools.certify.cli import main
from dob_tools.certify.data_form import certify_data
from dob_tools.certify.inputs import load_candidate
from dob_tools.identify.plants import ArmPlant

HERE = os.path.dirname(os.path.abspath(__file__))
PARAMS = os.path.join(HERE, '..', '..', '..', 'dob_controller', 'config', 'paper_dob.yaml')
EXPERIMENTS = os.path.join(HERE, '..', '..', 'config', 'experiments', 'identification.yaml')
CONDITIONS = [(0.0, (0.0, math.pi)), (20.0, (0.0, 0.0))]
LINES = np.arange(0.5, 150.0, 1.0)


@pytest.fixture(scope='module')
def ident_dir(tmp_path_factory):
    return write_folder(tmp_path_factory.mktemp('identified'), CONDITIONS, LINES)


def _run(capsys, tmp_path, *argv):
    js = tmp_path / 'r.json'
    rc = main([str(a) for a in argv] + ['--json', str(js)])
    out, err = capsys.readouterr()
    return rc, out, err, (json.loads(js.read_text()) if js.exists() else None)


def test_binomial_passes_on_the_data_with_the_model_margin(ident_dir, tmp_path, capsys):
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--profile', 'binomial', '--data',
                             ident_dir, '--plot', tmp_path / 'd.png')
    assert rc == 0, out + err
    assert out.strip().splitlines()[-1].startswith('CERTIFIED')
    assert rec['certified'] is True and rec['form'] == 'data'
    ws = tmp_path / 'ws.yaml'
    ws.write_text('q1: [0.0]\nq2: [0.0, 3.141592653589793]\npayload: [0.0, 20.0]\n')
    _, _, _, model = _run(capsys, tmp_path, PARAMS, '--profile', 'binomial', '--model', ws)
    by_cond = {(c['payload'], round(c['q2'], 6)): c for c in model['conditions']}
    for c in rec['conditions']:
        m = by_cond[(c['payload'], round(c['q2'], 6))]
        assert c['verdict'] == 'pass' and c['unstable_poles'] == 0
        assert c['bound']['decided'] and c['bound']['allowance'] < 1.0
        assert abs(c['nyquist_turns']) < 0.1
        # the lines see less than the whole axis: never a smaller margin; 1 rad/s apart they
        # miss the peak at 4.3 rad/s of 20 kg (alpha 0.23 on the lines, 0.185 on the model);
        # the bound between the lines finds it, less the misfit allowance
        assert m['alpha'] <= c['lines_alpha'] <= 1.3 * m['alpha']
        assert 0.75 * m['alpha'] <= c['alpha'] <= 1.02 * m['alpha']
    heavy = [c for c in rec['conditions'] if c['payload'] == 20.0][0]
    assert heavy['alpha_frequency'] == pytest.approx(4.3, abs=0.1)
    assert (tmp_path / 'd.png').stat().st_size > 10000


def test_without_fitted_models_the_binomial_is_lines_only(tmp_path, capsys):
    folder = write_folder(tmp_path / 'nofits', CONDITIONS, LINES, error=None)
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--profile', 'binomial', '--data', folder)
    assert rc == 1, out + err
    assert out.strip().splitlines()[-1].startswith('NOT CERTIFIED (lines-only): 2 of 2')
    assert rec['certified'] is False
    assert all(c['verdict'] == 'lines-only' and c['bound'] is None for c in rec['conditions'])


def test_a_misfit_too_large_to_bound_leaves_the_lines_only(tmp_path):
    # a "fit" 10 % off: its allowance covers the critical point, the bound decides nothing
    folder = write_folder(tmp_path / 'bad', CONDITIONS[1:], LINES, error=0.1)
    row = certify_data(load_candidate(PARAMS, 'binomial')[0], folder, 0.15)['conditions'][0]
    assert row['verdict'] == 'lines-only' and not row['bound']['decided']
    assert 'misfit allowance' in row['bound']['reason'] and row['bound']['allowance'] >= 1.0


def test_optimal_pair_fails_on_the_data_at_20_kg(ident_dir, tmp_path, capsys):
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--profile', 'optimal', '--data',
                             ident_dir)
    assert rc == 1, out + err
    last = out.strip().splitlines()[-1]
    assert last.startswith('NOT CERTIFIED (1 of 2') and 'payload 20 kg' in last
    heavy = [c for c in rec['conditions'] if c['payload'] == 20.0][0]
    assert heavy['verdict'] == 'fail' and heavy['unstable_poles'] == 2
    assert heavy['q2'] == 0.0 and '2 unstable poles' in last
    light = [c for c in rec['conditions'] if c['payload'] == 0.0][0]
    # the filters differ above the band: the turns on the lines are not a whole number, the
    # count is unknown there (never rounded); the bound decides it
    assert abs(light['nyquist_turns'] - round(light['nyquist_turns'])) > 0.1
    assert light['lines_unstable_poles'] is None
    assert light['verdict'] == 'pass' and light['unstable_poles'] == 0


def test_several_folders_are_certified_in_turn_each_naming_its_rows(ident_dir, tmp_path, capsys):
    # runs of another line grid are identified apart (0.25 rad/s lines where the margin is
    # smallest): certify takes both folders, the verdict is that of every condition
    fine = write_folder(tmp_path / 'fine', [(20.0, (0.0, math.pi / 6))], np.arange(0.25, 20.0,
                                                                                   0.25))
    _, _, _, one = _run(capsys, tmp_path, PARAMS, '--profile', 'optimal', '--data', fine)
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--profile', 'optimal', '--data',
                             ident_dir, fine)
    assert rc == 1, out + err
    rows = rec['conditions']
    assert rec['ident_dir'] == [str(ident_dir), str(fine)]
    assert [r['ident_dir'] for r in rows] == [str(ident_dir)] * 2 + [str(fine)]
    assert rows[2]['q2'] == pytest.approx(math.pi / 6) and rows[2]['payload'] == 20.0
    assert {k: v for k, v in rows[2].items() if k != 'ident_dir'} == \
        {k: v for k, v in one['conditions'][0].items() if k != 'ident_dir'}
    assert rows[2]['verdict'] == 'fail' and rows[2]['unstable_poles'] == 2
    assert sum(r['verdict'] == 'fail' for r in rows) == 2
    assert out.strip().splitlines()[-1].startswith('NOT CERTIFIED (2 of 3')
    # one folder without fitted models leaves the whole verdict lines-only at best
    bare = write_folder(tmp_path / 'bare', CONDITIONS[:1], LINES, error=None)
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--profile', 'binomial', '--data',
                             ident_dir, bare)
    assert rc == 1 and rec['certified'] is False, out + err
    assert [r['verdict'] for r in rec['conditions']] == ['pass', 'pass', 'lines-only']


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


def test_an_unstable_design_that_passes_on_the_lines_is_caught_between_them(tmp_path):
    # the optimal pair's RHP pair at 4.27 rad/s is 0.02 1/s from the axis; lines 1 rad/s apart
    # at 3.7 and 4.7 rad/s see a margin of 0.27 and no decidable turn: on the lines alone the
    # design passes (lines-only); the fitted model between the lines counts the pair
    ctrl = load_candidate(PARAMS, 'optimal')[0]
    rows = {}
    for key, lines, error in (('lines', np.arange(0.7, 150.0, 1.0), None),
                              ('bound', np.arange(0.7, 150.0, 1.0), 0.01),
                              ('dense', DENSE, None)):
        folder = write_folder(tmp_path / key, CONDITIONS[1:], lines, error)
        rows[key] = certify_data(ctrl, folder, 0.15)['conditions'][0]
    lines = rows['lines']
    assert lines['verdict'] == 'lines-only' and lines['lines_alpha'] >= 0.15
    assert lines['unstable_poles'] is None and lines['max_phase_step'] > 1.0
    bound = rows['bound']
    assert bound['verdict'] == 'fail' and bound['unstable_poles'] == 2
    assert bound['bound']['decided'] and bound['lines_unstable_poles'] is None
    # lines dense enough for the phase steps (0.002 rad/s at the slow observer modes and the
    # pair) decide the same count on their own
    dense = rows['dense']
    assert dense['lines_unstable_poles'] == 2 == dense['unstable_poles']
    assert dense['nyquist_turns'] == pytest.approx(2.0, abs=0.01)


def test_a_candidate_without_the_runs_integrators_is_refused(ident_dir, tmp_path, capsys):
    text = open(PARAMS, encoding='utf-8').read().replace('dob_enabled: true',
                                                         'dob_enabled: false')
    params = tmp_path / 'pd.yaml'
    params.write_text(text, encoding='utf-8')
    rc, out, err, rec = _run(capsys, tmp_path, params, '--data', ident_dir)
    assert rc == 2 and rec is None and 'poles on the unit circle' in err


@pytest.mark.slow      # more than a few seconds: the full tier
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
    assert rc == 0 and err == '', err
    row = rec['conditions'][0]
    # the candidate is the runs' controller: nothing turns; the pendulum at q = 0.5 held
    assert row['nyquist_turns'] == pytest.approx(0.0, abs=1e-9)
    assert row['unstable_poles'] == 0 and row['q1'] == pytest.approx(0.5, abs=0.05)
    # identify_joints writes the fitted model: it bounds the gaps, the runs' loop passes
    assert row['verdict'] == 'pass' and row['bound']['decided'] and row['lines'] > 50


def _identified_loops():
    """Return ``(name, payload, posture, excited joint index)`` of the 18 ``id_c*`` runs.

    These are the identification runs on the lines of ``LINES``, the file's sweeps expanded.
    """
    from dob_tools.experiments.schema import load_experiment_file
    runs = [r for r in load_experiment_file(EXPERIMENTS)['runs']
            if r['name'].startswith('id_c')]
    assert len(runs) == 18
    out = []
    for r in runs:
        joint = next(iter(r['excitation'])).split('.')[0]
        out.append((r['name'], float(r['simulator']['payload']),
                    tuple(float(v) for v in r['simulator']['initial_positions']),
                    paper.JOINTS.index(joint)))
    return out


def _eig_count(filters, j_n, payload, q0, eps=1e-6):
    """Return the unstable eigenvalues of the loop, computed here from eq. (19) directly.

    The plant: central differences of the arm's right-hand side about the equilibrium, exact
    zero-order hold by the matrix exponential; the controller: the deployed observer bank
    and the PD law one tick late, their one-tick map differentiated (state: plant, observers,
    previous torque, the last measured ``(q, qd_M)``).
    """
    from scipy.linalg import expm
    plant = ArmPlant(ARM, payload)
    n = plant.n_joints
    tau0, x0 = plant.equilibrium(np.asarray(q0, dtype=float))
    nx = x0.size
    cols = [(plant.dynamics(x0 + eps * e, tau0) - plant.dynamics(x0 - eps * e, tau0)) / (2 * eps)
            for e in np.eye(nx)]
    cols += [(plant.dynamics(x0, tau0 + eps * e) - plant.dynamics(x0, tau0 - eps * e))
             / (2 * eps) for e in np.eye(n)]
    F = np.zeros((nx + n, nx + n))
    F[:nx] = np.array(cols).T
    Phi = expm(F * DT)
    Ad, Bd = Phi[:nx, :nx], Phi[:nx, nx:]
    bank = DobBank(filters, j_n, RUNS['b_n'], DT, d_limit=1e12)
    ns = bank.state.size
    kp, kd = np.array(RUNS['kp']), np.array(RUNS['kd'])
    cuts = np.cumsum((0, nx, ns, n, 2 * n))

    def tick(s):
        dx, xo, tau_prev, meas = (s[cuts[i]:cuts[i + 1]] for i in range(4))
        bank._xu[:ns] = xo
        tau = -kp * meas[:n] - kd * meas[n:] + bank.step(meas[n:], tau_prev)
        return np.concatenate([Ad @ dx + Bd @ tau, bank.state, tau, dx[:n], dx[3 * n:]])

    N = cuts[-1]
    J = np.array([(tick(eps * e) - tick(-eps * e)) / (2 * eps) for e in np.eye(N)]).T
    return int(np.count_nonzero(np.abs(np.linalg.eigvals(J)) > 1.0 + 1e-9))


@pytest.mark.slow
def test_the_count_of_every_identified_loop_is_that_of_its_eigenvalues(tmp_path):
    # every run of the identification (9 conditions x the excited joint): the candidate puts
    # the paper's optimal filter on the excited joint at 0.4 times its J_n (the other joint as
    # in the runs); the data form on the identification's lines, bounded by fitted models
    # 0.5 % off, counts the unstable poles the eigenvalues of eq. (19) in the loop show
    import dataclasses
    base = load_candidate(PARAMS, 'binomial')[0]
    counts = []
    for name, payload, q0, j in _identified_loops():
        folder = tmp_path / name
        if not folder.exists():
            write_folder(folder, [(payload, q0)], LINES, error=0.005)
        filters = list(BIN)
        filters[j] = OPT[j]
        j_n = list(RUNS['j_n'])
        j_n[j] *= 0.4
        ctrl = dataclasses.replace(base, filters=tuple(filters), j_n=tuple(j_n))
        row = certify_data(ctrl, folder, 0.15)['conditions'][0]
        expected = _eig_count(filters, j_n, payload, q0)
        assert row['bound']['decided'], (name, row['bound']['reason'])
        assert row['unstable_poles'] == expected, name
        if row['lines_unstable_poles'] is not None:     # where the lines decide, they agree
            assert row['lines_unstable_poles'] == expected, name
        counts.append(expected)
    assert len(counts) == 18 and 0 < counts.count(0) < 18     # stable and unstable loops


def test_a_broken_fitted_model_is_one_line(ident_dir, tmp_path, capsys):
    bad = tmp_path / 'bad'
    bad.mkdir()
    (bad / 'frfs.npz').write_bytes((ident_dir / 'frfs.npz').read_bytes())
    record = json.loads((ident_dir / 'identification.json').read_text())
    record['fits'][1]['K_g'] = [[0.0, float('nan')], [0.0, 0.0]]
    (bad / 'identification.json').write_text(json.dumps(record))
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--data', bad)
    assert rc == 2 and out == '' and rec is None
    assert err.count('\n') == 1 and 'fits[1].K_g: expected 2 x 2 numbers, finite' in err
    # the same as the second of several folders, and a second folder that is not there
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--data', ident_dir, bad)
    assert rc == 2 and out == '' and rec is None
    assert err.count('\n') == 1 and 'fits[1].K_g: expected 2 x 2 numbers, finite' in err
    rc, out, err, rec = _run(capsys, tmp_path, PARAMS, '--data', ident_dir, tmp_path / 'none')
    assert rc == 2 and out == '' and rec is None
    assert err.count('\n') == 1 and 'none' in err and 'cannot read' in err
    del record['fits'][0]
    (bad / 'identification.json').write_text(json.dumps(record))
    rc, _, err, _ = _run(capsys, tmp_path, PARAMS, '--data', bad)
    assert rc == 2 and 'fits: 1 fitted models for 2 conditions' in err
