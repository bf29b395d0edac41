# flexible_arm_sim/params.py - arm parameters from YAML (Tables A-1 and C-I of Yun & Su 2014)
"""Load and validate the arm parameters of :class:`flexible_arm_sim.model.ArmParams`.

The joint count comes from the file (length of ``links`` and ``joints``); the dynamics in
:mod:`flexible_arm_sim.model` then checks that it is a two-link arm.

File layout (see ``config/paper_arm.yaml``)::

    gravity: 9.8
    payload: 0.0
    links: [{length, com, mass, inertia_com, rotor_mass, rotor_inertia, gear_ratio}, ...]
    joints: [{name, K_f, B, B_M, J_M, J_n}, ...]

References
----------
.. [1] Z. Yun and J. Su, IEEE Trans. Control Syst. Technol., 2014, Tables A-1 and C-I.

"""

import math
from pathlib import Path

import yaml

from flexible_arm_sim.model import ArmParams, JointParams, LinkParams

__all__ = [
    'PACKAGE_NAME',
    'DEFAULT_CONFIG',
    'default_config_path',
    'validate_arm_dict',
    'arm_from_dict',
    'load_arm_params',
]

PACKAGE_NAME = 'flexible_arm_sim'
DEFAULT_CONFIG = 'paper_arm.yaml'

# field name -> (required, lower bound, bound is strict)
_LINK_FIELDS = {
    'length': (True, 0.0, True),
    'com': (True, 0.0, False),
    'mass': (True, 0.0, True),
    'inertia_com': (True, 0.0, False),
    'rotor_mass': (False, 0.0, False),
    'rotor_inertia': (False, 0.0, False),
    'gear_ratio': (False, 0.0, True),
}
_JOINT_FIELDS = {
    'K_f': (True, 0.0, True),
    'B': (True, 0.0, False),
    'B_M': (True, 0.0, False),
    'J_M': (True, 0.0, True),
    'J_n': (True, 0.0, True),
}
_TOP_FIELDS = {'gravity': (False, 0.0, False), 'payload': (False, 0.0, False)}


def default_config_path():
    """Path of ``paper_arm.yaml``: the source tree's ``config/`` or the installed share.

    Returns
    -------
    pathlib.Path
        ``<pkg>/config/paper_arm.yaml`` next to the Python package in a source checkout,
        else ``<prefix>/share/flexible_arm_sim/config/paper_arm.yaml`` of a colcon install.

    """
    here = Path(__file__).resolve().parent
    source = here.parent / 'config' / DEFAULT_CONFIG
    if source.is_file():
        return source
    for parent in here.parents:
        installed = parent / 'share' / PACKAGE_NAME / 'config' / DEFAULT_CONFIG
        if installed.is_file():
            return installed
    return source


def _check_number(where, name, value, lower, strict, reasons):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        reasons.append(f'{where}{name} must be a number, got {value!r}')
        return
    if not math.isfinite(value):
        reasons.append(f'{where}{name} must be finite, got {value!r}')
    elif strict and not value > lower:
        reasons.append(f'{where}{name} must be > {lower}, got {value!r}')
    elif not strict and not value >= lower:
        reasons.append(f'{where}{name} must be >= {lower}, got {value!r}')


def _check_fields(where, entry, fields, reasons, extra=()):
    if not isinstance(entry, dict):
        reasons.append(f'{where.rstrip(".")} must be a mapping, got {entry!r}')
        return
    for key in entry:
        if key not in fields and key not in extra:
            reasons.append(f'{where}{key} is not a known field (known: '
                           f'{", ".join(list(fields) + list(extra))})')
    for name, (required, lower, strict) in fields.items():
        if name not in entry:
            if required:
                reasons.append(f'{where}{name} is missing')
            continue
        _check_number(where, name, entry[name], lower, strict, reasons)


def validate_arm_dict(data):
    """Check a parameter mapping; return the reasons it is unusable (empty list = ok).

    Parameters
    ----------
    data : dict
        Parsed YAML (layout in the module docstring).

    Returns
    -------
    list of str
        Human-readable reasons.

    """
    reasons = []
    if not isinstance(data, dict):
        return [f'top level must be a mapping, got {type(data).__name__}']
    _check_fields('', {k: v for k, v in data.items() if k in _TOP_FIELDS}, _TOP_FIELDS,
                  reasons)
    for key in data:
        if key not in _TOP_FIELDS and key not in ('links', 'joints'):
            reasons.append(f'{key} is not a known top-level key')
    links, joints = data.get('links'), data.get('joints')
    for key, value in (('links', links), ('joints', joints)):
        if not isinstance(value, list) or not value:
            reasons.append(f'{key} must be a non-empty list, got {value!r}')
    if reasons:
        return reasons
    if len(links) != len(joints):
        reasons.append(f'links has {len(links)} entries but joints has {len(joints)}')
    for i, entry in enumerate(links):
        _check_fields(f'links[{i}].', entry, _LINK_FIELDS, reasons)
        if isinstance(entry, dict) and all(
                isinstance(entry.get(k), (int, float)) for k in ('com', 'length')):
            if entry['com'] > entry['length']:
                reasons.append(f'links[{i}].com ({entry["com"]}) exceeds links[{i}].length '
                               f'({entry["length"]})')
    names = []
    for i, entry in enumerate(joints):
        _check_fields(f'joints[{i}].', entry, _JOINT_FIELDS, reasons, extra=('name',))
        if isinstance(entry, dict):
            name = entry.get('name', f'joint{i + 1}')
            if not isinstance(name, str) or not name:
                reasons.append(f'joints[{i}].name must be a non-empty string, got {name!r}')
            names.append(name)
    if len(set(names)) != len(names):
        reasons.append(f'joint names must be unique, got {names}')
    return reasons


def arm_from_dict(data, source='<dict>'):
    """Build :class:`ArmParams` from a mapping after :func:`validate_arm_dict`.

    Parameters
    ----------
    data : dict
        Parsed YAML.
    source : str
        Name used in the error message.

    Returns
    -------
    ArmParams

    Raises
    ------
    ValueError
        Naming ``source`` and every reason.

    """
    reasons = validate_arm_dict(data)
    if reasons:
        raise ValueError(f'{source}: invalid arm parameters: ' + '; '.join(reasons))
    links = tuple(LinkParams(**{k: float(v) for k, v in e.items()}) for e in data['links'])
    joints = tuple(JointParams(**{k: float(v) for k, v in e.items() if k != 'name'})
                   for e in data['joints'])
    names = tuple(e.get('name', f'joint{i + 1}') for i, e in enumerate(data['joints']))
    return ArmParams(links=links, joints=joints, g=float(data.get('gravity', 9.8)),
                     payload=float(data.get('payload', 0.0)), joint_names=names)


def load_arm_params(path=None):
    """Load and validate the arm parameters from a YAML file.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        YAML file; default :func:`default_config_path` (the paper's arm).

    Returns
    -------
    ArmParams

    Raises
    ------
    ValueError
        File missing, unreadable, not YAML or invalid; the message names the file.

    """
    path = Path(default_config_path() if path is None else path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        raise ValueError(f'{path}: cannot read arm parameters: {err}') from err
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f'{path}: not valid YAML: {err}') from err
    return arm_from_dict(data, source=str(path))
