"""Tests of the offline Q-filter designer (Yun & Su, IEEE TCST 2014, eqs. (15)-(16), (25)-(26))."""

import json
import os
import subprocess
import sys

from dob_common.plant.joint import flexible_joint_tf
from dob_common.qfilter import filter_structure, validate_qfilter
import numpy as np
import pytest
import yaml

from dob_tools.design.binomial import binomial_q, max_binomial_cutoff
from dob_tools.design.cli import main, run
from dob_tools.design.equaliser import equaliser_design
from dob_tools.design.hinf_design import design_optimal
from dob_tools.design.pipeline import design_spec, DesignRefused
from dob_tools.design.spec import load_spec, validate_spec

pytestmark = pytest.mark.slow

HERE = os.path.dirname(__file__)
SPEC = os.path.join(HERE, '..', '..', 'config', 'design', 'paper_design.yaml')
WQ1 = (np.array([1.0, 3.0]), np.array([8.2]))    # eq. (23)
WQ2 = (np.array([1.0, 2.2]), np.array([6.2]))
# eqs. (25), (26) of the paper
Q25 = np.array([8.2, 28.8476, 48.2734])
Q26 = np.array([6.2, 16.6408, 21.2412])


@pytest.fixture(scope='module')
def paper_records():
    """Paper records."""
    records, reasons = design_spec(load_spec(SPEC))
    return {r['joint']: r for r in records}, reasons


def _sweep(num, den, wq, w):
    """Independent sweep: max |W_Q Q| on a dense grid with numpy.polyval."""
    s = 1j * w
    return np.max(np.abs(np.polyval(wq[0], s) / np.polyval(wq[1], s)
                         * np.polyval(num, s) / np.polyval(den, s)))


def _check_paper(rec, expected):
    f = rec['filters']['optimal_raw']
    np.testing.assert_allclose(f['num'], expected, rtol=5e-3)
    np.testing.assert_allclose(f['den'], np.r_[1.0, expected], rtol=5e-3)
    g = rec['gamma']
    assert g['method2'] is not None
    assert abs(g['method1'] - g['method2']) / g['method2'] < 5e-3


def test_qopt1_matches_eq25(paper_records):
    """Test qopt1 matches eq25."""
    _check_paper(paper_records[0]['joint1'], Q25)


def test_qopt2_matches_eq26(paper_records):
    """Test qopt2 matches eq26."""
    _check_paper(paper_records[0]['joint2'], Q26)


@pytest.mark.parametrize('wq, expected', [(WQ1, Q25), (WQ2, Q26)])
def test_equaliser_reproduces_paper(wq, expected):
    """Test equaliser reproduces paper."""
    num, den, gamma = equaliser_design(3, 1, 2, wq)
    np.testing.assert_allclose(num, expected, rtol=5e-3)
    # identity |N|^2 - |W_Q M|^2 = gamma^2 checked on a sweep (lambda -> 0)
    w = np.geomspace(1e-2, 30.0, 500)      # above, |N|^2 ~ w^6 swamps double precision
    s = 1j * w
    wqm = np.polyval(wq[0], s) / wq[1][0] * np.polyval(num, s)
    lhs = np.abs(np.polyval(den, s)) ** 2 - np.abs(wqm) ** 2
    np.testing.assert_allclose(lhs, gamma ** 2, rtol=1e-6)


def test_binomial_312_is_one_minus_cube():
    """Test binomial 312 is one minus cube."""
    num, den = binomial_q(3, 1, 2, 2.0)
    np.testing.assert_allclose(np.polysub(den, np.r_[0.0, num]), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(den, np.poly([-2.0, -2.0, -2.0]))
    assert filter_structure(num, den) == (3, 1, 2)


def test_binomial_counterpart_and_low_frequency_ratio(paper_records):
    """Test binomial counterpart and low frequency ratio."""
    recs = paper_records[0]
    for joint, wq in (('joint1', WQ1), ('joint2', WQ2)):
        rec = recs[joint]
        wc = rec['binomial_cutoff_sup_spec_wq']
        # ||W_Q Q_b|| -> 3 wc/c at high frequency: the supremum cutoff is c/3
        assert wc == pytest.approx(wq[1][0] / 3.0, rel=1e-4)
        lf = rec['low_frequency_sensitivity']['optimal_raw']
        assert lf['order'] == 3 and lf['ratio'] > 2.0      # paper: ~3x / 10 dB
        print(f"{joint}: binomial/optimal low-frequency |S_DOB| ratio {lf['ratio']:.3f} "
              f"({lf['ratio_db']:.2f} dB), wc = {wc:.4f} rad/s")


@pytest.mark.parametrize('n, k, q', [(4, 2, 1), (3, 1, 1), (4, 1, 2), (5, 2, 2)])
def test_other_structures_stable_and_admissible(n, k, q):
    """Test other structures stable and admissible."""
    res = design_optimal(n, k, q, WQ1, hf_margin=0.01)
    num, den = res.num, res.den
    assert validate_qfilter(num, den) == []
    assert filter_structure(num, den) == (n, k, q)
    assert np.all(np.roots(den).real < 0.0)
    asc_n, asc_m = den[::-1], num[::-1]
    np.testing.assert_allclose(asc_m[:q + 1], asc_n[:q + 1], rtol=1e-12)
    assert len(den) - len(num) == k
    w = np.geomspace(1e-3, 1e5, 200001)
    assert _sweep(num, den, WQ1, w) < 1.0
    assert res.gamma > 0.0


def test_certificate_reports_paper_filters_honestly(paper_records):
    """Test certificate reports paper filters honestly."""
    recs = paper_records[0]
    for joint, ref in (('joint1', 'paper_eq25'), ('joint2', 'paper_eq26')):
        cert = recs[joint]['filters'][ref]['certificate']
        c = cert['conditions']
        assert not cert['certified']
        assert c['eq11']['holds'] and c['nominal_stability']['holds']
        # the paper's W_Q violates (12) near the W_U resonance (~76 rad/s)
        assert not c['eq12']['holds'] and 60.0 < c['eq12']['w'] < 90.0
        # (13) is at best marginal: the a_2 = c boundary
        assert c['eq13']['peak'] >= 1.0 - 1e-6
        # W_U of (21)/(22) does not bound Delta of (20) with Table C-I
        assert not c['eq4']['holds']
        # the written optimal filter is certified against the paper conditions
        assert recs[joint]['filters']['optimal']['certificate']['certified']


def test_strict_mode_refuses(tmp_path):
    """Test strict mode refuses."""
    with pytest.raises(DesignRefused, match='eq4'):
        run(SPEC, str(tmp_path), strict=True, plots=False, quiet=True)
    assert not (tmp_path / 'dob_params.yaml').exists()
    assert main([SPEC, '--out-dir', str(tmp_path), '--strict', '--quiet', '--no-plots']) == 2


def test_no_admissible_filter_message():
    """Test no admissible filter message."""
    raw = yaml.safe_load(open(SPEC))
    raw['joints']['joint1']['weights']['W_U'] = 'derive'
    raw['joints']['joint1']['weights']['W_Q'] = 'derive'
    spec = validate_spec(raw, 'derived.yaml')
    spec['joints'] = spec['joints'][:1]
    records, _ = design_spec(spec)
    assert 'condition (11) fails' in records[0]['error']
    with pytest.raises(DesignRefused, match='no admissible filter'):
        design_spec(spec, strict=True)


@pytest.mark.parametrize('mutate, key', [
    (lambda r: r['joints']['joint1']['plant'].pop('K_f'), 'joints.joint1.plant.K_f'),
    (lambda r: r['joints']['joint2']['structure'].update(q=5), 'joints.joint2.structure'),
    (lambda r: r['joints']['joint1']['weights'].update(W_Q={'num': [1.0]}),
     'joints.joint1.weights.W_Q'),
    (lambda r: r['joints']['joint1']['controller'].update(kp='x'),
     'joints.joint1.controller.kp'),
])
def test_malformed_spec_names_the_key(tmp_path, mutate, key):
    """Test malformed spec names the key."""
    raw = yaml.safe_load(open(SPEC))
    mutate(raw)
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ValueError) as exc:
        load_spec(str(path))
    assert str(path) in str(exc.value) and key in str(exc.value)
    assert main([str(path), '--out-dir', str(tmp_path), '--quiet']) == 1


def test_plant_eq20_matches_two_mass_elimination():
    """Test plant eq20 matches two mass elimination."""
    num, den = flexible_joint_tf(12000.0, 40.0, 40.0, 100.0, 150.0)
    # (J_M s^2 + B_M s + K_f)(J s^2 + B s + K_f) - K_f^2, eq. (19)
    ref = np.polysub(np.polymul([100.0, 40.0, 12000.0], [150.0, 40.0, 12000.0]),
                     [12000.0 ** 2])
    np.testing.assert_allclose(den, ref)


def test_outputs_read_back(tmp_path):
    """Test outputs read back."""
    records, paths = run(SPEC, str(tmp_path), plots=False, quiet=True)
    data = yaml.safe_load(open(paths['params']))
    p = data['/**']['ros__parameters']
    assert p['joints'] == ['joint1', 'joint2']
    assert p['profiles'] == ['binomial', 'optimal'] and p['active_profile'] == 'optimal'
    for j in p['joints']:
        assert isinstance(p[j]['kp'], float) and isinstance(p[j]['nominal_damping'], float)
        for prof in p['profiles']:
            f = p['profile'][prof][j]
            assert all(isinstance(x, float) for x in f['q_num'] + f['q_den'])
            assert validate_qfilter(f['q_num'], f['q_den']) == []
        assert p[j]['q_num'] == p['profile']['optimal'][j]['q_num']
    rec = json.load(open(paths['record']))
    assert rec['joints'][0]['gamma']['method2'] > 0
    try:
        from rclpy.parameter import parameter_dict_from_yaml_file
    except ImportError:
        pytest.skip('rclpy not importable')
    params = parameter_dict_from_yaml_file(paths['params'], use_wildcard=True)
    assert list(params['joints'].value.string_array_value) == ['joint1', 'joint2']
    assert list(params['joint1.q_den'].value.double_array_value) == p['joint1']['q_den']
    assert list(params['profile.binomial.joint2.q_num'].value.double_array_value) == \
        p['profile']['binomial']['joint2']['q_num']
    assert params['joint1.kp'].value.double_value == 1200.0
    assert params['active_profile'].value.string_value == 'optimal'


@pytest.mark.ros
def test_core_modules_do_not_import_rclpy():
    """Test core modules do not import rclpy."""
    code = ('import sys; import dob_tools.design.cli, dob_tools.design.plots; '
            "assert 'rclpy' not in sys.modules")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    subprocess.run([sys.executable, '-c', code], check=True, env=env)


def test_max_binomial_cutoff_passes_13():
    """Test max binomial cutoff passes 13."""
    wc = max_binomial_cutoff(3, 1, 2, WQ1)
    num, den = binomial_q(3, 1, 2, wc)
    assert _sweep(num, den, WQ1, np.geomspace(1e-3, 1e6, 100001)) < 1.0
