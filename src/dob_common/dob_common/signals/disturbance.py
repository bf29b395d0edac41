# dob_common/signals/disturbance.py - external torque profiles per joint (Sec. IV.C tests)
"""Disturbance torque profiles per joint: none, step, sinusoid and sums of these.

Yun & Su [1]_ Sec. IV.C use a 1 N m sinusoid at 0.5 rad/s (Fig. 10) and a 1 N m step at
t = 20 s (Fig. 11) on both joints. A profile is built from plain data (YAML or ROS
parameters): one entry per joint, each entry ``None``/``'none'``/``[]``, one term mapping or
a list of term mappings::

    [{'type': 'step', 't0': 20.0, 'amplitude': 1.0},
     [{'type': 'sinusoid', 'amplitude': 1.0, 'frequency': 0.5, 'phase': 0.0},
      {'type': 'step', 't0': 20.0, 'amplitude': -0.5}]]

Flat parameter arrays (ROS parameters cannot nest) map to the same with
:func:`spec_from_columns`. Which side (link or motor) a profile acts on is up to the caller.

References
----------
.. [1] Z. Yun and J. Su, IEEE Trans. Control Syst. Technol., 2014.

"""

from dataclasses import dataclass
import math

import numpy as np

from dob_common.signals.fields import check_fields, fields

__all__ = [
    'TERM_TYPES',
    'Step',
    'Sinusoid',
    'DisturbanceProfile',
    'validate_profile',
    'build_profile',
    'zero_profile',
    'spec_from_columns',
]

# type -> (required keys, optional keys with defaults)
TERM_TYPES = {
    'none': ((), {}),
    'step': (('t0', 'amplitude'), {}),
    'sinusoid': (('amplitude', 'frequency'), {'phase': 0.0}),
}


@dataclass(frozen=True)
class Step:
    """Step torque ``amplitude`` [N m] from time ``t0`` [s] on (value at ``t0`` included)."""

    t0: float
    amplitude: float

    def __call__(self, t):
        """Torque at time ``t`` [s]."""
        return self.amplitude if t >= self.t0 else 0.0


@dataclass(frozen=True)
class Sinusoid:
    """``amplitude sin(frequency t + phase)``: [N m], [rad/s], [rad]."""

    amplitude: float
    frequency: float
    phase: float = 0.0

    def __call__(self, t):
        """Torque at time ``t`` [s]."""
        return self.amplitude * math.sin(self.frequency * t + self.phase)


@dataclass(frozen=True)
class DisturbanceProfile:
    """Sum of terms per joint.

    Parameters
    ----------
    terms : tuple of tuple
        ``terms[i]`` are the :class:`Step` / :class:`Sinusoid` terms of joint ``i``.

    """

    terms: tuple

    @property
    def n_joints(self):
        """Return the number of joints [-]."""
        return len(self.terms)

    def evaluate(self, t, out=None):
        """Torques at time ``t`` [s], shape ``(n_joints,)`` [N m]; fills ``out`` if given."""
        if out is None:
            out = np.zeros(len(self.terms))
        for i, joint_terms in enumerate(self.terms):
            value = 0.0
            for term in joint_terms:
                value += term(t)
            out[i] = value
        return out

    __call__ = evaluate


def zero_profile(n_joints):
    """Profile with no disturbance on ``n_joints`` joints."""
    return DisturbanceProfile(terms=((),) * int(n_joints))


def _joint_terms(entry):
    if entry is None or entry == 'none':
        return []
    if isinstance(entry, dict):
        return [entry]
    if isinstance(entry, (list, tuple)):
        return list(entry)
    return None


def _validate_term(where, term):
    if not isinstance(term, dict):
        return [f'{where} must be a mapping with a "type", got {term!r}']
    kind = term.get('type')
    if kind not in TERM_TYPES:
        return [f'{where}.type must be one of {sorted(TERM_TYPES)}, got {kind!r}']
    required, _ = TERM_TYPES[kind]
    values = {k: v for k, v in term.items() if k != 'type'}
    return check_fields(f'{where}.', _ROWS[kind], values, required)


#: The fields of each term type (:func:`dob_common.signals.fields.fields`).
_ROWS = {'none': {}, 'step': fields(t0=0.0, amplitude=0.0),
         'sinusoid': fields(amplitude=0.0, frequency=(0.0, 0.0), phase=0.0)}


def validate_profile(spec, n_joints=None):
    """Check a profile spec; return human-readable reasons (empty list = ok).

    Parameters
    ----------
    spec : list
        One entry per joint (module docstring).
    n_joints : int, optional
        Expected joint count; when given the length must match.

    Returns
    -------
    list of str

    """
    if spec is None:
        return []
    if not isinstance(spec, (list, tuple)):
        return [f'disturbance spec must be a list with one entry per joint, got {spec!r}']
    reasons = []
    if n_joints is not None and len(spec) != n_joints:
        reasons.append(f'disturbance spec has {len(spec)} joint entries, expected {n_joints}')
    for i, entry in enumerate(spec):
        terms = _joint_terms(entry)
        if terms is None:
            reasons.append(f'joint {i}: entry must be none, a term mapping or a list of '
                           f'them, got {entry!r}')
            continue
        for k, term in enumerate(terms):
            reasons.extend(_validate_term(f'joint {i} term {k}', term))
    return reasons


def build_profile(spec, n_joints=None):
    """Build a :class:`DisturbanceProfile` from a spec.

    Parameters
    ----------
    spec : list or None
        One entry per joint; ``None`` means no disturbance (``n_joints`` then required).
    n_joints : int, optional
        Expected joint count.

    Returns
    -------
    DisturbanceProfile

    Raises
    ------
    ValueError
        With every reason of :func:`validate_profile`.

    Examples
    --------
    >>> p = build_profile([{'type': 'step', 't0': 1.0, 'amplitude': 2.0}, 'none'])
    >>> p.evaluate(1.5).tolist()
    [2.0, 0.0]

    """
    reasons = validate_profile(spec, n_joints)
    if spec is None and n_joints is None:
        reasons.append('n_joints is needed when the spec is None')
    if reasons:
        raise ValueError('invalid disturbance spec: ' + '; '.join(reasons))
    if spec is None:
        return zero_profile(n_joints)
    joints = []
    for entry in spec:
        terms = []
        for term in _joint_terms(entry):
            kind = term['type']
            if kind == 'step':
                terms.append(Step(t0=float(term['t0']), amplitude=float(term['amplitude'])))
            elif kind == 'sinusoid':
                terms.append(Sinusoid(amplitude=float(term['amplitude']),
                                      frequency=float(term['frequency']),
                                      phase=float(term.get('phase', 0.0))))
        joints.append(tuple(terms))
    return DisturbanceProfile(terms=tuple(joints))


def spec_from_columns(n_joints, joint, kind, amplitude, t0=None, frequency=None, phase=None):
    """Turn flat per-term arrays (ROS parameters) into a per-joint spec.

    Parameters
    ----------
    n_joints : int
        Joint count.
    joint : list of int
        0-based joint index of each term.
    kind : list of str
        ``'none'``, ``'step'`` or ``'sinusoid'`` per term.
    amplitude : list of float
        [N m] per term.
    t0, frequency, phase : list of float, optional
        [s], [rad/s], [rad] per term (entries unused by a term's type are ignored).

    Returns
    -------
    spec : list or None
        Spec for :func:`build_profile`; ``None`` when the columns are inconsistent.
    reasons : list of str
        Why the columns are inconsistent (empty list = ok).

    """
    n_terms = len(kind)
    columns = {'joint': joint, 'amplitude': amplitude, 't0': t0, 'frequency': frequency,
               'phase': phase}
    reasons = []
    for name, col in columns.items():
        if col is not None and len(col) != n_terms:
            reasons.append(f'{name} has {len(col)} entries, kind has {n_terms}')
    if reasons:
        return None, reasons
    spec = [[] for _ in range(int(n_joints))]
    for k in range(n_terms):
        j = joint[k]
        if isinstance(j, bool) or not isinstance(j, int) or not 0 <= j < n_joints:
            reasons.append(f'term {k}: joint must be an index in [0, {n_joints}), got {j!r}')
            continue
        if kind[k] == 'none':
            continue
        term = {'type': kind[k], 'amplitude': amplitude[k]}
        if kind[k] == 'step':
            term['t0'] = t0[k] if t0 is not None else 0.0
        elif kind[k] == 'sinusoid':
            term['frequency'] = frequency[k] if frequency is not None else float('nan')
            term['phase'] = phase[k] if phase is not None else 0.0
        spec[j].append(term)
    if reasons:
        return None, reasons
    return spec, validate_profile(spec, n_joints)
