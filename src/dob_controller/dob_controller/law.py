"""The control law of a validated parameter dict: filters, reference and ``ControlLaw``."""

# law.py - ControlLaw builders from the controller's parameters (no rclpy).

from dob_common.control_law import ControlLaw
from dob_common.dob import DobBank
from dob_common.qfilter import QFilter
from dob_common.signals.excitation import excitation_from_params
from dob_common.signals.reference import JointReference, Reference
import numpy as np

from dob_controller import params as P
from dob_controller.params import SCHEMA
from dob_controller.validation import validate_params

__all__ = ['reference_position_range', 'REFERENCE_VELOCITY_LIMIT', 'filters_from_params',
           'joint_array', 'reference_from_params', 'control_law_from_params', 'apply_params',
           'FixedReference']


def reference_position_range():
    """Return ``(lo, hi)`` [rad] of a reference angle: the range of ``reference.offset``."""
    spec = next(s for s in SCHEMA if s.name == '{joint}.reference.offset')
    return spec.lo, spec.hi


#: Largest reference rate [rad/s] on ``~/reference``: what the parameter reference can reach
#: (largest sine amplitude times largest frequency).
REFERENCE_VELOCITY_LIMIT = (
    next(s.hi for s in SCHEMA if s.name == '{joint}.reference.amplitude')
    * next(s.hi for s in SCHEMA if s.name == '{joint}.reference.frequency'))


def filters_from_params(params):
    """Return the live filters, one :class:`QFilter` per joint in ``joints`` order."""
    return [QFilter(params[f'{j}.q_num'], params[f'{j}.q_den'], name=j)
            for j in params['joints']]


def joint_array(params, key):
    """Return ``[params['<joint>.key'] (or default) for each joint]`` as a float array."""
    return np.array([float(P.joint_value(params, f'{j}.{key}')) for j in params['joints']])


def reference_from_params(params):
    """Return the :class:`Reference` described by ``<joint>.reference.*``."""
    refs = []
    for j in params['joints']:
        p = f'{j}.reference.'
        refs.append(JointReference(
            kind=P.joint_value(params, p + 'type'),
            **{k: float(P.joint_value(params, p + k)) for k in
               ('amplitude', 'frequency', 'offset', 'phase', 'step_time', 'step_value')}))
    return Reference(refs)


def control_law_from_params(params):
    """Return a :class:`ControlLaw` built from a validated parameter dict.

    Raises
    ------
    ValueError
        When :func:`validate_params` reports problems (all reasons in the message).

    """
    reasons = validate_params(params)
    if reasons:
        raise ValueError('; '.join(reasons))
    dt = 1.0 / float(params.get('rate_hz', 1000.0))
    bank = DobBank(filters_from_params(params), joint_array(params, 'nominal_inertia'),
                   joint_array(params, 'nominal_damping'), dt,
                   joint_array(params, 'disturbance_limit'))
    return ControlLaw(joint_array(params, 'kp'), joint_array(params, 'kd'), bank,
                      reference_from_params(params), joint_array(params, 'torque_limit'),
                      dob_enabled=bool(params.get('dob_enabled', True)),
                      excitation=excitation_from_params(params))


def apply_params(law, params):
    """Push the live values of a validated dict into ``law`` (for a post-set callback).

    Gains, reference and ``dob_enabled`` take effect at the next tick; a changed filter or
    nominal model is handed to :meth:`ControlLaw.request_swap` (bumpless). Read-only
    values (joints, rate, limits) are not touched.

    """
    law.set_gains(joint_array(params, 'kp'), joint_array(params, 'kd'))
    law.set_reference(reference_from_params(params))
    law.set_excitation(excitation_from_params(params))
    filters = filters_from_params(params)
    j_n = joint_array(params, 'nominal_inertia')
    b_n = joint_array(params, 'nominal_damping')
    bank = law.dob
    if (tuple(filters) != bank.filters or np.any(j_n != bank.j_n)
            or np.any(b_n != bank.b_n)):
        law.request_swap(filters, j_n, b_n)
    enabled = bool(params.get('dob_enabled', True))
    if enabled != law.dob_enabled:
        law.set_dob_enabled(enabled)


class FixedReference:
    """Reference generator returning one value (the controller's ``~/reference`` override)."""

    def __init__(self, r, r_dot):
        self.r, self.r_dot = r, r_dot
        self.n_joints = len(r)

    def evaluate(self, t):
        """Return ``(r, r_dot)`` whatever ``t``."""
        return self.r, self.r_dot
