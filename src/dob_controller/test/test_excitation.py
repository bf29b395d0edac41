"""Tests of dob_common.signals.excitation and its hook in the control law."""

import math
import os
import sys

from dob_common.signals.excitation import (Excitation, excitation_from_params, JointExcitation,
                                           validate_excitation)
import numpy as np
import pytest
from scipy import signal

from dob_controller.law import control_law_from_params
from dob_controller.params import expand_schema
from dob_controller.validation import validate_params

sys.path.insert(0, os.path.dirname(__file__))
from test_params import make_params  # noqa: E402, I100, I201

DT = 1e-3


def test_multisine_has_power_only_on_its_lines_with_peak_amplitude():
    """One period: the periodogram is flat on the harmonics in the band and zero elsewhere."""
    e = JointExcitation(type='multisine', amplitude=7.5, band_lo=2.0, band_hi=60.0,
                        duration=20.0, period=4.0)
    t = np.arange(0.0, 4.0, DT)
    x = e.signal(t)
    assert np.max(np.abs(x)) == pytest.approx(7.5, rel=2e-3)
    f, p = signal.periodogram(x, fs=1.0 / DT, window='boxcar', scaling='spectrum')
    w = 2 * np.pi * f
    inband = (w >= 2.0 - 1e-9) & (w <= 60.0 + 1e-9)
    lines = p[inband]
    assert inband.sum() == len(e.lines()[0]) == 37       # harmonics 2..38 of 2 pi/4 rad/s
    np.testing.assert_allclose(lines, lines.mean(), rtol=1e-6)
    assert p[~inband].max() < 1e-12 * lines.mean()


def test_schroeder_phases_have_a_lower_crest_factor_than_random():
    """Schroeder phases give a low crest factor (peak/rms), lower than random phases."""
    kw = {'type': 'multisine', 'amplitude': 1.0, 'band_lo': 1.0, 'band_hi': 200.0,
          'period': 10.0}
    t = np.arange(0.0, 10.0, DT)
    cf = {}
    for ph in ('schroeder', 'random'):
        x = JointExcitation(phases=ph, seed=3, **kw).signal(t)
        cf[ph] = np.max(np.abs(x)) / np.sqrt(np.mean(x ** 2))
    assert cf['schroeder'] < 2.0 < cf['random']


def test_random_phases_depend_on_the_seed_only():
    """Same seed, same signal; another seed, another signal."""
    kw = {'type': 'multisine', 'amplitude': 1.0, 'band_lo': 1.0, 'band_hi': 50.0,
          'phases': 'random'}
    t = np.arange(0.0, 2.0, DT)
    a, b = (JointExcitation(seed=s, **kw).signal(t) for s in (1, 1))
    c = JointExcitation(seed=2, **kw).signal(t)
    assert np.array_equal(a, b) and not np.allclose(a, c)


def test_chirp_matches_scipy_logarithmic_chirp_and_window():
    """Log chirp equals scipy.signal.chirp (independent code); zero outside its window."""
    e = JointExcitation(type='chirp', amplitude=3.0, band_lo=0.5, band_hi=300.0,
                        duration=8.0, start_time=1.5)
    t = np.arange(0.0, 12.0, DT)
    x = e.signal(t)
    ref = 3.0 * signal.chirp(t - 1.5, 0.5 / (2 * np.pi), 8.0, 300.0 / (2 * np.pi),
                             method='logarithmic', phi=-90.0)
    on = (t >= 1.5) & (t <= 9.5)
    np.testing.assert_allclose(x[on], ref[on], atol=1e-9)
    assert np.all(x[~on] == 0.0)


@pytest.mark.parametrize('n', [1, 3])
def test_bank_evaluate_equals_per_joint_signals(n):
    """The vectorised bank gives each joint's own signal, any joint count."""
    joints = []
    for i in range(n):
        kind = ('multisine', 'chirp', 'none')[i % 3]
        joints.append(JointExcitation(type=kind, amplitude=1.0 + i, band_lo=1.0 + i,
                                      band_hi=80.0, duration=5.0, start_time=0.2 * i,
                                      period=2.5, phases='random', seed=i))
    bank = Excitation(joints)
    t = np.arange(0.0, 6.0, 7 * DT)
    got = np.array([bank.evaluate(tk) for tk in t])
    for i, e in enumerate(joints):
        np.testing.assert_allclose(got[:, i], e.signal(t), atol=1e-9)


def _law_run(params, steps=400, seed=0):
    law = control_law_from_params(params)
    rng = np.random.default_rng(seed)
    n = law.n_joints
    out = []
    for k in range(steps):
        q, qd, qm, qdm = (rng.normal(size=n) * 0.1 for _ in range(4))
        tau, diag = law.update(k * DT, q, qd, qm, qdm)
        out.append((tau.copy(), diag))
    return law, out


def test_excitation_off_is_bit_identical_and_costs_nothing():
    """Default (off) rows: no excitation object, the same torques bit for bit."""
    base = make_params(2)
    with_rows = dict(base)
    for j in base['joints']:
        with_rows.update({f'{j}.excitation.type': 'none', f'{j}.excitation.amplitude': 5.0})
    assert excitation_from_params(with_rows) is None
    law_a, a = _law_run(base)
    law_b, b = _law_run(with_rows)
    assert law_b.excitation is None
    for (ta, da), (tb, db) in zip(a, b):
        assert np.array_equal(ta, tb) and db.excitation is None
        assert all(np.array_equal(x, y) for x, y in zip(da[:7], db[:7]))


def test_excitation_is_added_to_the_motor_torque():
    """With excitation on, tau_total = tau_off + e(t) exactly where nothing saturates."""
    base = make_params(2)
    on = dict(base)
    on.update({'j1.excitation.type': 'multisine', 'j1.excitation.amplitude': 20.0,
               'j1.excitation.band_lo': 1.0, 'j1.excitation.band_hi': 100.0,
               'j1.excitation.period': 2.0, 'j1.excitation.duration': 1.0,
               'j1.excitation.start_time': 0.05})
    assert validate_params(on) == []
    _, a = _law_run(base)
    _, b = _law_run(on)
    exc = JointExcitation(type='multisine', amplitude=20.0, band_lo=1.0, band_hi=100.0,
                          period=2.0, duration=1.0, start_time=0.05)
    t = np.arange(len(a)) * DT
    e_ref = exc.signal(t)
    got = np.array([db.excitation for _, db in b])
    np.testing.assert_allclose(got[:, 1], e_ref, atol=1e-9)
    assert np.all(got[:, 0] == 0.0)
    # the DOB sees the applied torque, so the two runs differ only through e(t) and the
    # observer's response to it: compare the first tick the excitation acts
    k = int(np.argmax(np.abs(e_ref) > 0))
    np.testing.assert_allclose(b[k][0][1] - a[k][0][1], e_ref[k], atol=1e-9)
    assert np.array_equal(b[k - 1][0], a[k - 1][0])


@pytest.mark.parametrize('key, value, needle', [
    ('type', 'noise', 'excitation type must be none, multisine or chirp'),
    ('band_lo', 200.0, 'band_lo < band_hi'),
    ('seed', 1.5, 'seed must be a non-negative integer'),
    ('phases', 'zero', 'phases must be schroeder or random'),
    ('period', 0.05, 'holds no harmonic'),
    ('amplitude', float('nan'), 'j0.excitation.amplitude must be finite'),
])
def test_bad_excitation_parameters_are_refused_by_name(key, value, needle):
    """Each bad value is refused, naming the joint and the key."""
    p = make_params(1)
    p.update({'j0.excitation.type': 'multisine', 'j0.excitation.amplitude': 1.0,
              'j0.excitation.band_lo': 1.0, 'j0.excitation.band_hi': 50.0})
    assert validate_params(p) == []
    p[f'j0.excitation.{key}'] = value
    reasons = validate_params(p)
    assert any(needle in r and 'j0.' in r for r in reasons), reasons


def test_schema_rows_expand_per_joint():
    """Every joint gets its excitation rows; off by default."""
    specs = {s.name: s for s in expand_schema(['a', 'b'])}
    for j in ('a', 'b'):
        assert specs[f'{j}.excitation.type'].default == 'none'
        assert specs[f'{j}.excitation.amplitude'].default == 0.0


def test_validate_excitation_accepts_the_defaults():
    """The dataclass defaults are valid, and off needs no further values."""
    assert validate_excitation(JointExcitation()) == []
    assert math.isfinite(JointExcitation().amplitude)
