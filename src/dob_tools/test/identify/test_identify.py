"""Accuracy of the data-driven identification on the simulator, where the truth is known.

With realistic sensing (encoder quantisation, velocity noise, one-sample delay) the
identification recovers, per joint and condition, the low-frequency inertia ``J_M + J_ii``
(3 %), the damping ``B + B_M`` (10 %), the shaft resonance (2 %), the gravity stiffness, and
the frequency response within 1 dB of the linearisation from 0.5 rad/s to 0.7x the resonance;
the fitted W_U bounds the measured Delta at every line and the truth's Delta; the spec is the
designer's format. Truth: :mod:`dob_tools.identify.truth` (Jacobian of eq. (19) and the
controller's discrete model), independent of the estimator. Two-joint: the paper arm; one
joint: :class:`dob_tools.identify.plants.PendulumJointPlant` (eq. (19) with n = 1, because the
simulator's model is two-link only).
"""

import os

from dob_common.plant.model import JointParams
from flexible_arm_sim.params import load_arm_params
import numpy as np
import pytest

from dob_tools.design.cli import main as design_main
from dob_tools.design.spec import validate_spec
from dob_tools.identify import pipeline as PL
from dob_tools.identify.fit import delta
from dob_tools.identify.plants import ArmPlant, PendulumJointPlant
from dob_tools.identify.truth import (closed_loop_truth, locked_resonance, open_loop_truth,
                                      truth_scalars)

pytestmark = pytest.mark.slow

DT = 1e-3
B1 = ([8.2, 22.413333333333334, 20.421037037037038],
      [1.0, 8.2, 22.413333333333334, 20.421037037037038])     # binomial profile, joint 1
B2 = ([6.2, 12.813333333333333, 8.826962962962963],
      [1.0, 6.2, 12.813333333333333, 8.826962962962963])
ARM_CTRL = {'kp': [1200.0, 1800.0], 'kd': [1000.0, 900.0], 'j_n': [200.0, 130.0],
            'b_n': [80.0, 80.0], 'filters': [B1, B2], 'dob_enabled': True}
ONE_CTRL = {'kp': [1200.0], 'kd': [1000.0], 'j_n': [200.0], 'b_n': [80.0], 'filters': [B1],
            'dob_enabled': True}
SENSING = {'link_resolution': 2 * np.pi / 2 ** 19,          # 19-bit link encoder
           'motor_resolution': 2 * np.pi / 2 ** 14 / 100.0,  # 14-bit motor encoder, gear 100
           'velocity_noise_std': 2e-3, 'delay_samples': 1, 'seed': 7}
ARM_CONDITIONS = [{'posture': [0.0, np.pi / 2], 'payload': 20.0},
                  {'posture': [0.0, np.pi], 'payload': 0.0}]
ONE_CONDITIONS = [{'posture': [np.pi / 3], 'payload': 0.0}]


def _one_joint(payload):
    jp = JointParams(K_f=12000.0, B=40.0, B_M=40.0, J_M=100.0, J_n=200.0)
    return PendulumJointPlant(jp, link_inertia=60.0 + payload, mass_com=40.0)


def _identify(factory, conditions, ctrl):
    exps = PL.simulate_experiments(factory, conditions, ctrl, periods=3, sensing=SENSING)
    idents = [PL.identify_condition(runs, DT) for _, runs in exps]
    design = PL.build_design(idents, ctrl, DT, dense_points=200)
    return exps, idents, design


@pytest.fixture(scope='module')
def arm_case():
    """Two-joint paper arm, two conditions."""
    arm = load_arm_params()
    return (lambda m: ArmPlant(arm, payload=m)), ARM_CONDITIONS, ARM_CTRL, \
        _identify(lambda m: ArmPlant(arm, payload=m), ARM_CONDITIONS, ARM_CTRL)


@pytest.fixture(scope='module')
def one_case():
    """One joint (pendulum on a flexible shaft)."""
    return _one_joint, ONE_CONDITIONS, ONE_CTRL, _identify(_one_joint, ONE_CONDITIONS,
                                                           ONE_CTRL)


CASES = ['arm_case', 'one_case']


@pytest.mark.parametrize('case', CASES)
def test_physical_parameters_within_tolerance(case, request):
    """J_M + J_ii within 3 %, B + B_M within 10 %, shaft mode 2 %, gravity stiffness 5 %."""
    factory, conditions, ctrl, (_, idents, _) = request.getfixturevalue(case)
    for cond, ident in zip(conditions, idents):
        plant = factory(cond['payload'])
        truth = truth_scalars(plant, cond['posture'], ctrl, DT, SENSING['delay_samples'])
        for i, t in enumerate(truth):
            g = ident['fit']['joints'][i]
            where = f'{plant.names[i]} at {cond}'
            assert abs(g['J_total'] / t['J_total'] - 1) < 0.03, (where, g, t)
            assert abs(g['B_total'] / t['B_total'] - 1) < 0.10, (where, g, t)
            w_true = locked_resonance(t['J_link'], t['J_M'], t['K_f'], t['k_g'])
            assert abs(g['w_locked'] / w_true - 1) < 0.02, (where, g, w_true)
            assert abs(g['k_g'] - t['k_g']) < 0.05 * max(abs(t['k_g']), 100.0), (where, g, t)


@pytest.mark.parametrize('case', CASES)
def test_frf_within_1db_of_linearisation(case, request):
    """Both estimators against the truth: 0.5 rad/s to 0.7x the resonance, < 1 dB."""
    factory, conditions, ctrl, (_, idents, _) = request.getfixturevalue(case)
    for cond, ident in zip(conditions, idents):
        plant = factory(cond['payload'])
        truth = truth_scalars(plant, cond['posture'], ctrl, DT, SENSING['delay_samples'])
        for i in range(plant.n_joints):
            frfs = ident['siso'][i]
            w = frfs['motor_velocity'].w
            sel = (w >= 0.5 - 1e-6) & (w <= 0.7 * truth[i]['w_res'])
            assert sel.sum() >= 5
            tr = closed_loop_truth(plant, cond['posture'], ctrl, w[sel], DT,
                                   SENSING['delay_samples'])
            for key in ('motor_velocity', 'link_angle'):
                err = 20 * np.log10(np.abs(frfs[key].G[sel] / tr[key][i]))
                assert np.max(np.abs(err)) < 1.0, (key, cond, i, err)
        mimo = ident['mimo']
        sel = (mimo.w >= 0.5 - 1e-6) & (mimo.w <= 0.7 * min(t['w_res'] for t in truth))
        tv, tq = open_loop_truth(plant, cond['posture'], mimo.w[sel], DT,
                                 SENSING['delay_samples'])
        for i in range(plant.n_joints):
            err = 20 * np.log10(np.abs(mimo.motor_velocity[i, i, sel] / tv[i, i]))
            assert np.max(np.abs(err)) < 1.0, ('open loop', cond, i, err)


@pytest.mark.parametrize('case', CASES)
def test_wu_bounds_measured_and_true_delta(case, request):
    """W_U over-bounds Delta at every measured line and the truth's Delta on a dense grid."""
    factory, conditions, ctrl, (_, idents, design) = request.getfixturevalue(case)
    for i, rec in enumerate(design['joints']):
        assert rec['bound']['bounded'] and rec['bound']['ratio'] >= 1.0, rec['bound']
        num, den = rec['W_U']
        assert np.all(np.roots(den).real < 0) and np.all(np.roots(num).real < 0)  # stable, mp
        w = np.geomspace(0.5, rec['w'][-1], 800)
        wu = np.abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
        for cond, ident in zip(conditions, idents):
            plant = factory(cond['payload'])
            tr = closed_loop_truth(plant, cond['posture'], ctrl, w, DT,
                                   SENSING['delay_samples'])
            kg = plant.gravity_stiffness(cond['posture'])[i]
            d_true = np.abs(delta(tr['link_angle'][i], w, rec['J_n'], rec['B_n'], k_g=kg))
            assert np.all(wu >= d_true), (cond, i, float(np.min(wu / d_true)))


@pytest.mark.parametrize('case', CASES)
def test_spec_is_the_designers_format_and_certificate_scope(case, request, tmp_path):
    """The spec loads in the designer unchanged; the data certificate states its scope."""
    _, _, _, (_, _, design) = request.getfixturevalue(case)
    spec = validate_spec(design['spec'], 'identified.yaml')
    assert [j['name'] for j in spec['joints']] == [r['name'] for r in design['joints']]
    gains = design['spec']['joints']
    filters = {r['name']: {'num': [3.0, 3.0, 1.0], 'den': [1.0, 3.0, 3.0, 1.0],
                           'kp': gains[r['name']]['controller']['kp'],
                           'kd': gains[r['name']]['controller']['kd']}
               for r in design['joints']}     # the (3, 1, 2) binomial, wc = 1 rad/s
    cert = PL.certify_on_data(design, filters)
    assert 'measured' in cert['scope'] and 'only' in cert['scope']
    for rec in design['joints']:
        c = cert['joints'][rec['name']]
        # independent evaluation of the same quantity at the worst line
        w = rec['w']
        k = int(np.argmin(np.abs(w - c['w'])))
        f = filters[rec['name']]
        s = 1j * w[k]
        L = (f['kd'] * s + f['kp']) / (rec['J_n'] * s ** 2 + rec['B_n'] * s)
        Q = np.polyval(f['num'], s) / np.polyval(f['den'], s)
        assert abs(abs(rec['delta'][c['condition']][k] * (L + Q) / (1 + L)) - c['peak']) \
            < 1e-9 * max(c['peak'], 1.0)
        assert c['holds'] == (c['peak'] < 1.0)


def test_designer_takes_the_identified_spec(arm_case, tmp_path):
    """design_qfilter reads the written spec as is; its verdict is one line, no traceback."""
    import yaml
    _, _, _, (_, _, design) = arm_case
    path = tmp_path / 'identified_design.yaml'
    path.write_text(yaml.safe_dump(design['spec']))
    rc = design_main([str(path), '--out-dir', str(tmp_path / 'out'), '--quiet', '--no-plots'])
    # the honest W_U of the measured Delta makes condition (11) fail at the shaft mode for
    # the paper's PD gains: the designer refuses (status 2) instead of writing a filter
    eq11 = all(r['eq11_ok'] for r in design['joints'])
    assert rc == (0 if eq11 else 2)
    assert os.path.exists(tmp_path / 'out' / 'dob_params.yaml') == eq11


def test_harness_sensor_model_matches_the_simulators():
    """The harness's fallback sensor model gives the simulator's measurements bit for bit."""
    sensing = pytest.importorskip('flexible_arm_sim.sensing')
    from dob_tools.identify.harness import _LocalSensorModel, SENSOR_MODEL_SOURCE
    assert SENSOR_MODEL_SOURCE == 'flexible_arm_sim.sensing'
    kw = dict(SENSING, link_resolution=1e-4, motor_resolution=1e-5)
    a, b = sensing.SensorModel(**kw), _LocalSensorModel(**kw)
    rng = np.random.default_rng(0)
    for _ in range(200):
        x = [rng.normal(size=2) for _ in range(4)]
        for u, v in zip(a.measure(*x), b.measure(*x)):
            np.testing.assert_array_equal(u, v)
