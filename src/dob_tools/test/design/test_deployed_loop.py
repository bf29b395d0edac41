"""Tests of the family closed-loop checks: the loop as deployed and the paper's loop of eq. (3)."""

import os

from dob_common.dob import CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY
from dob_common.plant.joint import family_members
from dob_common.qfilter import observer_ss
import numpy as np
import pytest
import yaml

from dob_tools.design.certificate import format_certificate
from dob_tools.design.pipeline import design_spec, DesignRefused
from dob_tools.design.spec import load_spec, validate_spec

pytestmark = pytest.mark.slow

HERE = os.path.dirname(__file__)
SPEC = os.path.join(HERE, '..', '..', 'config', 'design', 'paper_design.yaml')
#: Paper filters (eqs. (25), (26)) and the binomial counterparts (cutoff a_2/3).
FILTERS = ('paper_eq25', 'paper_eq26', 'binomial_spec', 'optimal', 'binomial')


def _independent_worst(members, num, den, J_n, B_n, kp, kd, pd_velocity, dob_velocity):
    """Max Re(eig) over the family, closed-loop A assembled here from eq. (19) + PD + DOB.

    State ``(q, qd, q_M, qd_M, x_f)``; ``tau_M = -kp q - kd v_PD + tau_hat`` and the observer
    ``tau_hat = C_f x_f + D_f (v_DOB, tau_M)`` of :func:`dob_common.qfilter.observer_ss`.
    """
    Af, Bf, Cf, Df = observer_ss(np.asarray(num), np.asarray(den), J_n, B_n)
    nf = Af.shape[0]
    vel = {'link': 1, 'motor': 3}
    worst = -np.inf
    for m in members:
        K_f, B, B_M, J_M, J = m['K_f'], m['B'], m['B_M'], m['J_M'], m['J']
        e = np.eye(4 + nf)
        v_pd, v_dob = e[vel[pd_velocity]], e[vel[dob_velocity]]
        xf_rows = e[4:]
        # tau = (-kp q - kd v_pd + Cf xf + Df[0] v_dob) / (1 - Df[1]), a row over the state
        tau = (-kp * e[0] - kd * v_pd + Cf[0] @ xf_rows + Df[0, 0] * v_dob) / (1.0 - Df[0, 1])
        A = np.zeros((4 + nf, 4 + nf))
        A[0] = e[1]
        A[1] = (K_f * (e[2] - e[0]) - B * e[1]) / J
        A[2] = e[3]
        A[3] = (tau - K_f * (e[2] - e[0]) - B_M * e[3]) / J_M
        A[4:] = Af @ xf_rows + np.outer(Bf[:, 0], v_dob) + np.outer(Bf[:, 1], tau)
        worst = max(worst, float(np.max(np.linalg.eigvals(A).real)))
    return worst


def _spec_raw():
    with open(SPEC, encoding='utf-8') as fh:
        return yaml.safe_load(fh)


@pytest.fixture(scope='module')
def paper():
    """Paper spec and its design records keyed by joint."""
    spec = load_spec(SPEC)
    records, reasons = design_spec(spec)
    return spec, {r['joint']: r for r in records}, reasons


def test_default_velocities_are_the_controllers():
    """Test the spec defaults to dob_controller's chosen signals (motor velocity)."""
    spec = load_spec(SPEC)
    for js in spec['joints']:
        assert js['pd_velocity'] == CHOSEN_PD_VELOCITY == 'motor'
        assert js['dob_velocity'] == CHOSEN_DOB_VELOCITY == 'motor'


@pytest.mark.parametrize('fname', FILTERS)
def test_deployed_loop_stable_and_matches_independent(paper, fname):
    """Test deployed family loop: stable for paper + binomial filters, worst Re independent."""
    spec, recs, _ = paper
    for js in spec['joints']:
        if fname not in recs[js['name']]['filters']:
            continue
        f = recs[js['name']]['filters'][fname]
        c = f['certificate']['conditions']['family_closed_loop']
        ref = _independent_worst(family_members(js['plant']), f['num'], f['den'], js['J_n'],
                                 js['B_n'], js['kp'], js['kd'], 'motor', 'motor')
        assert c['holds'] and c['max_real_pole'] < 0.0
        assert c['max_real_pole'] == pytest.approx(ref, abs=1e-6)
        # the paper's loop of eq. (3) stays reported, unstable, and does not count
        p = f['certificate']['conditions']['family_closed_loop_paper']
        assert not p['holds'] and p['max_real_pole'] > 5.0
        ref_link = _independent_worst(family_members(js['plant']), f['num'], f['den'],
                                      js['J_n'], js['B_n'], js['kp'], js['kd'], 'link', 'link')
        assert p['max_real_pole'] == pytest.approx(ref_link, rel=1e-6)


def test_paper_filters_worst_eigenvalue_matches_readme(paper):
    """Test Q_opt1 / Q_opt2 worst Re agree with dob_controller's README table (J grid differs)."""
    _, recs, _ = paper
    c1 = recs['joint1']['filters']['paper_eq25']['certificate']['conditions']
    c2 = recs['joint2']['filters']['paper_eq26']['certificate']['conditions']
    assert c1['family_closed_loop']['max_real_pole'] == pytest.approx(-0.2997, abs=2e-3)
    assert c1['family_closed_loop']['worst_member']['J'] == pytest.approx(230.0)
    assert c2['family_closed_loop']['max_real_pole'] == pytest.approx(-1.5346, abs=2e-3)
    assert c1['family_closed_loop_paper']['max_real_pole'] == pytest.approx(7.0076, abs=2e-3)
    assert c1['family_closed_loop_paper']['worst_member']['J'] == pytest.approx(50.0)


def test_certificate_text_says_both(paper):
    """Test the certificate text has the paper line (info) and the deployed line (ok)."""
    _, recs, _ = paper
    f = recs['joint1']['filters']['optimal']
    text = format_certificate('joint1', 'optimal', f['certificate'])
    assert f['certificate']['certified']
    assert "info closed loop, paper's PD on link velocity" in text
    assert 'unstable, worst Re = +6.7' in text and 'at J = 50' in text
    assert 'ok   closed loop as deployed (D and DOB on motor velocity)' in text
    assert 'stable, worst Re = -0.44' in text and 'at J = 230' in text


def test_paper_loop_never_refuses(paper):
    """Test strict-mode reasons name (4) but neither family loop on the paper spec."""
    _, _, reasons = paper
    assert reasons and all('eq4' in r for r in reasons)
    assert not any('family_closed_loop' in r for r in reasons)
    spec = load_spec(SPEC)
    design_spec(spec, strict=True, trust_weights=True)    # nothing left to refuse


def test_link_pd_velocity_reports_unstable():
    """Test pd_velocity: link -> deployed loop unstable, not certified, strict names it."""
    raw = _spec_raw()
    raw['joints'].pop('joint2')
    raw['joints']['joint1']['controller']['pd_velocity'] = 'link'
    spec = validate_spec(raw, 'link_pd.yaml')
    js = spec['joints'][0]
    assert (js['pd_velocity'], js['dob_velocity']) == ('link', 'motor')
    records, reasons = design_spec(spec)
    for key in ('paper_eq25', 'optimal', 'binomial'):
        f = records[0]['filters'][key]
        c = f['certificate']['conditions']['family_closed_loop']
        assert not c['holds'] and c['max_real_pole'] > 0.0
        assert not f['certificate']['certified']
        ref = _independent_worst(family_members(js['plant']), f['num'], f['den'], js['J_n'],
                                 js['B_n'], js['kp'], js['kd'], 'link', 'motor')
        assert c['max_real_pole'] == pytest.approx(ref, abs=1e-6)
    c25 = records[0]['filters']['paper_eq25']['certificate']['conditions']
    assert c25['family_closed_loop']['max_real_pole'] == pytest.approx(0.4983, abs=2e-3)
    text = format_certificate('joint1', 'optimal', records[0]['filters']['optimal']['certificate'])
    assert 'FAIL closed loop as deployed (D on link velocity, DOB on motor velocity)' in text
    with pytest.raises(DesignRefused) as exc:
        design_spec(spec, strict=True, trust_weights=True)
    msg = str(exc.value)
    assert 'joint1 optimal: fails family_closed_loop (closed loop as deployed' in msg
    assert 'joint1 binomial: fails family_closed_loop' in msg and 'eq4' not in msg


@pytest.mark.parametrize('key, value', [('pd_velocity', 'encoder'), ('dob_velocity', 3)])
def test_bad_velocity_names_file_and_key(tmp_path, key, value):
    """Test a bad pd_velocity / dob_velocity raises ValueError naming the file and key."""
    raw = _spec_raw()
    raw['joints']['joint2']['controller'][key] = value
    path = tmp_path / 'bad_velocity.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ValueError) as exc:
        load_spec(str(path))
    assert str(path) in str(exc.value)
    assert f'joints.joint2.controller.{key}' in str(exc.value)
