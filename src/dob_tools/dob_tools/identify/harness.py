# dob_tools/identify/harness.py - the ROS lockstep loop (simulator + controller) in Python
"""Deterministic closed-loop simulation of the lockstep ROS loop, for fast identification data.

It reproduces, in one process and without ROS, what ``flexible_arm_sim`` in ``lockstep`` mode
and ``dob_controller`` do together at each period ``k``:

1. the simulator publishes the measured state of instant ``t_k`` (through the sensor model:
   encoder quantisation, velocity noise, delay - off by default);
2. the controller answers it with ``tau_k = ControlLaw.update(t_k, measured state)`` (PD +
   DOB + the identification excitation of :mod:`dob_common.signals.excitation`), the observers
   started at the holding torque as the node's ``start_from_measured_torque`` does;
3. the simulator integrates one period with ``tau_k`` held (its own RK4 stepper).

The result is a :class:`Recording` with the fields the controller publishes per joint on
``~/controller_state`` (measured angles and rates, total torque, excitation), i.e. exactly what
the estimator reads from a bag.

Sensor model: :class:`flexible_arm_sim.sensing.SensorModel` when the simulator package has it;
otherwise :class:`_LocalSensorModel`, an equivalent written to the same interface
(``SensorModel(link_resolution, motor_resolution, velocity_noise_std, delay_samples, seed)``,
``reset()``, ``measure(q, qd, q_m, qd_m)``).
"""

import collections
import dataclasses

from dob_controller.law import control_law_from_params
import numpy as np

try:   # the simulator's sensor model (flexible_arm_sim/sensing.py), when present
    from flexible_arm_sim.sensing import SensorModel
    SENSOR_MODEL_SOURCE = 'flexible_arm_sim.sensing'
except ImportError:   # pragma: no cover - depends on the simulator package's version
    SensorModel = None
    SENSOR_MODEL_SOURCE = 'dob_tools.identify.harness (local equivalent)'

__all__ = ['Recording', 'controller_params', 'make_sensor', 'run_closed_loop',
           'SENSOR_MODEL_SOURCE']


class _LocalSensorModel:
    """Quantisation, Gaussian velocity noise and a sample delay (same interface as the sim's)."""

    def __init__(self, link_resolution=0.0, motor_resolution=0.0, velocity_noise_std=0.0,
                 delay_samples=0, seed=0):
        self.link_resolution = float(link_resolution)
        self.motor_resolution = float(motor_resolution)
        self.velocity_noise_std = float(velocity_noise_std)
        self.delay_samples = int(delay_samples)
        self.seed = int(seed)
        self.reset()

    def reset(self):
        """Restart the noise sequence and empty the delay line."""
        self._rng = np.random.Generator(np.random.PCG64(self.seed))
        self._line = collections.deque(maxlen=self.delay_samples + 1)

    def measure(self, q, qd, q_m, qd_m):
        """Return the measured ``(q, qd, q_m, qd_m)`` of this step."""
        def quant(x, r):
            return x if r == 0.0 else r * np.round(x / r)
        s = self.velocity_noise_std
        sample = (quant(q, self.link_resolution),
                  qd + self._rng.normal(0.0, s, np.shape(qd)) if s else qd,
                  quant(q_m, self.motor_resolution),
                  qd_m + self._rng.normal(0.0, s, np.shape(qd_m)) if s else qd_m)
        if not self._line:
            for _ in range(self.delay_samples):
                self._line.append(sample)
        self._line.append(sample)
        return self._line[0]


def make_sensor(sensing=None):
    """Return a sensor model for the mapping ``sensing`` (constructor keywords), or ``None``."""
    if not sensing:
        return None
    cls = SensorModel if SensorModel is not None else _LocalSensorModel
    return cls(**sensing)


@dataclasses.dataclass
class Recording:
    """Per-joint time series of one run, as the controller records them (arrays ``(N, n)``).

    Attributes
    ----------
    names : tuple of str
        Joint names.
    t : ndarray, shape (N,)
        Time from the controller's first state [s].
    position, velocity, motor_position, motor_velocity : ndarray
        Measured link angle [rad], link rate [rad/s], motor angle, motor rate.
    total_torque : ndarray
        Torque commanded to (and applied by) the motors [N m].
    excitation : ndarray
        Identification excitation contained in ``total_torque`` [N m].
    meta : dict
        Condition (posture, payload), sensing, excitation, controller settings.

    """

    names: tuple
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    motor_position: np.ndarray
    motor_velocity: np.ndarray
    total_torque: np.ndarray
    excitation: np.ndarray
    meta: dict = dataclasses.field(default_factory=dict)

    @property
    def dt(self):
        """Return the sample period [s] (median step of ``t``)."""
        return float(np.median(np.diff(self.t)))


def controller_params(names, posture, kp, kd, j_n, b_n, filters, dob_enabled=True,
                      excitation=None, rate_hz=1000.0, torque_limit=1.0e5):
    """Return a ``dob_controller`` parameter dict holding ``posture`` (hold references).

    Parameters
    ----------
    names : sequence of str
        Joint names.
    posture : array_like
        Hold reference per joint [rad].
    kp, kd, j_n, b_n : array_like
        Gains and nominal model per joint.
    filters : sequence of (num, den)
        Q-filter per joint.
    dob_enabled : bool
        Add the disturbance estimate.
    excitation : dict, optional
        ``{joint: {type, amplitude, band_lo, band_hi, duration, start_time, period, phases,
        seed}}`` (the ``<joint>.excitation.*`` parameters); other joints get none.
    rate_hz : float
        Control rate [Hz].
    torque_limit : float
        Torque and estimate limit [N m] (large: the linear test is not to saturate).

    """
    n = len(names)
    bc = [np.broadcast_to(np.asarray(v, dtype=float), (n,))
          for v in (kp, kd, j_n, b_n, posture)]
    p = {'joints': list(names), 'rate_hz': float(rate_hz), 'dob_enabled': bool(dob_enabled),
         'active_profile': '', 'profiles': []}
    for i, j in enumerate(names):
        num, den = filters[i]
        p.update({f'{j}.kp': float(bc[0][i]), f'{j}.kd': float(bc[1][i]),
                  f'{j}.nominal_inertia': float(bc[2][i]),
                  f'{j}.nominal_damping': float(bc[3][i]),
                  f'{j}.q_num': [float(v) for v in num], f'{j}.q_den': [float(v) for v in den],
                  f'{j}.torque_limit': float(torque_limit),
                  f'{j}.disturbance_limit': float(torque_limit),
                  f'{j}.reference.type': 'hold', f'{j}.reference.offset': float(bc[4][i])})
        for key, value in ((excitation or {}).get(j) or {}).items():
            p[f'{j}.excitation.{key}'] = value
    return p


def run_closed_loop(plant, params, posture, duration, sensing=None, meta=None):
    """Simulate the lockstep loop from rest at ``posture``; return a :class:`Recording`.

    Parameters
    ----------
    plant : ArmPlant or PendulumJointPlant
        The plant (:mod:`.plants`).
    params : dict
        ``dob_controller`` parameters (:func:`controller_params`); validated by the builder.
    posture : array_like
        Start posture [rad] (the arm starts at rest there, held by the equilibrium torque).
    duration : float > 0
        Simulated time [s].
    sensing : dict, optional
        Sensor model keywords (``link_resolution``, ``motor_resolution``,
        ``velocity_noise_std``, ``delay_samples``, ``seed``); ``None``: ideal sensors.
    meta : dict, optional
        Extra metadata stored in the recording.

    """
    law = control_law_from_params(params)
    dt = 1.0 / float(params.get('rate_hz', 1000.0))
    n = plant.n_joints
    tau0, x = plant.equilibrium(np.asarray(posture, dtype=float))
    # as the node with start_from_measured_torque: the observers start at the holding torque
    law.tau_applied = tau0.copy()
    law.dob.initialise(np.zeros(n), tau0, tau0)
    sensor = make_sensor(sensing)
    steps = int(round(duration / dt))
    out = np.empty((6, steps, n))
    t = np.arange(steps) * dt
    for k in range(steps):
        q, qd, qm, qdm = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
        if sensor is not None:
            q, qd, qm, qdm = sensor.measure(q, qd, qm, qdm)
        tau, diag = law.update(t[k], q, qd, qm, qdm)
        out[0, k], out[1, k], out[2, k], out[3, k] = q, qd, qm, qdm
        out[4, k] = tau
        out[5, k] = 0.0 if diag.excitation is None else diag.excitation
        x = plant.step(x, tau, dt)
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f'closed loop diverged at t = {t[k]:.3f} s')
    info = {'posture': [float(v) for v in np.asarray(posture, dtype=float)],
            'sensing': dict(sensing or {}), 'sensor_model': SENSOR_MODEL_SOURCE}
    info.update(meta or {})
    return Recording(tuple(params['joints']), t, out[0].copy(), out[1].copy(), out[2].copy(),
                     out[3].copy(), out[4].copy(), out[5].copy(), info)
