# dob_tools/certify/inputs.py - the candidate (controller parameter file) and the workspace
"""Inputs of ``certify``: the candidate controller and the workspace, checked.

- The candidate is a ``dob_controller`` parameter file (``--params-file`` YAML, read with
  :func:`dob_tools.param_file.read_parameters`): ``joints``, ``rate_hz``, per joint ``kp``,
  ``kd``, ``nominal_inertia``, ``nominal_damping`` and the Q-filter of the chosen profile
  (``profile.<name>.<joint>.q_num/q_den``; default the file's ``active_profile``, or the live
  ``<joint>.q_num/q_den`` when it is empty).
- A workspace file is a YAML mapping ``q1: [...], ..., q<n>: [...]`` (link angles [rad], one
  list per joint) and ``payload: [...]`` [kg], optionally ``description``; the conditions are
  the product of the lists, at most :data:`MAX_CONDITIONS`.

Every problem is a :class:`CertifyInputError`: one line naming the file, the key and the reason.
"""

import itertools
import math
import os
from pathlib import Path

from dob_common.files import InputFileError, load_yaml
from dob_common.qfilter import validate_qfilter

from dob_tools.certify.loop import Controller
from dob_tools.param_file import ParamFileError, read_parameters

__all__ = ['CertifyInputError', 'MAX_CONDITIONS', 'DEFAULT_WORKSPACE', 'shipped_config',
           'default_workspace_path', 'check_outputs', 'load_candidate', 'load_workspace']

#: Largest grid of a workspace (the product of its lists): about 0.3 s per condition.
MAX_CONDITIONS = 400
#: The paper arm's workspace shipped with the package (config/certify/).
DEFAULT_WORKSPACE = 'paper_workspace.yaml'


class CertifyInputError(ValueError):
    """Input that cannot be certified: one line, ``<file>: <key>: <reason>``."""


def shipped_config(folder, name, option):
    """Return the shipped ``config/<folder>/<name>``: the source tree's or the share's."""
    here = Path(__file__).resolve().parent
    for root in [here.parents[1]] + [p / 'share' / 'dob_tools' for p in here.parents]:
        path = root / 'config' / folder / name
        if path.is_file():
            return path
    raise CertifyInputError(f'{name}: shipped file not found (is dob_tools built?); give '
                            f'{option}')


def check_outputs(*paths):
    """Raise :class:`CertifyInputError` when the folder of an output path is absent."""
    for path in paths:
        folder = os.path.dirname(os.path.abspath(path)) if path else None
        if folder and not os.path.isdir(folder):
            raise CertifyInputError(f'{path}: no folder {folder}')


def default_workspace_path():
    """Return the shipped workspace of the paper arm (:data:`DEFAULT_WORKSPACE`)."""
    return shipped_config('certify', DEFAULT_WORKSPACE, '--model WORKSPACE.yaml')


def _number(path, key, value, positive=False, nonneg=False):
    """Return ``value`` as a finite float or raise naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CertifyInputError(f'{path}: {key}: expected a number, got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise CertifyInputError(f'{path}: {key}: not finite ({value!r})')
    if positive and v <= 0.0:
        raise CertifyInputError(f'{path}: {key}: must be > 0, got {v:g}')
    if nonneg and v < 0.0:
        raise CertifyInputError(f'{path}: {key}: must be >= 0, got {v:g}')
    return v


def _coeffs(path, key, value):
    if not isinstance(value, (list, tuple)) or not value:
        raise CertifyInputError(f'{path}: {key}: expected a non-empty list of numbers')
    return tuple(_number(path, key, v) for v in value)


def _filter(path, params, stem, joint):
    """Return ``(num, den)`` of ``<stem>q_num/q_den`` (checked) or raise."""
    keys = (f'{stem}q_num', f'{stem}q_den')
    missing = [k for k in keys if params.get(k) is None]
    if missing:
        raise CertifyInputError(f'{path}: {" and ".join(missing)}: missing (no Q-filter for '
                                f'{joint})')
    num, den = (_coeffs(path, k, params[k]) for k in keys)
    reasons = validate_qfilter(num, den)
    if reasons:
        raise CertifyInputError(f'{path}: {keys[0]}/{keys[1]}: {"; ".join(reasons)}')
    return num, den


def load_candidate(path, profile=None, node='dob_controller', delay_samples=1):
    """Return ``(Controller, profile label)`` read from the parameter file ``path``.

    Parameters
    ----------
    path : str or list of str
        ``dob_controller`` parameter file, or files layered as ``--params-file`` after
        ``--params-file`` (later files win).
    profile : str, optional
        Profile whose filters are certified; default ``active_profile`` (live filters when it
        is empty or absent).
    node : str
        Node whose sections apply (``/**`` always does).
    delay_samples : int >= 0
        Measurement delay of the loop [samples].

    Raises
    ------
    CertifyInputError
        Unreadable file, missing or invalid key, unknown profile, no filters.

    """
    paths = [str(p) for p in path] if isinstance(path, (list, tuple)) else [str(path)]
    path = ' + '.join(paths)
    try:
        params = read_parameters(paths, node)
    except ParamFileError as err:
        raise CertifyInputError(str(err)) from None
    joints = params.get('joints')
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise CertifyInputError(f'{path}: joints: missing or not a list of joint names')
    rate = _number(path, 'rate_hz', params.get('rate_hz', 1000.0), positive=True)
    profiles = params.get('profiles') or []
    if profile is None:
        profile = params.get('active_profile') or ''
    elif profile not in profiles:
        raise CertifyInputError(f'{path}: profiles: no profile {profile!r} (profiles: '
                                f'{", ".join(map(str, profiles)) or "none"})')
    dob = params.get('dob_enabled', True)
    if not isinstance(dob, bool):
        raise CertifyInputError(f'{path}: dob_enabled: expected true or false, got {dob!r}')
    vals = {k: [] for k in ('kp', 'kd', 'nominal_inertia', 'nominal_damping')}
    filters = []
    for j in joints:
        for k, out in vals.items():
            key = f'{j}.{k}'
            if key not in params:
                raise CertifyInputError(f'{path}: {key}: missing')
            out.append(_number(path, key, params[key], positive=k == 'nominal_inertia',
                               nonneg=k != 'nominal_inertia'))
        stem = f'profile.{profile}.{j}.' if profile else f'{j}.'
        filters.append(_filter(path, params, stem, j) if dob else None)
    ctrl = Controller(tuple(joints), tuple(vals['kp']), tuple(vals['kd']),
                      tuple(vals['nominal_inertia']), tuple(vals['nominal_damping']),
                      tuple(filters), 1.0 / rate, int(delay_samples))
    label = (f'profile {profile!r}' if profile else 'live filters') if dob else 'DOB off (PD)'
    return ctrl, label


def load_workspace(path, n_joints):
    """Return ``(conditions, description)`` of the workspace file ``path``.

    ``conditions`` is a list of ``{'payload': kg, 'q': (q1, ..., qn)}``, payload slowest,
    then ``q1``, ..., ``qn`` (the last fastest).

    Raises
    ------
    CertifyInputError
        Unreadable file, not a mapping, an unknown or missing key, a value that is not a
        finite number (payload >= 0), more than :data:`MAX_CONDITIONS` conditions.

    """
    try:
        doc = load_yaml(path)
    except InputFileError as err:
        raise CertifyInputError(str(err)) from None
    if not isinstance(doc, dict):
        raise CertifyInputError(f'{path}: not a workspace (a mapping q1: [...], ..., '
                                'payload: [...])')
    angles = [f'q{i + 1}' for i in range(n_joints)]
    known = set(angles) | {'payload', 'description'}
    bad = [str(k) for k in doc if k not in known]
    if bad:
        raise CertifyInputError(f'{path}: {bad[0]}: unknown key (a {n_joints}-joint workspace '
                                f'has {", ".join(angles)}, payload, description)')
    lists = {}
    for key in angles + ['payload']:
        if key not in doc:
            raise CertifyInputError(f'{path}: {key}: missing')
        val = doc[key]
        val = val if isinstance(val, list) else [val]
        if not val:
            raise CertifyInputError(f'{path}: {key}: empty list')
        lists[key] = [_number(path, key, v, nonneg=key == 'payload') for v in val]
    size = math.prod(len(v) for v in lists.values())
    if size > MAX_CONDITIONS:
        raise CertifyInputError(f'{path}: {size} conditions (the product of the lists) > '
                                f'{MAX_CONDITIONS}, the most certify evaluates')
    conds = [{'payload': p, 'q': tuple(q)}
             for p, *q in itertools.product(lists['payload'], *(lists[a] for a in angles))]
    return conds, str(doc.get('description', ''))
