"""Parameter schema of the DOB controller as data.

One table (``SCHEMA``, ``PROFILE_SCHEMA``) feeds the node's declarations, the validator,
the YAML writer of the design tool and the README. Rows with ``{joint}`` expand over the
``joints`` parameter, rows with ``{profile}`` over ``profiles`` (like generate_parameter_
library's ``__map_`` keys). The validators are pure: they take the full merged parameter
dict ``{name: value}`` and return a list of reasons (empty: accepted); they are in
:mod:`dob_controller.validation`, the builders of the control law in :mod:`dob_controller.law`.
Yun & Su 2014,
Sec. IV and Tables B-I, C-I give the values in ``config/paper_dob.yaml``.

"""

# params.py - the controller's parameter table and its limits (no rclpy).

import functools
import re

from dob_common import params as common
from dob_common.signals.excitation import EXCITATION_TYPES, PHASE_TYPES
from dob_common.signals.reference import REFERENCE_TYPES

__all__ = [
    'BOOL', 'DOUBLE', 'INTEGER', 'STRING', 'STRING_ARRAY', 'DOUBLE_ARRAY', 'Spec', 'SCHEMA',
    'PROFILE_SCHEMA', 'expand_schema', 'defaults', 'schema_markdown', 'MAX_FILTER_ORDER',
    'COEFF_LIMIT', 'POLE_FRACTION', 'STATE_POSITION_LIMIT', 'STATE_VELOCITY_LIMIT',
    'JOINT_NAME', 'joint_value',
]

BOOL, DOUBLE, STRING = common.BOOL, common.DOUBLE, common.STRING
INTEGER = common.INTEGER
STRING_ARRAY, DOUBLE_ARRAY = common.STRING_ARRAY, common.DOUBLE_ARRAY
#: One parameter row (:class:`dob_common.params.Spec`: name, type, default, description,
#: read_only, lo, hi); ``default=None``: the value must come from a params file. Ranges are
#: inclusive and only on scalars (the descriptor's ``floating_point_range``/``integer_range``).
Spec = common.Spec

JOINT_NAME = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')


SCHEMA = (
    Spec('joints', STRING_ARRAY, None, 'joint names; order of every array', read_only=True),
    Spec('rate_hz', DOUBLE, 1000.0, 'control rate [Hz]; the observer is discretised at '
         '1/rate_hz with Tustin', read_only=True, lo=1.0, hi=20000.0),
    Spec('dob_enabled', BOOL, True, 'add the disturbance estimate to the PD command; '
         'switching on is bumpless'),
    Spec('active_profile', STRING, '', "profile whose filters are live ('' = custom "
         'filters in <joint>.q_num/q_den)'),
    Spec('profiles', STRING_ARRAY, None, 'names of the stored filter profiles',
         read_only=True),
    Spec('{joint}.kp', DOUBLE, 0.0, 'P gain on the link angle [N m/rad] (Table B-I)',
         lo=0.0, hi=1.0e6),
    Spec('{joint}.kd', DOUBLE, 0.0, 'D gain on the motor velocity [N m s/rad] (Table B-I)',
         lo=0.0, hi=1.0e6),
    Spec('{joint}.nominal_inertia', DOUBLE, 1.0, 'nominal inertia J_n of the DOB [kg m^2] '
         '(Table C-I)', lo=1.0e-6, hi=1.0e6),
    Spec('{joint}.nominal_damping', DOUBLE, 0.0, 'nominal damping B_n = B + B_M of the DOB '
         '[N m s/rad]', lo=0.0, hi=1.0e6),
    Spec('{joint}.q_num', DOUBLE_ARRAY, None, 'live Q(s) numerator b_m..b_0, eq. (16)'),
    Spec('{joint}.q_den', DOUBLE_ARRAY, None, 'live Q(s) denominator a_n..a_0, eq. (16)'),
    Spec('{joint}.torque_limit', DOUBLE, 1000.0, 'saturation of the total torque [N m]',
         read_only=True, lo=1.0e-6, hi=1.0e7),
    Spec('{joint}.disturbance_limit', DOUBLE, 500.0, 'saturation of the disturbance '
         'estimate [N m]', read_only=True, lo=0.0, hi=1.0e7),
    Spec('{joint}.reference.type', STRING, 'hold', 'reference kind: ' + '|'.join(
        REFERENCE_TYPES)),
    Spec('{joint}.reference.amplitude', DOUBLE, 0.0, 'sine amplitude [rad]',
         lo=-1.0e3, hi=1.0e3),
    Spec('{joint}.reference.frequency', DOUBLE, 0.0, 'sine angular frequency [rad/s]',
         lo=0.0, hi=1.0e4),
    Spec('{joint}.reference.offset', DOUBLE, 0.0, 'hold value, step start value, sine '
         'offset [rad]', lo=-1.0e3, hi=1.0e3),
    Spec('{joint}.reference.phase', DOUBLE, 0.0, 'sine phase [rad]', lo=-1.0e3, hi=1.0e3),
    Spec('{joint}.reference.step_time', DOUBLE, 0.0, 'step instant from controller start '
         '[s]', lo=0.0, hi=1.0e9),
    Spec('{joint}.reference.step_value', DOUBLE, 0.0, 'value after the step [rad]',
         lo=-1.0e3, hi=1.0e3),
    Spec('state_timeout', DOUBLE, 0.1, 'seconds (wall clock) without an accepted state '
         'before the controller stops commanding; also the largest stamp step of one '
         'stream [s]', lo=1.0e-3, hi=60.0),
    Spec('reference_timeout', DOUBLE, 0.5, 'the ~/reference topic overrides the parameter '
         'reference for this long after each message [s]', lo=1.0e-3, hi=3600.0),
    Spec('realtime_priority', INTEGER, 0, 'SCHED_FIFO priority 1..99 of the control thread '
         'and of the middleware threads that deliver its messages; 0: the default '
         'scheduler. Needs an rtprio limit (ulimit -r) or CAP_SYS_NICE: refused by the '
         'system, the node says so and runs on the default scheduler',
         read_only=True, lo=0, hi=99),
    Spec('switch_at', DOUBLE, 0.0, 'changes accepted while the state stamps are earlier '
         'than this [s, stamp time of joint_states: simulated time in lockstep] become live '
         'together at the first state stamped at or after it; 0 or a past time: at the next '
         'cycle', lo=0.0, hi=1.0e10),
    Spec('start_from_measured_torque', BOOL, True, 'on the first state (and on resumption) '
         'start each observer at the measured joint torque (JointState effort), as if that '
         'torque had been holding the arm still; false or no effort: start at zero',
         read_only=True),
    # identification excitation added to the motor torque (dob_common.signals.excitation)
    Spec('{joint}.excitation.type', STRING, 'none', 'identification excitation: '
         + '|'.join(EXCITATION_TYPES)),
    Spec('{joint}.excitation.amplitude', DOUBLE, 0.0, 'excitation peak torque [N m]',
         lo=0.0, hi=1.0e4),
    Spec('{joint}.excitation.band_lo', DOUBLE, 1.0, 'lowest excited frequency [rad/s]',
         lo=1.0e-3, hi=1.0e5),
    Spec('{joint}.excitation.band_hi', DOUBLE, 100.0, 'highest excited frequency [rad/s]',
         lo=1.0e-3, hi=1.0e5),
    Spec('{joint}.excitation.duration', DOUBLE, 10.0, 'excitation active time from its '
         'start (chirp sweep time) [s]', lo=1.0e-3, hi=1.0e6),
    Spec('{joint}.excitation.start_time', DOUBLE, 0.0, 'excitation start from controller '
         'start [s]', lo=0.0, hi=1.0e9),
    Spec('{joint}.excitation.period', DOUBLE, 10.0, 'multisine period [s] (resolution '
         '2 pi/period)', lo=1.0e-2, hi=1.0e4),
    Spec('{joint}.excitation.phases', STRING, 'schroeder', 'multisine phases: '
         + '|'.join(PHASE_TYPES)),
    Spec('{joint}.excitation.seed', DOUBLE, 0.0, 'seed of random multisine phases '
         '(integer)', lo=0.0, hi=2.0 ** 31),
    Spec('{joint}.excitation.harmonics', STRING, 'all', 'multisine lines on all or only the '
         'odd harmonics of 2 pi/period (odd: no bias from 2nd-order distortion)'),
)

#: Largest order of a Q-filter polynomial accepted (numerator or denominator degree).
MAX_FILTER_ORDER = 20
#: Largest magnitude of a filter coefficient accepted (keeps the arithmetic finite).
COEFF_LIMIT = 1.0e100
#: Every pole p of Q must satisfy ``|p| <= POLE_FRACTION * pi * rate_hz`` (a quarter of the
#: Nyquist angular frequency): faster poles cannot be represented at the control rate - Tustin
#: maps them towards z = -1, where the discrete observer rings at the Nyquist frequency.
POLE_FRACTION = 0.25
#: Plausibility bounds of a measured state: link/motor angle [rad] and velocity [rad/s].
STATE_POSITION_LIMIT = 1.0e6
STATE_VELOCITY_LIMIT = 1.0e4

PROFILE_SCHEMA = (
    Spec('profile.{profile}.description', STRING, '', 'what the profile is'),
    Spec('profile.{profile}.{joint}.q_num', DOUBLE_ARRAY, None,
         'profile Q(s) numerator b_m..b_0'),
    Spec('profile.{profile}.{joint}.q_den', DOUBLE_ARRAY, None,
         'profile Q(s) denominator a_n..a_0'),
)


def expand_schema(joints, profiles=()):
    """Return the rows with ``{joint}`` and ``{profile}`` expanded, in declaration order.

    Cached per ``(joints, profiles)`` (the rows are immutable).

    Parameters
    ----------
    joints : sequence of str
        Joint names (the ``joints`` parameter).
    profiles : sequence of str
        Profile names (the ``profiles`` parameter).

    Returns
    -------
    tuple of Spec

    """
    return _expand(tuple(joints), tuple(profiles))


@functools.lru_cache(maxsize=64)
def _expand(joints, profiles):
    return tuple(common.expand(SCHEMA + PROFILE_SCHEMA, {'profile': profiles, 'joint': joints}))


def defaults(specs):
    """Return ``{name: default}`` for the rows that have a default."""
    return common.defaults(specs)


def schema_markdown(specs=SCHEMA + PROFILE_SCHEMA):
    """Return the rows as the README's Markdown table (:func:`dob_common.params.markdown`)."""
    return common.markdown(specs)


_JOINT_DEFAULTS = {s.name[len('{joint}.'):]: s.default for s in SCHEMA
                   if s.name.startswith('{joint}.')}


def joint_value(params, name):
    """Return ``params[name]``, else the default of its ``{joint}.`` row (or ``None``)."""
    if params.get(name) is not None:
        return params[name]
    return _JOINT_DEFAULTS.get(name.split('.', 1)[-1])
