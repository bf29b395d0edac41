# dob_controller/changes.py - one parameter request of the controller, without ROS
"""A parameter request to the controller: complete it, check it, build what the cycle needs.

:func:`apply` is the controller's one parameter path, a pure function of the current values
and a request (``{name: value}``)::

    outcome = apply(current, request, context)
    if isinstance(outcome, Refused):   # nothing changes; outcome.reasons name the parameters
        ...
    else:                              # outcome.values: every value after the request
        ...                            # outcome.update: what the next cycle takes (one swap)

The node (:mod:`dob_controller.controller_node`) calls it from rclpy's pre-set callback, so
every path through rclpy's parameter services (``ros2 param set``, ``ros2 param load``: one
parameter at a time; ``set_parameters_atomically``: all at once) gets the same rules:

- **sizes and names first**: a name must be printable, non-empty and declared, a string at
  most :data:`MAX_STRING` characters, an array at most :data:`MAX_ARRAY` elements - checked
  before any other work (a 10 000-coefficient "filter" is refused by its length, never
  factored);
- **fixed parameters** (the read-only rows of :data:`dob_controller.params.SCHEMA`) accept
  their current value and refuse any other by name (``profiles`` in another order is the
  same value);
- **completion** (:func:`dob_controller.params.complete_request`): a profile switch pulls in
  its filters; a live filter that no longer matches the active profile makes it custom
  (``active_profile = ''``), and once the live filters equal the profile last asked for again
  (a file loaded one parameter at a time), that profile is active again;
- **validation** (:func:`dob_controller.params.validate_params`) of the merged set, with a
  half-set filter pair *staged*: accepted, not live, the running filter kept;
- **the update**: gains, reference, excitation, the observers' filters - discretised here,
  off the loop (:func:`dob_common.dob.prepare`) - in one immutable :class:`Update` that
  the cycle takes by one reference swap (the idiom of ros2_controllers' realtime buffers).
  ``switch_at`` holds it back to the first state stamped at or after that time.
"""

import functools
import typing

from dob_common.dob import prepare
from dob_common.qfilter import QFilter
from dob_common.signals.excitation import excitation_from_params
import numpy as np

from dob_controller import validation
from dob_controller.law import joint_array, reference_from_params

__all__ = ['Update', 'Accepted', 'Refused', 'Context', 'apply', 'build_update',
           'request_reasons', 'MAX_NAME', 'MAX_STRING', 'MAX_ARRAY']

#: Longest parameter name accepted [characters].
MAX_NAME = 256
#: Longest string value accepted [characters].
MAX_STRING = 4096
#: Most elements of an array value (coefficient arrays: ``MAX_FILTER_ORDER + 1``).
MAX_ARRAY = 256


class Update(typing.NamedTuple):
    """Everything a cycle needs from the parameters; built off the loop, never modified."""

    kp: np.ndarray
    kd: np.ndarray
    reference: object
    filters: tuple
    j_n: np.ndarray
    b_n: np.ndarray
    dob_enabled: bool
    active: str
    staged: list
    excitation: object        # dob_common.signals.excitation generator, or None (off)
    at_ns: int                # live from the first state stamped at or after this [ns]


class Accepted(typing.NamedTuple):
    """An accepted request: the values after it, the completed request, the cycle's update."""

    values: dict
    changes: dict
    update: Update
    asked: object             # the profile last asked for (str) or None
    note: str                 # the reason text of a successful result ('' or what is staged)


class Refused(typing.NamedTuple):
    """A refused request: nothing changes."""

    reasons: list


class Context(typing.NamedTuple):
    """What :func:`apply` needs besides the values: fixed at the node's start-up.

    ``known``: every declared name (the schema's and rclpy's own); ``fixed``: the names whose
    value cannot change; ``dt``: the control period [s]; ``running``: the filters of the
    update in force (a staged pair keeps its joint's running filter); ``asked``: the profile
    last asked for.
    """

    known: frozenset
    fixed: frozenset
    dt: float
    running: tuple
    asked: object = None


def _printable(name):
    return isinstance(name, str) and 0 < len(name) <= MAX_NAME and name.isprintable()


def request_reasons(request, known):
    """Return reasons why a request cannot even be looked at: names, declared-ness, sizes.

    Runs before any other work, in time linear in the request's size.
    """
    reasons = []
    for name, value in request.items():
        if not _printable(name):
            shown = repr(name[:40] + '...' if isinstance(name, str) and len(name) > 40
                         else name)
            reasons.append(f'parameter name {shown} must be 1..{MAX_NAME} printable '
                           'characters')
        elif name not in known:
            reasons.append(f'undeclared parameter {name!r}')
        elif isinstance(value, str) and len(value) > MAX_STRING:
            reasons.append(f'{name}: a string of {len(value)} characters, at most '
                           f'{MAX_STRING}')
        elif isinstance(value, (list, tuple)) and len(value) > MAX_ARRAY:
            reasons.append(f'{name}: an array of {len(value)} elements, at most {MAX_ARRAY}')
        elif isinstance(value, (list, tuple)) and any(
                isinstance(v, str) and len(v) > MAX_STRING for v in value):
            reasons.append(f'{name}: an element longer than {MAX_STRING} characters')
    return reasons


def _fixed(current, request, fixed):
    """Return ``(request, reasons)``: unchanged fixed values normalised, changes refused."""
    out, reasons = dict(request), []
    for name in fixed.intersection(request):
        value, now = request[name], current.get(name)
        if value == now:
            continue
        if (name == 'profiles' and isinstance(value, list) and isinstance(now, list)
                and sorted(value) == sorted(now)):
            out[name] = now             # the same profiles: the order carries no meaning
            continue
        reasons.append(f'{name} is fixed after start-up (it is {now!r}); restart the node '
                       'with the new value')
    return out, reasons


def _settle(current, request, out, asked):
    """Re-activate the profile last asked for once the live filters are exactly its own.

    A file loaded one parameter at a time can set ``active_profile`` before the filters it
    names, so the filters, set afterwards, first make the profile custom (``''``).
    """
    if 'active_profile' in request:
        asked = request['active_profile'] or None
        if asked is None:
            return out, None            # custom asked for: stays custom
    merged = {**current, **out}
    if not asked or merged.get('active_profile') or asked not in (merged.get('profiles') or ()):
        return out, asked
    joints = merged.get('joints') or ()
    if all(validation.same_coefficients(merged.get(f'{j}.{part}'),
                                        merged.get(f'profile.{asked}.{j}.{part}'))
           for j in joints for part in ('q_num', 'q_den')):
        out = dict(out, active_profile=asked)
    return out, asked


def apply(current, request, context):
    """Return the :class:`Accepted` outcome of ``request`` on ``current``, or :class:`Refused`.

    Parameters
    ----------
    current : dict
        Every parameter value now (``{name: value}``).
    request : dict
        The requested values.
    context : Context
        Declared and fixed names, the control period, the running filters, the profile last
        asked for.

    Returns
    -------
    Accepted or Refused

    """
    reasons = request_reasons(request, context.known)
    if reasons:
        return Refused(reasons)
    request, reasons = _fixed(current, request, context.fixed)
    if reasons:
        return Refused(reasons)
    schema = {k: v for k, v in request.items() if k in current}
    completed = validation.complete_request(current, schema)
    completed, asked = _settle(current, schema, completed, context.asked)
    values = {**current, **completed}
    staged = []
    reasons = validation.validate_params(values, request=completed, staged=staged)
    if reasons:
        return Refused(reasons)
    update = build_update(values, context.dt, context.running)
    changes = {**request, **completed}
    touched = [n for n in staged if any(n.startswith(k.rsplit('.', 1)[0] + '.')
                                        for k in changes if k.endswith(('q_num', 'q_den')))]
    note = ('staged, live filter kept until the pair is complete: ' + '; '.join(touched)
            if touched else '')
    return Accepted(values, changes, update, asked, note)


@functools.lru_cache(maxsize=256)
def _qfilter(num, den, name):
    return QFilter(num, den, name=name)


def build_update(values, dt, running):
    """Return the cycle's :class:`Update` of a validated value set.

    A joint whose live pair is not a usable filter (staged: half set) keeps its filter in
    ``running``; the observers of the new filters are discretised here (cached).
    """
    joints = values['joints']
    filters, staged = [], []
    for i, j in enumerate(joints):
        num, den = values[f'{j}.q_num'], values[f'{j}.q_den']
        if validation.pair_reasons(num, den, dt):
            filters.append(running[i])
            staged.append(j)
        else:
            filters.append(_qfilter(tuple(num), tuple(den), j))
    for prof in values.get('profiles') or ():
        for j in joints:
            stem = f'profile.{prof}.{j}'
            if validation.pair_reasons(values[stem + '.q_num'], values[stem + '.q_den'], dt):
                staged.append(stem)
    j_n = joint_array(values, 'nominal_inertia')
    b_n = joint_array(values, 'nominal_damping')
    prepare(filters, j_n, b_n, dt)
    return Update(joint_array(values, 'kp'), joint_array(values, 'kd'),
                  reference_from_params(values), tuple(filters), j_n, b_n,
                  bool(values['dob_enabled']), values.get('active_profile') or 'custom',
                  staged, excitation_from_params(values),
                  int(round(float(values.get('switch_at') or 0.0) * 1e9)))
