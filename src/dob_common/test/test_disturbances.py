"""Tests of dob_common.signals.disturbance: values, sums, validation, flat columns."""

import math

import numpy as np
import pytest

from dob_common.signals.disturbance import (build_profile, spec_from_columns,
                                            validate_profile, zero_profile)


@pytest.mark.parametrize('n', [1, 2, 6])
def test_none_forms_give_zero(n):
    for entry in (None, 'none', [], {'type': 'none'}):
        p = build_profile([entry] * n, n)
        assert p.n_joints == n
        assert np.array_equal(p.evaluate(3.0), np.zeros(n))
    assert np.array_equal(zero_profile(n).evaluate(1.0), np.zeros(n))
    assert np.array_equal(build_profile(None, n).evaluate(1.0), np.zeros(n))


def test_step_switches_at_t0():
    p = build_profile([{'type': 'step', 't0': 20.0, 'amplitude': 1.0}])   # Fig. 11
    assert p.evaluate(19.999)[0] == 0.0
    assert p.evaluate(20.0)[0] == 1.0
    assert p.evaluate(100.0)[0] == 1.0


def test_sinusoid_values():
    p = build_profile([{'type': 'sinusoid', 'amplitude': 1.0, 'frequency': 0.5}])  # Fig. 10
    for t in (0.0, 1.0, math.pi, 7.3):
        assert p(t)[0] == pytest.approx(math.sin(0.5 * t))
    q = build_profile([{'type': 'sinusoid', 'amplitude': 2.0, 'frequency': 3.0,
                        'phase': math.pi / 2}])
    assert q(0.0)[0] == pytest.approx(2.0)
    assert q(math.pi / 6)[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize('n', [2, 6])
def test_sums_per_joint(n):
    spec = [[] for _ in range(n)]
    spec[n - 1] = [{'type': 'step', 't0': 1.0, 'amplitude': 2.0},
                   {'type': 'step', 't0': 2.0, 'amplitude': -0.5},
                   {'type': 'sinusoid', 'amplitude': 1.0, 'frequency': 2.0, 'phase': 0.3}]
    p = build_profile(spec, n)
    for t in (0.5, 1.5, 2.5):
        expected = np.zeros(n)
        expected[n - 1] = (2.0 * (t >= 1.0) - 0.5 * (t >= 2.0) + math.sin(2.0 * t + 0.3))
        np.testing.assert_allclose(p.evaluate(t), expected)
    out = np.full(n, np.nan)
    assert p.evaluate(1.5, out=out) is out
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize('spec, n, fragment', [
    ([{'type': 'ramp', 'amplitude': 1.0}], 1, 'type must be one of'),
    ([{'type': 'step', 'amplitude': 1.0}], 1, 't0 is missing'),
    ([{'type': 'sinusoid', 'amplitude': 1.0}], 1, 'frequency is missing'),
    ([{'type': 'step', 't0': 0.0, 'amplitude': float('nan')}], 1, 'amplitude must be finite'),
    ([{'type': 'step', 't0': 0.0, 'amplitude': '1'}], 1, 'amplitude must be a number'),
    ([{'type': 'step', 't0': 0.0, 'amplitude': True}], 1, 'amplitude must be a number'),
    ([{'type': 'step', 't0': 0.0, 'amplitude': 1.0, 'frequency': 1.0}], 1, 'unknown key'),
    ([{'type': 'sinusoid', 'amplitude': 1.0, 'frequency': -1.0}], 1,
     'frequency must be a number >= 0'),
    (['none'], 2, 'expected 2'),
    ([3.0], 1, 'entry must be'),
    ([[5]], 1, 'must be a mapping'),
    ({'type': 'step'}, 1, 'one entry per joint'),
])
def test_validation_reasons(spec, n, fragment):
    reasons = validate_profile(spec, n)
    assert any(fragment in r for r in reasons), reasons
    with pytest.raises(ValueError, match='invalid disturbance spec'):
        build_profile(spec, n)


def test_validation_reports_every_reason():
    spec = [{'type': 'step'}, {'type': 'sinusoid', 'amplitude': math.inf, 'frequency': 1.0}]
    reasons = validate_profile(spec, 2)
    assert len(reasons) == 3   # t0 missing, amplitude missing, amplitude not finite
    assert validate_profile([{'type': 'step', 't0': 1, 'amplitude': 2}, None], 2) == []


def test_spec_from_columns_matches_nested_spec():
    spec, reasons = spec_from_columns(
        3, joint=[0, 2, 2], kind=['step', 'sinusoid', 'none'], amplitude=[1.0, 0.5, 0.0],
        t0=[20.0, 0.0, 0.0], frequency=[0.0, 0.5, 0.0], phase=[0.0, 0.1, 0.0])
    assert reasons == []
    p = build_profile(spec, 3)
    np.testing.assert_allclose(p.evaluate(21.0), [1.0, 0.0, 0.5 * math.sin(0.5 * 21.0 + 0.1)])


def test_spec_from_columns_reasons():
    spec, reasons = spec_from_columns(2, joint=[0], kind=['step', 'step'], amplitude=[1.0])
    assert spec is None and any('joint has 1 entries' in r for r in reasons)
    spec, reasons = spec_from_columns(2, joint=[5], kind=['step'], amplitude=[1.0], t0=[0.0])
    assert spec is None and any('joint must be an index' in r for r in reasons)
    spec, reasons = spec_from_columns(1, joint=[0], kind=['sinusoid'], amplitude=[1.0])
    assert any('frequency must be finite' in r for r in reasons)
