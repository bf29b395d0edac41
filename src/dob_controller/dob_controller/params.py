"""Parameter schema of the DOB controller as data, its validators and builders.

One table (``SCHEMA``, ``PROFILE_SCHEMA``) feeds the node's declarations, the validator,
the YAML writer of the design tool and the README. Rows with ``{joint}`` expand over the
``joints`` parameter, rows with ``{profile}`` over ``profiles`` (like generate_parameter_
library's ``__map_`` keys). The validators are pure: they take the full merged parameter
dict ``{name: value}`` and return a list of reasons (empty: accepted). Yun & Su 2014,
Sec. IV and Tables B-I, C-I give the values in ``config/paper_dob.yaml``.

"""

# params.py - parameter table, validate_* functions and ControlLaw builders (no rclpy).

import functools
import math
import re

from dob_common import params as common
from dob_common.dob import ControlLaw, DobBank
from dob_common.qfilter import discretise, QFilter, validate_qfilter
from dob_common.signals.excitation import excitation_from_params, EXCITATION_TYPES, PHASE_TYPES
from dob_common.signals.excitation import validate_excitation_params
from dob_common.signals.reference import JointReference, Reference, REFERENCE_TYPES
from dob_common.signals.reference import validate_reference
import numpy as np

__all__ = [
    'BOOL', 'DOUBLE', 'INTEGER', 'STRING', 'STRING_ARRAY', 'DOUBLE_ARRAY', 'Spec', 'SCHEMA',
    'PROFILE_SCHEMA', 'expand_schema', 'defaults', 'schema_markdown', 'validate_joints',
    'validate_types', 'validate_joint', 'validate_profile', 'validate_params', 'filter_stems',
    'MAX_FILTER_ORDER', 'COEFF_LIMIT', 'POLE_FRACTION', 'STATE_POSITION_LIMIT',
    'STATE_VELOCITY_LIMIT', 'REFERENCE_VELOCITY_LIMIT', 'reference_position_range',
    'complete_request', 'filters_from_params', 'reference_from_params',
    'control_law_from_params', 'apply_params', 'JOINT_NAME', 'pair_reasons',
    'same_coefficients', 'joint_array',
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


_is_number = common.is_number


def _check_type(spec, value):
    """Return a reason if ``value`` does not fit ``spec`` (type, finiteness, range).

    Scalars and string arrays follow the common rules (:func:`dob_common.params.check_value`);
    a coefficient array (``DOUBLE_ARRAY``) is checked by :func:`_check_coefficients`.
    """
    if spec.type != DOUBLE_ARRAY:
        return common.check_value(spec, value)
    return _check_coefficients(spec, value)


def _check_coefficients(spec, value):
    """Return a reason unless ``value`` is a usable list of Q-filter coefficients.

    Usable: a non-empty list of at most ``MAX_FILTER_ORDER + 1`` finite numbers within
    ``+-COEFF_LIMIT``; a reason names the whole array, not an element.
    """
    name = spec.name
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        return f'{name} must be a list'
    if len(value) == 0:
        return f'{name} must not be empty'
    if not all(_is_number(v) for v in value):
        return f'{name} must be a list of numbers'
    if not all(math.isfinite(v) for v in value):
        return f'{name} must be finite (no NaN or Inf)'
    if len(value) > MAX_FILTER_ORDER + 1:
        return f'{name} has {len(value)} coefficients, at most {MAX_FILTER_ORDER + 1}'
    if not all(abs(v) <= COEFF_LIMIT for v in value):
        return f'{name} has a coefficient beyond +-{COEFF_LIMIT:g}'
    return None


def validate_joints(joints):
    """Return reasons why ``joints`` cannot name the joints (non-empty, unique, identifiers)."""
    if joints is None or isinstance(joints, str) or not hasattr(joints, '__len__'):
        return ['joints must be a list of joint names']
    reasons = []
    if len(joints) == 0:
        reasons.append('joints must not be empty')
    if len(set(joints)) != len(joints):
        reasons.append('joints must be unique')
    bad = [j for j in joints if not (isinstance(j, str) and JOINT_NAME.match(j))]
    if bad:
        reasons.append(f'joint names must be identifiers (letters, digits, _): {bad!r}')
    return reasons


def validate_types(params, specs):
    """Return reasons for missing parameters and values that do not fit their rows."""
    return common.check_rows(specs, params, {DOUBLE_ARRAY: _check_coefficients})


def _coeff_key(values):
    """Return ``values`` as a hashable tuple of floats, or ``None`` if it is not one."""
    try:
        if isinstance(values, (str, bytes)) or not all(_is_number(v) for v in values):
            return None
        return tuple(float(v) for v in values)
    except TypeError:
        return None


def _den_reasons(den, dt):
    """Return the reasons why ``den`` alone cannot be a Q-filter denominator at ``dt``."""
    key = (_coeff_key(den), dt)
    hit = _DEN_CACHE.get(key)
    if hit is None:
        if len(_DEN_CACHE) > 4096:
            _DEN_CACHE.clear()
        hit = _DEN_CACHE[key] = tuple(_den_reasons_uncached(den, dt))
    return list(hit)


_DEN_CACHE = {}


def _den_reasons_uncached(den, dt):
    a = np.asarray(den, dtype=float)
    if not np.any(a):
        return ['denominator is identically zero']
    a = a[np.flatnonzero(a)[0]:]
    if a.size < 2:
        return ['denominator has degree 0; Q must be a dynamic low-pass filter']
    with np.errstate(all='ignore'):
        poles = np.roots(a)
    if not np.all(np.isfinite(poles)):
        return ['denominator coefficients span too many orders of magnitude (poles overflow)']
    reasons = []
    worst = float(np.max(poles.real))
    if worst >= 0.0:
        reasons.append(f'unstable denominator: pole with real part {worst:.6g} >= 0')
    if dt is not None:
        fastest = float(np.max(np.abs(poles)))
        limit = POLE_FRACTION * math.pi / dt
        if fastest > limit:
            reasons.append(f'pole of magnitude {fastest:.6g} rad/s is faster than the control '
                           f'rate can represent (|p| <= {POLE_FRACTION:g} * pi * rate_hz = '
                           f'{limit:.6g} rad/s)')
    return reasons


_PAIR_CACHE = {}


def pair_reasons(num, den, dt):
    """Return the (cached) reasons why ``num/den`` is not a usable filter at period ``dt``."""
    key = (_coeff_key(num), _coeff_key(den), dt)
    if key[0] is None or key[1] is None:
        return ['coefficients must be lists of numbers']
    hit = _PAIR_CACHE.get(key)
    if hit is not None:
        return list(hit)
    try:
        reasons = _den_reasons(den, dt)
        if not reasons:
            reasons = validate_qfilter(num, den)
        if not reasons and dt is not None:
            A = discretise(num, den, dt, 1.0, 0.0)[0]
            rho = float(np.max(np.abs(np.linalg.eigvals(A))))
            if not rho < 1.0:
                reasons.append(f'discrete filter unstable at dt = {dt:g} s '
                               f'(spectral radius {rho:.9g})')
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
        reasons = [f'coefficients are numerically unusable ({err})']
    if len(_PAIR_CACHE) > 4096:
        _PAIR_CACHE.clear()
    _PAIR_CACHE[key] = tuple(reasons)
    return list(reasons)


def _filter_reasons(prefix, num, den, dt, stage=None, staged=None):
    """Return the reasons for one (num, den) pair, prefixed by the parameter stem.

    With ``stage`` true the pair is only being edited one half at a time: the reasons that
    only the complete pair can answer (relative order, DC gain, discrete stability) go to
    the list ``staged`` instead, while those about a half on its own (types, bounds, an
    unstable or too fast denominator) still refuse.
    """
    if num is None or den is None or _coeff_key(num) is None or _coeff_key(den) is None:
        return []                   # missing / mistyped: reported by validate_types
    if max(len(num), len(den)) > MAX_FILTER_ORDER + 1:
        return []                   # too long: reported by validate_types, never factored
    if stage:
        own = [f'{prefix}: {r}' for r in _den_reasons(den, dt)]
        if own:
            return own
        pair = [f'{prefix}: {r}' for r in pair_reasons(num, den, dt)]
        if staged is not None:
            staged.extend(pair)
        return []
    return [f'{prefix}: {r}' for r in pair_reasons(num, den, dt)]


_JOINT_DEFAULTS = {s.name[len('{joint}.'):]: s.default for s in SCHEMA
                   if s.name.startswith('{joint}.')}


def _get(params, name):
    """Return ``params[name]``, else the default of its ``{joint}.`` row (or ``None``)."""
    if params.get(name) is not None:
        return params[name]
    return _JOINT_DEFAULTS.get(name.split('.', 1)[-1])


def validate_joint(params, joint, dt=None, stage=(), staged=None):
    """Return reasons for one joint: live filter, limits, reference (all in ``params``).

    ``stage`` holds the filter stems (``'<joint>'``, ``'profile.<p>.<joint>'``) that may be
    staged incomplete, ``staged`` collects their notes (see :func:`_filter_reasons`).
    """
    p = f'{joint}.'
    reasons = _filter_reasons(f'{p}q_num/{p}q_den', params.get(p + 'q_num'),
                              params.get(p + 'q_den'), dt, joint in stage, staged)
    t_lim = _get(params, p + 'torque_limit')
    d_lim = _get(params, p + 'disturbance_limit')
    if _is_number(t_lim) and _is_number(d_lim) and d_lim > t_lim:
        reasons.append(f'{p}disturbance_limit = {d_lim!r} exceeds {p}torque_limit = {t_lim!r}')
    ref = {k: _get(params, f'{p}reference.{k}')
           for k in ('amplitude', 'frequency', 'offset', 'phase', 'step_time', 'step_value')}
    kind = _get(params, p + 'reference.type')
    if not isinstance(kind, str):
        return reasons              # mistyped: reported by validate_types
    reasons += [f'{p}{r}' for r in validate_reference(kind, **ref)]
    return reasons


def validate_profile(params, profile, joints, dt=None, stage=(), staged=None):
    """Return reasons for one profile's filters (every joint present and valid)."""
    reasons = []
    for j in joints:
        stem = f'profile.{profile}.{j}'
        reasons += _filter_reasons(f'{stem}.q_num/q_den', params.get(stem + '.q_num'),
                                   params.get(stem + '.q_den'), dt, stem in stage, staged)
    return reasons


def same_coefficients(a, b):
    """Return True when two coefficient lists are equal to 1e-12 relative (False if not lists)."""
    a, b = _coeff_key(a), _coeff_key(b)
    if a is None or b is None or len(a) != len(b):
        return False
    return all(abs(x - y) <= 1e-12 * abs(y) for x, y in zip(a, b))


def filter_stems(joints, profiles):
    """Return the stems of every filter pair: ``'<joint>'`` and ``'profile.<p>.<joint>'``."""
    return list(joints) + [f'profile.{p}.{j}' for p in profiles for j in joints]


def _stageable(request, joints, profiles):
    """Return the filter stems that ``request`` may leave staged (incomplete).

    A pair may be staged unless the request sets both of its halves, or activates the
    profile it belongs to (``active_profile`` in the request: the profile's pairs and the
    live pairs it pulls in must be complete and valid).
    """
    activating = request.get('active_profile') if 'active_profile' in request else None
    out = set()
    for stem in filter_stems(joints, profiles):
        halves = sum(f'{stem}.{part}' in request for part in ('q_num', 'q_den'))
        strict = halves == 2 or (bool(activating) and isinstance(activating, str) and (
            stem in joints or stem.startswith(f'profile.{activating}.')))
        if not strict:
            out.add(stem)
    return out


def validate_params(params, request=None, staged=None):
    """Return every reason why the full merged parameter dict cannot run the controller.

    Checks the joint list, types, finiteness, bounds and ranges of every expanded row, each
    live filter (validity via :func:`validate_qfilter`, poles within ``POLE_FRACTION`` of the
    Nyquist frequency, discrete stability at ``1/rate_hz``), each profile's filters, that
    ``active_profile`` is ``''`` or a listed profile whose filters are the live ones, limits
    and references.

    Parameters
    ----------
    params : dict
        ``{name: value}``, all parameters (current values merged with a request).
    request : dict, optional
        The (completed) runtime request merged into ``params``. Without it (start-up) every
        filter pair must be complete and valid. With it, a pair the request does not set
        whole may stay *staged*: its pair-level problems go to ``staged`` instead of the
        reasons (see :func:`_stageable`); the live filter of such a pair is not replaced.
    staged : list, optional
        Receives the notes of the staged pairs.

    Returns
    -------
    list of str
        Empty when the set is usable; each reason names the parameter.

    """
    joints = params.get('joints')
    reasons = validate_joints(joints)
    if reasons:
        return reasons
    profiles = params.get('profiles') or ()
    if isinstance(profiles, str) or not all(isinstance(p, str) for p in profiles):
        return ['profiles must be a list of strings']
    if len(set(profiles)) != len(profiles):
        reasons.append('profiles must be unique')
    bad = [p for p in profiles if not JOINT_NAME.match(p)]
    if bad:
        reasons.append(f'profile names must be identifiers: {bad!r}')
    specs = expand_schema(joints, profiles)
    reasons += validate_types(params, specs)
    rate = params.get('rate_hz', 1000.0)
    dt = 1.0 / rate if _is_number(rate) and math.isfinite(rate) and rate > 0 else None
    stage = () if request is None else _stageable(request, joints, profiles)
    for j in joints:
        reasons += validate_joint(params, j, dt, stage, staged)
    for prof in profiles:
        reasons += validate_profile(params, prof, joints, dt, stage, staged)
    timeout = params.get('state_timeout')
    if dt is not None and _is_number(timeout) and timeout < 2.0 * dt:
        reasons.append(f'state_timeout = {timeout!r} s is shorter than two control periods '
                       f'({2.0 * dt:g} s)')
    reasons += validate_excitation_params(params, joints)
    active = params.get('active_profile', '')
    if isinstance(active, str) and active:
        if active not in profiles:
            reasons.append(f'active_profile {active!r} is not in profiles {list(profiles)!r}')
        else:
            for j in joints:
                for part in ('q_num', 'q_den'):
                    live = params.get(f'{j}.{part}')
                    stored = params.get(f'profile.{active}.{j}.{part}')
                    if live is not None and stored is not None and \
                            not same_coefficients(live, stored):
                        reasons.append(f'{j}.{part} differs from profile.{active}.{j}.{part} '
                                       f'while active_profile = {active!r} (set active_profile '
                                       "to '' for a custom filter)")
    return list(dict.fromkeys(reasons))


def complete_request(current, request):
    """Return ``request`` plus the changes it implies (for a pre-set callback).

    - ``active_profile = p`` (non-empty) pulls in ``profile.p.<joint>.q_num/q_den`` as the
      live filters of every joint;
    - editing ``profile.<active>.<joint>.q_*`` also updates the live filter;
    - setting a live ``<joint>.q_num/q_den`` without ``active_profile`` sets
      ``active_profile = ''`` (custom filter) when it no longer matches the profile.

    Parameters
    ----------
    current, request : dict
        Current values and the requested changes ``{name: value}``.

    Returns
    -------
    dict
        The completed request (``request`` itself is not modified).

    """
    out = dict(request)
    merged = {**current, **request}
    joints = merged.get('joints') or ()
    active = merged.get('active_profile', '')
    if not isinstance(active, str) or validate_joints(joints):
        return out                  # mistyped: nothing to complete, the validator refuses
    if 'active_profile' in request and active:
        for j in joints:
            for part in ('q_num', 'q_den'):
                key = f'profile.{active}.{j}.{part}'
                if merged.get(key) is not None:
                    out[f'{j}.{part}'] = merged[key]
        return out
    if active:
        for j in joints:
            for part in ('q_num', 'q_den'):
                key = f'profile.{active}.{j}.{part}'
                if key in request and f'{j}.{part}' not in request:
                    out[f'{j}.{part}'] = request[key]
        merged = {**current, **out}
        live_set = any(f'{j}.{p}' in request for j in joints for p in ('q_num', 'q_den'))
        if live_set and 'active_profile' not in request:
            for j in joints:
                for part in ('q_num', 'q_den'):
                    stored = merged.get(f'profile.{active}.{j}.{part}')
                    if stored is None or not same_coefficients(merged.get(f'{j}.{part}'), stored):
                        out['active_profile'] = ''
    return out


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
    return np.array([float(_get(params, f'{j}.{key}')) for j in params['joints']])


def reference_from_params(params):
    """Return the :class:`Reference` described by ``<joint>.reference.*``."""
    refs = []
    for j in params['joints']:
        p = f'{j}.reference.'
        refs.append(JointReference(
            kind=_get(params, p + 'type'),
            **{k: float(_get(params, p + k)) for k in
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
