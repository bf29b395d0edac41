r"""Broadband identification excitation added to the motor torque.

Per joint one of

- ``none``: nothing (the default; the control law then has no excitation at all; not
  ``off``, which YAML and the ROS parameter tools read as a bool);
- ``multisine``: a periodic multisine :math:`e(t) = \sum_l a \cos(\omega_l t' + \phi_l)`
  on every harmonic :math:`\omega_l = 2\pi l / T_p` of the period :math:`T_p` inside the band
  ``[band_lo, band_hi]`` (flat amplitude spectrum), with Schroeder phases
  :math:`\phi_l = -\pi l (l - 1) / L` (low crest factor) or phases drawn uniformly from a
  seeded generator, scaled so that its peak over one period is ``amplitude``;
- ``chirp``: a logarithmic sweep :math:`a \sin\phi(t')` from ``band_lo`` to ``band_hi`` over
  ``duration``, :math:`\phi(t') = \omega_{lo} T \, (K^{t'/T} - 1)/\ln K`,
  :math:`K = \omega_{hi}/\omega_{lo}`.

with :math:`t' = t - t_{start}`; the signal is zero before ``start_time`` and after
``start_time + duration``. An integer number of multisine periods in the window gives
leakage-free spectra; the estimator uses the signal itself as the reference (instrument) of
the closed-loop frequency-response estimate, so it must be recorded (``JointControlState.
excitation``). The module does not import rclpy.
"""

# excitation.py - multisine / log-chirp torque excitation per joint, vectorised over joints.

import dataclasses
import math

import numpy as np

from dob_common.signals.fields import check_fields, fields

__all__ = ['EXCITATION_TYPES', 'PHASE_TYPES', 'HARMONIC_TYPES', 'JointExcitation', 'Excitation',
           'validate_excitation', 'excitation_from_params', 'validate_excitation_params',
           'EXCITATION_KEYS']

#: Accepted ``type`` values.
EXCITATION_TYPES = ('none', 'multisine', 'chirp')
#: Accepted multisine ``phases`` values.
PHASE_TYPES = ('schroeder', 'random')
#: Per-joint parameter keys ``<joint>.excitation.<key>`` (see dob_controller.params.SCHEMA).
EXCITATION_KEYS = ('type', 'amplitude', 'band_lo', 'band_hi', 'duration', 'start_time',
                   'period', 'phases', 'seed', 'harmonics')
#: Accepted multisine ``harmonics`` values.
HARMONIC_TYPES = ('all', 'odd')
_MAX_LINES = 4000


@dataclasses.dataclass(frozen=True)
class JointExcitation:
    """Excitation of one joint; fields as the ``<joint>.excitation.*`` parameters.

    Parameters
    ----------
    type : {'none', 'multisine', 'chirp'}
        Signal kind.
    amplitude : float >= 0
        Peak torque [N m].
    band_lo, band_hi : float > 0
        Band [rad/s], ``band_lo < band_hi``.
    duration : float > 0
        Active time from ``start_time`` [s] (the sweep time of a chirp).
    start_time : float >= 0
        Start, on the controller's time axis (0 = its first state) [s].
    period : float > 0
        Multisine period [s]; frequency resolution ``2 pi / period``.
    phases : {'schroeder', 'random'}
        Multisine phases.
    seed : int >= 0
        Seed of the random phases.
    harmonics : {'all', 'odd'}
        Multisine lines on every harmonic of ``2 pi / period`` in the band, or on the odd
        ones only: then every second-order distortion of the plant (gravity, Coriolis terms)
        falls on the even, unexcited harmonics and does not bias the estimate at the lines.

    """

    type: str = 'none'  # noqa: A003 (the parameter's name)
    amplitude: float = 0.0
    band_lo: float = 1.0
    band_hi: float = 100.0
    duration: float = 10.0
    start_time: float = 0.0
    period: float = 10.0
    phases: str = 'schroeder'
    seed: int = 0
    harmonics: str = 'all'

    def lines(self):
        """Return the multisine lines ``(omega, phase)``; empty unless ``multisine``."""
        if self.type != 'multisine':
            return np.zeros(0), np.zeros(0)
        w0 = 2.0 * math.pi / self.period
        first = math.ceil(self.band_lo / w0 - 1e-9)
        idx = np.arange(first, math.floor(self.band_hi / w0 + 1e-9) + 1)
        idx = idx[idx >= 1]
        if self.harmonics == 'odd':
            idx = idx[idx % 2 == 1]
        n = idx.size
        if self.phases == 'random':
            phase = np.random.default_rng(int(self.seed)).uniform(-math.pi, math.pi, n)
        else:
            m = np.arange(1, n + 1)
            phase = -math.pi * m * (m - 1) / max(n, 1)
        return idx * w0, phase

    def signal(self, t):
        """Return the excitation at times ``t`` (array) [N m]; reference implementation."""
        t = np.asarray(t, dtype=float)
        tau = t - self.start_time
        active = (tau >= 0.0) & (tau <= self.duration)
        if self.type == 'none' or self.amplitude == 0.0:
            return np.zeros_like(t)
        if self.type == 'chirp':
            k = math.log(self.band_hi / self.band_lo)
            ph = self.band_lo * self.duration / k * np.expm1(
                np.clip(tau, 0.0, None) / self.duration * k)
            return np.where(active, self.amplitude * np.sin(ph), 0.0)
        w, phase = self.lines()
        gain = self.amplitude / self._peak(w, phase)
        out = np.zeros_like(t)
        for wl, pl in zip(w, phase):
            out += np.cos(wl * tau + pl)
        return np.where(active, gain * out, 0.0)

    def _peak(self, w, phase):
        """Return the peak of the unit-amplitude multisine over one period (dense grid)."""
        n = int(min(max(4096, 16 * w[-1] * self.period / (2 * math.pi)), 2 ** 18))
        grid = np.linspace(0.0, self.period, n, endpoint=False)
        total = np.zeros(n)
        for wl, pl in zip(w, phase):
            total += np.cos(wl * grid + pl)
        return float(np.max(np.abs(total)))


def validate_excitation(e):
    """Return the reasons why a :class:`JointExcitation`-like mapping is unusable."""
    get = (lambda k: e.get(k)) if isinstance(e, dict) else (lambda k: getattr(e, k))
    kind = get('type')
    reasons = check_fields('excitation ', _ROWS, {'type': kind})
    if reasons:
        return reasons
    reasons = check_fields('excitation ', _ROWS, {k: get(k) for k in _ROWS if k != 'type'})
    if reasons or kind == 'none':
        return reasons
    nums = {k: float(get(k)) for k in _ROWS if _ROWS[k].type != 'string'}
    if not nums['band_lo'] < nums['band_hi']:
        reasons.append(f'excitation band needs 0 < band_lo < band_hi, got '
                       f"[{nums['band_lo']:g}, {nums['band_hi']:g}]")
    if nums['seed'] != int(nums['seed']):
        reasons.append(f"excitation seed must be a non-negative integer, got {nums['seed']!r}")
    if not reasons and kind == 'multisine':
        w0 = 2.0 * math.pi / nums['period']
        first = max(math.ceil(nums['band_lo'] / w0 - 1e-9), 1)
        last = math.floor(nums['band_hi'] / w0 + 1e-9)
        n_lines = last - first + 1 if get('harmonics') != 'odd' else (last + 1) // 2 - first // 2
        if n_lines < 1:
            reasons.append(f"excitation band [{nums['band_lo']:g}, {nums['band_hi']:g}] rad/s "
                           f"holds no harmonic of the period {nums['period']:g} s")
        elif n_lines > _MAX_LINES:
            reasons.append(f'excitation multisine has {n_lines} lines (> {_MAX_LINES}): shorten '
                           'the period or narrow the band')
    return reasons


#: The fields of an excitation (:func:`dob_common.signals.fields.fields`).
_ROWS = fields(type=('none', EXCITATION_TYPES), amplitude=(0.0, 0.0), band_lo=(1.0, 0.0, 'open'),
               band_hi=(1.0, 0.0, 'open'), duration=(1.0, 0.0, 'open'), start_time=(0.0, 0.0),
               period=(1.0, 0.0, 'open'), seed=(0.0, 0.0), harmonics=('all', HARMONIC_TYPES),
               phases=('schroeder', PHASE_TYPES))


class Excitation:
    """Excitation of ``n`` joints, evaluated for all joints in one call.

    Parameters
    ----------
    joints : sequence of JointExcitation
        One per joint (``none`` entries contribute zero).

    Raises
    ------
    ValueError
        A joint's excitation is invalid (the reasons, joint index first).

    """

    def __init__(self, joints):
        self.joints = tuple(joints)
        self.n_joints = len(self.joints)
        for i, e in enumerate(self.joints):
            why = validate_excitation(e)
            if why:
                raise ValueError(f'joint {i}: ' + '; '.join(why))
        ws, ps, gs, idx = [], [], [], []
        chirps = []
        for i, e in enumerate(self.joints):
            if e.type == 'multisine' and e.amplitude > 0.0:
                w, p = e.lines()
                ws.append(w)
                ps.append(p)
                gs.append(np.full(w.size, e.amplitude / e._peak(w, p)))
                idx.append(np.full(w.size, i))
            elif e.type == 'chirp' and e.amplitude > 0.0:
                chirps.append((i, e, math.log(e.band_hi / e.band_lo)))
        self._w = np.concatenate(ws) if ws else np.zeros(0)
        self._p = np.concatenate(ps) if ps else np.zeros(0)
        self._g = np.concatenate(gs) if gs else np.zeros(0)
        self._idx = np.concatenate(idx).astype(int) if idx else np.zeros(0, dtype=int)
        self._start = np.array([e.start_time for e in self.joints], dtype=float)
        self._end = self._start + np.array([e.duration for e in self.joints], dtype=float)
        self._chirps = chirps
        self.active = bool(self._w.size or chirps)

    def evaluate(self, t):
        """Return the excitation torque of every joint at time ``t`` [s] (array, N m)."""
        out = np.zeros(self.n_joints)
        if self._w.size:
            tau = t - self._start[self._idx]
            vals = self._g * np.cos(self._w * tau + self._p)
            out += np.bincount(self._idx, weights=vals, minlength=self.n_joints)
        for i, e, k in self._chirps:
            tau = t - e.start_time
            if tau >= 0.0:
                out[i] = e.amplitude * math.sin(e.band_lo * e.duration / k
                                                * math.expm1(tau / e.duration * k))
        on = (t >= self._start) & (t <= self._end)
        return np.where(on, out, 0.0)


def _joint_value(params, joint, key, default):
    v = params.get(f'{joint}.excitation.{key}')
    return default if v is None else v


_DEFAULTS = {f.name: f.default for f in dataclasses.fields(JointExcitation)}


def validate_excitation_params(params, joints):
    """Return reasons for every ``<joint>.excitation.*`` group of a parameter dict."""
    reasons = []
    for j in joints:
        e = {k: _joint_value(params, j, k, _DEFAULTS[k]) for k in EXCITATION_KEYS}
        reasons += [f'{j}.{r}' for r in validate_excitation(e)]
    return reasons


def excitation_from_params(params, joints=None):
    """Return an :class:`Excitation`, or ``None`` when every joint's type is ``none``.

    ``None`` keeps the control law free of any excitation cost and bit-identical to a law
    built without it.
    """
    joints = params['joints'] if joints is None else joints
    groups = []
    for j in joints:
        e = {k: _joint_value(params, j, k, _DEFAULTS[k]) for k in EXCITATION_KEYS}
        e['seed'] = int(e['seed'])
        e = {k: (float(v) if k not in ('type', 'phases', 'seed', 'harmonics') else v)
             for k, v in e.items()}
        groups.append(JointExcitation(**e))
    if all(g.type == 'none' or g.amplitude == 0.0 for g in groups):
        return None
    return Excitation(groups)
