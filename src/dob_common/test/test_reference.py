"""Tests of dob_common.signals.reference: hold, step, sine (Fig. 9) and validation."""

import numpy as np
import pytest

from dob_common.signals.reference import JointReference, Reference, validate_reference


def test_fig9_sine_is_1_rad_at_0p4_rad_per_s():
    ref = Reference.sine(2)
    for t in (0.0, 1.0, 7.5):
        r, r_dot = ref.evaluate(t)
        np.testing.assert_allclose(r, np.sin(0.4 * t))
        np.testing.assert_allclose(r_dot, 0.4 * np.cos(0.4 * t))


def test_hold_step_and_sine_mixed_in_one_evaluation():
    ref = Reference([JointReference('hold', offset=0.3),
                     JointReference('step', offset=-0.1, step_time=2.0, step_value=0.5),
                     JointReference('sine', amplitude=2.0, frequency=3.0, offset=1.0,
                                    phase=0.5)])
    r, r_dot = ref.evaluate(1.0)
    np.testing.assert_allclose(r, [0.3, -0.1, 1.0 + 2.0 * np.sin(3.5)])
    np.testing.assert_allclose(r_dot, [0.0, 0.0, 6.0 * np.cos(3.5)])
    r, _ = ref.evaluate(2.0)
    assert r[1] == 0.5


@pytest.mark.parametrize('n', [1, 2, 6])
def test_rate_is_derivative_of_value(n):
    ref = Reference([JointReference('sine', amplitude=0.5 + i, frequency=0.4 * (i + 1),
                                    phase=0.1 * i) for i in range(n)])
    h = 1e-6
    for t in (0.3, 4.0):
        num = (ref.evaluate(t + h)[0] - ref.evaluate(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(ref.evaluate(t)[1], num, rtol=1e-6, atol=1e-8)
        assert ref.evaluate(t)[0].shape == (n,)


@pytest.mark.parametrize('kwargs, words', [
    ({'kind': 'ramp'}, 'one of hold|step|sine'),
    ({'kind': 'sine', 'amplitude': float('nan')}, 'amplitude must be finite'),
    ({'kind': 'sine', 'frequency': -1.0}, 'frequency must be a number >= 0'),
    ({'kind': 'step', 'step_time': -1.0}, 'step_time must be a number >= 0'),
    ({'kind': 'hold', 'offset': 'zero'}, 'offset must be a number'),
    ({'kind': 'hold', 'phase': True}, 'phase must be a number'),
])
def test_validation_names_the_problem(kwargs, words):
    reasons = validate_reference(**kwargs)
    assert any(words in r for r in reasons), reasons
    with pytest.raises(ValueError, match=words):
        JointReference(**kwargs)


def test_valid_reference_has_no_reasons():
    assert validate_reference('sine', 1.0, 0.4) == []
    with pytest.raises(ValueError):
        Reference([])
