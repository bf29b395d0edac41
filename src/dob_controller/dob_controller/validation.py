"""Validation of the controller's parameters: pure functions of a merged parameter dict.

Each ``validate_*`` takes the full merged dict ``{name: value}`` (the node's live values with a
request over them) and returns the reasons it is unusable (empty: accepted). The rows and limits
are those of :mod:`dob_controller.params`; the transaction of a request is
:mod:`dob_controller.changes`.
"""

# validation.py - validate_* functions and the completion of a request (no rclpy).

import math

from dob_common import params as common
from dob_common.qfilter import discretise, validate_qfilter
from dob_common.signals.excitation import validate_excitation_params
from dob_common.signals.reference import validate_reference
import numpy as np

from dob_controller import params as P
from dob_controller.params import (COEFF_LIMIT, DOUBLE_ARRAY, expand_schema, JOINT_NAME,
                                   MAX_FILTER_ORDER, POLE_FRACTION)

__all__ = ['validate_joints', 'validate_types', 'validate_joint', 'validate_profile',
           'validate_params', 'filter_stems', 'complete_request', 'pair_reasons',
           'same_coefficients']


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
    if not all(common.is_number(v) for v in value):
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
        if isinstance(values, (str, bytes)) or not all(common.is_number(v) for v in values):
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


def validate_joint(params, joint, dt=None, stage=(), staged=None):
    """Return reasons for one joint: live filter, limits, reference (all in ``params``).

    ``stage`` holds the filter stems (``'<joint>'``, ``'profile.<p>.<joint>'``) that may be
    staged incomplete, ``staged`` collects their notes (see :func:`_filter_reasons`).
    """
    p = f'{joint}.'
    reasons = _filter_reasons(f'{p}q_num/{p}q_den', params.get(p + 'q_num'),
                              params.get(p + 'q_den'), dt, joint in stage, staged)
    t_lim = P.joint_value(params, p + 'torque_limit')
    d_lim = P.joint_value(params, p + 'disturbance_limit')
    if common.is_number(t_lim) and common.is_number(d_lim) and d_lim > t_lim:
        reasons.append(f'{p}disturbance_limit = {d_lim!r} exceeds {p}torque_limit = {t_lim!r}')
    ref = {k: P.joint_value(params, f'{p}reference.{k}')
           for k in ('amplitude', 'frequency', 'offset', 'phase', 'step_time', 'step_value')}
    kind = P.joint_value(params, p + 'reference.type')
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
    dt = 1.0 / rate if common.is_number(rate) and math.isfinite(rate) and rate > 0 else None
    stage = () if request is None else _stageable(request, joints, profiles)
    for j in joints:
        reasons += validate_joint(params, j, dt, stage, staged)
    for prof in profiles:
        reasons += validate_profile(params, prof, joints, dt, stage, staged)
    timeout = params.get('state_timeout')
    if dt is not None and common.is_number(timeout) and timeout < 2.0 * dt:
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
