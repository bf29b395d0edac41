"""Reference trajectories per joint: hold, step and sinusoid (Yun & Su 2014, Sec. IV-C, Fig. 9).

All joints are evaluated at once from per-joint arrays; the paper's Fig. 9 test is a
sinusoid of 1 rad at 0.4 rad/s on every joint.

"""

# reference.py - vectorised reference generator r(t), r_dot(t) for n joints.

import dataclasses

import numpy as np

from dob_common.signals.fields import check_fields, fields

__all__ = ['REFERENCE_TYPES', 'JointReference', 'Reference', 'validate_reference']

#: Accepted ``kind`` values.
REFERENCE_TYPES = ('hold', 'step', 'sine')


def validate_reference(kind, amplitude=0.0, frequency=0.0, offset=0.0, phase=0.0,
                       step_time=0.0, step_value=0.0):
    """Return the reasons why a joint reference is unusable (empty list: usable).

    Parameters
    ----------
    kind : {'hold', 'step', 'sine'}
        ``hold``: ``r = offset``; ``step``: ``r = offset`` before ``step_time`` and
        ``step_value`` from then on; ``sine``: ``r = offset + amplitude sin(frequency t +
        phase)``.
    amplitude : float
        Sine amplitude [rad].
    frequency : float >= 0
        Sine angular frequency [rad/s].
    offset : float
        Hold value, step start value, sine offset [rad].
    phase : float
        Sine phase [rad].
    step_time : float >= 0
        Step instant [s], measured from the controller's time origin.
    step_value : float
        Value after the step [rad].

    Returns
    -------
    list of str

    """
    values = {'type': kind, 'amplitude': amplitude, 'frequency': frequency, 'offset': offset,
              'phase': phase, 'step_time': step_time, 'step_value': step_value}
    return check_fields('reference ', _ROWS, values)


_ROWS = fields(type=('hold', REFERENCE_TYPES), amplitude=0.0, frequency=(0.0, 0.0),
               offset=0.0, phase=0.0, step_time=(0.0, 0.0), step_value=0.0)


@dataclasses.dataclass(frozen=True)
class JointReference:
    """One joint's reference; see :func:`validate_reference` for the fields.

    Raises
    ------
    ValueError
        When :func:`validate_reference` reports problems (all reasons in the message).

    Examples
    --------
    >>> JointReference('sine', amplitude=1.0, frequency=0.4).kind
    'sine'

    """

    kind: str = 'hold'
    amplitude: float = 0.0
    frequency: float = 0.0
    offset: float = 0.0
    phase: float = 0.0
    step_time: float = 0.0
    step_value: float = 0.0

    def __post_init__(self):
        """Validate the fields."""
        reasons = validate_reference(**dataclasses.asdict(self))
        if reasons:
            raise ValueError('invalid reference: ' + '; '.join(reasons))


class Reference:
    r"""Reference generator for ``n`` joints, evaluated for all joints at once.

    .. math:: r_i(t) = o_i + A_i \sin(\omega_i t + \varphi_i) + (s_i - o_i)\,[t \ge t_i],
              \quad \dot r_i(t) = A_i \omega_i \cos(\omega_i t + \varphi_i),

    where the sine terms are present only for ``sine`` joints and the step term only for
    ``step`` joints (its impulse derivative is left out of ``r_dot``).

    Parameters
    ----------
    joint_refs : sequence of JointReference
        One per joint, in joint order.

    """

    def __init__(self, joint_refs):
        refs = tuple(joint_refs)
        if not refs:
            raise ValueError('at least one joint reference is needed')
        self.joint_refs = refs
        sine = np.array([r.kind == 'sine' for r in refs])
        step = np.array([r.kind == 'step' for r in refs])
        self._offset = np.array([r.offset for r in refs], dtype=float)
        self._amp = np.where(sine, [r.amplitude for r in refs], 0.0)
        self._w = np.where(sine, [r.frequency for r in refs], 0.0)
        self._phase = np.where(sine, [r.phase for r in refs], 0.0)
        self._jump = np.where(step, [r.step_value - r.offset for r in refs], 0.0)
        self._t0 = np.array([r.step_time for r in refs], dtype=float)
        self._aw = self._amp * self._w

    @property
    def n_joints(self):
        """Return the number of joints."""
        return len(self.joint_refs)

    @classmethod
    def sine(cls, n_joints, amplitude=1.0, frequency=0.4):
        """Return the Fig. 9 reference (1 rad at 0.4 rad/s by default) on ``n_joints`` joints."""
        return cls([JointReference('sine', amplitude=amplitude, frequency=frequency)]
                   * n_joints)

    def evaluate(self, t):
        """Return ``(r, r_dot)`` at time ``t`` [s], arrays of length ``n_joints`` [rad, rad/s]."""
        arg = self._w * t + self._phase
        r = self._offset + self._amp * np.sin(arg) + self._jump * (t >= self._t0)
        return r, self._aw * np.cos(arg)
