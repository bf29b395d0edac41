# flexible_arm_sim/sensing.py - what real encoders and velocity estimates give (no ROS)
"""Sensor model of the simulator: encoder quantisation, velocity noise, measurement delay.

Off by default: with every setting at 0, :meth:`SensorModel.measure` returns its inputs
unchanged (bit for bit), so lockstep runs without sensing are identical to runs before this
model existed. Each effect on its own:

- **Encoder quantisation** of the link and the motor angles: ``q_meas = r round(q / r)`` with
  resolution ``r`` [rad] (an ideal incremental encoder of ``2 pi / r`` counts per turn,
  counting from the start pose; error in ``[-r/2, r/2]``). ``r = 0``: exact.
- **Velocity noise**: white Gaussian noise of standard deviation ``sigma`` [rad/s] added to
  the link and motor rates (a velocity estimate from a differentiated encoder or a tacho),
  drawn from ``numpy.random.Generator(PCG64(seed))``, so a run repeats exactly for a seed;
  :meth:`SensorModel.reset` restarts the sequence.
- **Measurement delay** of ``d`` samples: the values published at step k are the measured
  values of step ``k - d`` (the first ``d`` steps repeat the first sample, as a sensor that
  has nothing older yet). Quantisation and noise are applied to the sample when it is taken.

References
----------
.. [1] Z. Yun and J. Su, IEEE Trans. Control Syst. Technol., 2014 (the simulated arm).

"""

import collections

import numpy as np

__all__ = ['SensorModel']


def _check(name, value, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f'{name} must be a number, got {value!r}')
    if integer and int(value) != value:
        raise ValueError(f'{name} must be an integer, got {value!r}')
    if not np.isfinite(value) or value < 0:
        raise ValueError(f'{name} must be finite and >= 0, got {value!r}')
    return int(value) if integer else float(value)


class SensorModel:
    """Measured ``(q, qd, q_m, qd_m)`` from the true ones; see the module docstring.

    Parameters
    ----------
    link_resolution, motor_resolution : float >= 0
        Encoder resolution of link and motor angles [rad]; 0: exact.
    velocity_noise_std : float >= 0
        Standard deviation of the noise on link and motor rates [rad/s]; 0: none.
    delay_samples : int >= 0 (a bool counts as 0 / 1)
        Samples of measurement delay; 0: none.
    seed : int >= 0
        Seed of the noise generator.

    Examples
    --------
    >>> import numpy as np
    >>> s = SensorModel(link_resolution=0.01)
    >>> s.measure(np.array([0.123]), np.zeros(1), np.zeros(1), np.zeros(1))[0].tolist()
    [0.12]

    """

    def __init__(self, link_resolution=0.0, motor_resolution=0.0, velocity_noise_std=0.0,
                 delay_samples=0, seed=0):
        self.link_resolution = _check('link_resolution', link_resolution)
        self.motor_resolution = _check('motor_resolution', motor_resolution)
        self.velocity_noise_std = _check('velocity_noise_std', velocity_noise_std)
        self.delay_samples = _check('delay_samples', int(delay_samples)
                                    if isinstance(delay_samples, bool) else delay_samples,
                                    integer=True)
        self.seed = _check('seed', seed, integer=True)
        self.reset()

    @classmethod
    def from_params(cls, params):
        """Build from a mapping with keys as the constructor's (``sensing.`` prefix allowed).

        Parameters
        ----------
        params : dict
            E.g. ``{'sensing.link_resolution': 1e-4, 'sensing.seed': 3}``; missing keys take
            the defaults (off), other keys are ignored.

        Returns
        -------
        SensorModel

        """
        keys = ('link_resolution', 'motor_resolution', 'velocity_noise_std', 'delay_samples',
                'seed')
        kwargs = {}
        for key in keys:
            for name in (key, 'sensing.' + key):
                if name in params:
                    kwargs[key] = params[name]
        return cls(**kwargs)

    @property
    def enabled(self):
        """Return True when any effect is on (``measure`` is then not the identity)."""
        return bool(self.link_resolution or self.motor_resolution or
                    self.velocity_noise_std or self.delay_samples)

    def reset(self):
        """Forget the delay line and restart the noise sequence of the seed."""
        self._rng = np.random.Generator(np.random.PCG64(self.seed))
        self._line = collections.deque(maxlen=self.delay_samples + 1)

    @staticmethod
    def _quantise(x, resolution):
        if resolution == 0.0:
            return x
        return resolution * np.round(np.asarray(x, dtype=float) / resolution)

    def measure(self, q, qd, q_m, qd_m):
        """Return the measured ``(q, qd, q_m, qd_m)`` published this step.

        Parameters
        ----------
        q, qd, q_m, qd_m : ndarray, shape (n,)
            True link angles [rad], link rates [rad/s], motor angles, motor rates.

        Returns
        -------
        tuple of ndarray
            The measured values (the inputs themselves when the model is off).

        """
        if not self.enabled:
            return q, qd, q_m, qd_m
        sample = (self._quantise(q, self.link_resolution),
                  qd if self.velocity_noise_std == 0.0 else
                  qd + self._rng.normal(0.0, self.velocity_noise_std, np.shape(qd)),
                  self._quantise(q_m, self.motor_resolution),
                  qd_m if self.velocity_noise_std == 0.0 else
                  qd_m + self._rng.normal(0.0, self.velocity_noise_std, np.shape(qd_m)))
        line = self._line
        if not line:
            for _ in range(self.delay_samples):
                line.append(sample)
        line.append(sample)
        return line[0]
