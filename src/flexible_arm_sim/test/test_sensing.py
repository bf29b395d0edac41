"""Tests of flexible_arm_sim.sensing: quantisation bound, noise statistics, delay, seeds."""

import numpy as np
import pytest

from flexible_arm_sim.sensing import SensorModel


def _states(n_steps, n=2, seed=1):
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(-3.0, 3.0, n) for _ in range(4)) for _ in range(n_steps)]


def test_off_is_identity_bit_exactly():
    s = SensorModel()
    assert not s.enabled
    for q, qd, q_m, qd_m in _states(50):
        out = s.measure(q, qd, q_m, qd_m)
        assert all(a is b for a, b in zip(out, (q, qd, q_m, qd_m)))   # the very same arrays


@pytest.mark.parametrize('res', [1e-4, 2 * np.pi / 4096, 0.01])
def test_quantisation_error_is_at_most_half_a_count(res):
    s = SensorModel(link_resolution=res, motor_resolution=2 * res)
    for q, qd, q_m, qd_m in _states(2000):
        mq, mqd, mqm, mqdm = s.measure(q, qd, q_m, qd_m)
        assert np.all(np.abs(mq - q) <= res / 2 * (1 + 1e-12))
        assert np.all(np.abs(mqm - q_m) <= res * (1 + 1e-12))
        # the measured angle is an integer number of counts; rates untouched
        assert np.allclose(mq / res, np.round(mq / res), atol=1e-9)
        assert mqd is qd and mqdm is qd_m


def test_quantisation_error_is_uniform():
    res = 1e-3
    s = SensorModel(link_resolution=res)
    err = np.concatenate([s.measure(q, qd, qm, qdm)[0] - q
                          for q, qd, qm, qdm in _states(5000)])
    # uniform on [-res/2, res/2]: std res / sqrt(12)
    assert abs(err.std() - res / np.sqrt(12)) < 0.03 * res / np.sqrt(12)


def test_velocity_noise_has_the_set_std_and_zero_mean():
    sigma = 0.05
    s = SensorModel(velocity_noise_std=sigma, seed=7)
    z = np.zeros(2)
    noise = np.array([np.concatenate(s.measure(z, z, z, z)[1::2]) for _ in range(20000)])
    assert abs(noise.std() - sigma) < 0.02 * sigma           # 80000 samples: ~0.25 % sd
    assert abs(noise.mean()) < 4 * sigma / np.sqrt(noise.size)
    # angles untouched
    out = s.measure(np.ones(2), z, np.ones(2), z)
    assert out[0].tolist() == [1.0, 1.0] and out[2].tolist() == [1.0, 1.0]


@pytest.mark.parametrize('d', [1, 3])
def test_delay_is_exact(d):
    s = SensorModel(delay_samples=d)
    states = _states(40)
    out = [s.measure(*x) for x in states]
    for k in range(40):
        src = states[max(k - d, 0)]                         # the first sample repeats
        assert all(np.array_equal(a, b) for a, b in zip(out[k], src)), k


def test_bool_delay_is_one_sample():
    s = SensorModel(delay_samples=True)
    assert s.delay_samples == 1


def test_same_seed_same_sequence_reset_repeats_other_seed_differs():
    kw = {'link_resolution': 1e-3, 'velocity_noise_std': 0.1, 'delay_samples': 2}
    states = _states(100)
    model = SensorModel(seed=3, **kw)
    run = lambda s: [np.concatenate(s.measure(*x)) for x in states]  # noqa: E731
    first = run(model)
    model.reset()
    again = run(model)
    other = run(SensorModel(seed=3, **kw))
    assert all(np.array_equal(x, y) for x, y in zip(first, again))
    assert all(np.array_equal(x, y) for x, y in zip(first, other))
    diff = run(SensorModel(seed=4, **kw))
    assert not all(np.array_equal(x, y) for x, y in zip(first, diff))


def test_from_params_reads_prefixed_keys_and_ignores_others():
    s = SensorModel.from_params({'sensing.link_resolution': 1e-4, 'sensing.seed': 5,
                                 'delay_samples': 1, 'rate_hz': 1000.0})
    assert (s.link_resolution, s.seed, s.delay_samples, s.motor_resolution) == (1e-4, 5, 1, 0.0)
    assert not SensorModel.from_params({}).enabled


@pytest.mark.parametrize('kw', [{'link_resolution': -1.0}, {'velocity_noise_std': np.nan},
                                {'delay_samples': 1.5}, {'seed': 'x'},
                                {'motor_resolution': np.inf}])
def test_bad_settings_raise_naming_the_setting(kw):
    with pytest.raises(ValueError, match=list(kw)[0]):
        SensorModel(**kw)
