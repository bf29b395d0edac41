# flexible_arm_sim/params.py - arm parameters from YAML (Tables A-1 and C-I of Yun & Su 2014)
"""Load and validate the arm parameters of :class:`dob_common.plant.model.ArmParams`.

The joint count comes from the file (length of ``links`` and ``joints``, which must agree);
:func:`dob_common.plant.arms.arm_model` steps two links with the paper's closed form and any
other count with the generic serial chain.

File layout (see ``config/paper_arm.yaml``)::

    gravity: 9.8
    payload: 0.0
    links: [{length, com, mass, inertia_com, rotor_mass, rotor_inertia, gear_ratio}, ...]
    joints: [{name, K_f, B, B_M, J_M, J_n}, ...]

References
----------
.. [1] Z. Yun and J. Su, IEEE Trans. Control Syst. Technol., 2014, Tables A-1 and C-I.

"""

import functools
import math
from pathlib import Path

from dob_common import params as common
from dob_common.checks import Checker, number
from dob_common.files import load_yaml
from dob_common.plant.model import ArmParams, JointParams, LinkParams

__all__ = [
    'PACKAGE_NAME',
    'DEFAULT_CONFIG',
    'default_config_path',
    'validate_arm_dict',
    'arm_from_dict',
    'load_arm_params',
    'Spec',
    'NODE_SCHEMA',
    'NODE_SPECS',
    'STATE_BOUND',
    'node_defaults',
    'node_schema_markdown',
    'check_value',
    'validate_node_params',
    'profile_columns',
]

PACKAGE_NAME = 'flexible_arm_sim'
DEFAULT_CONFIG = 'paper_arm.yaml'


def _field(lo_open, required=True):
    """Return the rule of a number >= 0 (``lo_open``: > 0); ``missing`` when required."""
    return number(0.0, lo_open=lo_open, required='missing' if required else None)


_LINK_FIELDS = {'length': _field(True), 'com': _field(False), 'mass': _field(True),
                'inertia_com': _field(False), 'rotor_mass': _field(False, False),
                'rotor_inertia': _field(False, False), 'gear_ratio': _field(True, False)}
_JOINT_FIELDS = {'name': lambda chk, where, value: value, 'K_f': _field(True),
                 'B': _field(False), 'B_M': _field(False), 'J_M': _field(True),
                 'J_n': _field(True)}
_TOP_FIELDS = {'gravity': _field(False, False), 'payload': _field(False, False)}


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
    if not isinstance(data, dict):
        return [f'top level must be a mapping, got {type(data).__name__}']
    chk = Checker()
    chk.unknown('', data, (*_TOP_FIELDS, 'links', 'joints'))
    chk.fields('', {k: v for k, v in data.items() if k in _TOP_FIELDS}, _TOP_FIELDS)
    links, joints = data.get('links'), data.get('joints')
    for key, value in (('links', links), ('joints', joints)):
        if not isinstance(value, list) or not value:
            chk.bad(key, f'must be a non-empty list, got {value!r}')
    if chk.problems:
        return chk.problems
    if len(links) != len(joints):
        chk.bad('links', f'{len(links)} entries but joints has {len(joints)}')
    for i, entry in enumerate(links):
        link = chk.fields(f'links[{i}]', entry, _LINK_FIELDS)
        if link.get('com') is not None and link.get('length') is not None \
                and link['com'] > link['length']:
            chk.bad(f'links[{i}].com', f'{link["com"]:g} exceeds links[{i}].length '
                                       f'({link["length"]:g})')
    names = []
    for i, entry in enumerate(joints):
        chk.fields(f'joints[{i}]', entry, _JOINT_FIELDS)
        if isinstance(entry, dict):
            name = entry.get('name', f'joint{i + 1}')
            if not isinstance(name, str) or not name:
                chk.bad(f'joints[{i}].name', f'must be a non-empty string, got {name!r}')
            names.append(name)
    if len(set(names)) != len(names):
        chk.bad('joints', f'names must be unique, got {names}')
    return chk.problems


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
        File missing, not a regular file, larger than 4 MiB or 200000 YAML nodes (with its
        aliases expanded: :func:`dob_common.files.load_yaml`), not YAML or invalid; the
        message names the file.

    """
    path = str(default_config_path() if path is None else path)
    return arm_from_dict(load_yaml(path), source=path)      # a regular file, bounded


# ---- node parameters: one table (dob_common.params) for declaration, validation, README ----

BOOL, INTEGER, DOUBLE, STRING = common.BOOL, common.INTEGER, common.DOUBLE, common.STRING
INTEGER_ARRAY, DOUBLE_ARRAY = common.INTEGER_ARRAY, common.DOUBLE_ARRAY
STRING_ARRAY = common.STRING_ARRAY

STATE_BOUND = 1.0e6
"""Largest magnitude of any state entry [rad, rad/s] the simulator accepts as a good state."""


#: One row of the simulator's table (:class:`dob_common.params.Spec`), read-only unless it
#: says otherwise: most rows shape the run (rate, arm, profile) and are fixed at start-up.
Spec = functools.partial(common.Spec, read_only=True)

NODE_SCHEMA = (
    Spec('arm_config', STRING, '', 'arm parameter YAML; empty: the paper arm '
         '(config/paper_arm.yaml)', rule='a readable, valid arm file'),
    Spec('rate_hz', DOUBLE, 1000.0, 'simulation / publication rate [Hz]', lo=1.0, hi=100000.0),
    Spec('substeps', INTEGER, 2, 'RK4 substeps per period', lo=1, hi=100),
    Spec('timing_mode', STRING, 'realtime', 'realtime: one period per wall-timer tick; '
         'lockstep: one period per answering command', choices=('realtime', 'lockstep')),
    Spec('lockstep_timeout', DOUBLE, 1.0, 'lockstep: wall seconds to wait for the answer, '
         'then advance anyway (counted)', lo=0.001, hi=3600.0),
    Spec('command_timeout', DOUBLE, 0.05, 'simulated seconds without a valid command before '
         'the motors get zero torque', read_only=False, lo=0.001, hi=3600.0),
    Spec('torque_limit', DOUBLE, 3000.0, 'largest motor torque a command may ask for, every '
         'joint [N m]; larger commands are refused', lo=1.0e-6, hi=1.0e6),
    Spec('payload_limit', DOUBLE, 100.0, 'largest tip payload `payload` may set [kg]',
         lo=0.0, hi=1.0e6),
    Spec('payload', DOUBLE, -1.0, 'tip payload [kg]; -1: the value of arm_config',
         read_only=False, lo=-1.0, hi=1.0e6, rule='-1 or in [0, payload_limit]'),
    Spec('disturbance_limit', DOUBLE, 1.0e4, 'largest external torque [N m]: bound of each '
         "joint's sum of |disturbance.amplitude| and of every disturbance_torque effort",
         lo=0.0, hi=1.0e12),
    Spec('initial_positions', DOUBLE_ARRAY, [], 'start at rest in gravity equilibrium at '
         'these link angles [rad]; empty: all zero', lo=-10.0, hi=10.0,
         rule='empty or one per joint of the arm'),
    Spec('disturbance.side', STRING, 'link', 'where the profile and disturbance_torque act',
         choices=('link', 'motor')),
    Spec('disturbance.joint', INTEGER_ARRAY, [-1], 'joint index (0-based) of each term; '
         '-1: none', lo=-1, hi=1000, rule='-1 or a joint index; one entry per term'),
    Spec('disturbance.type', STRING_ARRAY, ['none'], 'kind of each term',
         choices=('none', 'step', 'sinusoid')),
    Spec('disturbance.amplitude', DOUBLE_ARRAY, [0.0], '[N m] per term',
         lo=-1.0e12, hi=1.0e12, rule='sum of |amplitude| per joint <= disturbance_limit'),
    Spec('disturbance.t0', DOUBLE_ARRAY, [0.0], 'step time [s] per term', lo=0.0, hi=1.0e9),
    Spec('disturbance.frequency', DOUBLE_ARRAY, [0.0], 'sinusoid frequency [rad/s] per term',
         lo=0.0, hi=1.0e5, rule='below the Nyquist frequency pi rate_hz'),
    Spec('disturbance.phase', DOUBLE_ARRAY, [0.0], 'sinusoid phase [rad] per term',
         lo=-1.0e3, hi=1.0e3),
    Spec('max_duration', DOUBLE, 0.0, 'stop stepping at this simulated time [s]; 0: never',
         lo=0.0, hi=1.0e9),
    Spec('exit_at_end', BOOL, False, 'end the node when max_duration is reached'),
    Spec('start_delay', DOUBLE, 0.0, 'lockstep: wall seconds to wait before offering the '
         'first state (lets recorders discover the topics first)', lo=0.0, hi=3600.0),
    Spec('start_on_trigger', BOOL, False, 'publish nothing (no state, no /clock) and do not '
         'step until the ~/start service (std_srvs/Trigger) is called, in both timing modes: '
         'lets a recorder match every publisher before the loop starts'),
    Spec('sensing.link_resolution', DOUBLE, 0.0, 'encoder resolution of the published link '
         'angles [rad]; 0: exact', lo=0.0, hi=1.0),
    Spec('sensing.motor_resolution', DOUBLE, 0.0, 'encoder resolution of the published motor '
         'angles [rad]; 0: exact', lo=0.0, hi=1.0),
    Spec('sensing.velocity_noise_std', DOUBLE, 0.0, 'standard deviation of white noise on the '
         'published link and motor rates [rad/s]; 0: none', lo=0.0, hi=1.0e3),
    Spec('sensing.delay_samples', INTEGER, 0, 'published states lag the plant by this many '
         'periods; 0: none', lo=0, hi=1000),
    Spec('sensing.seed', INTEGER, 0, 'seed of the velocity noise (runs repeat exactly)',
         lo=0, hi=2**31 - 1),
)

NODE_SPECS = {s.name: s for s in NODE_SCHEMA}


def node_defaults():
    """Return ``{name: default}`` of every simulator parameter."""
    return common.defaults(NODE_SCHEMA)


def node_schema_markdown():
    """Return the simulator parameter table as Markdown (the README's table)."""
    return common.markdown(NODE_SCHEMA)


#: Why a value does not fit its row (:func:`dob_common.params.check_value`).
check_value = common.check_value


def validate_node_params(values, n_joints):
    """Return every reason why the simulator parameters ``values`` are unusable (pure).

    The same function checks the start-up values and every runtime request (merged onto the
    current values); it has no side effects.

    Parameters
    ----------
    values : dict
        ``{name: value}`` of every row of :data:`NODE_SCHEMA` (missing rows: their default).
    n_joints : int
        Joint count of the arm.

    Returns
    -------
    list of str
        Empty when accepted.

    """
    full = node_defaults()
    full.update(values)
    reasons = []
    for spec in NODE_SCHEMA:
        why = check_value(spec, full[spec.name])
        if why:
            reasons.append(why)
    unknown = sorted(set(values) - set(NODE_SPECS) - {'use_sim_time'})
    if unknown:
        reasons.append(f'unknown parameter(s) {unknown}')
    if reasons:
        return reasons
    payload = full['payload']
    if not (payload == -1.0 or 0.0 <= payload <= full['payload_limit']):
        reasons.append(f'payload = {payload!r} must be -1 or in [0, {full["payload_limit"]:g}] '
                       f'(payload_limit)')
    if len(full['initial_positions']) not in (0, n_joints):
        reasons.append(f'initial_positions needs {n_joints} values (or none: all zero), got '
                       f'{len(full["initial_positions"])}')
    if full['command_timeout'] < 1.0 / full['rate_hz']:
        reasons.append(f'command_timeout = {full["command_timeout"]:g} s is shorter than one '
                       f'period (1/rate_hz = {1.0 / full["rate_hz"]:g} s)')
    reasons += [f'disturbance: {r}' for r in _profile_reasons(full, n_joints)]
    return reasons


_COLUMNS = ('joint', 'type', 'amplitude', 't0', 'frequency', 'phase')


def _profile_reasons(full, n_joints):
    cols = {k: list(full['disturbance.' + k]) for k in _COLUMNS}
    n_terms = len(cols['type'])
    reasons = [f'disturbance.{k} has {len(c)} entries, disturbance.type has {n_terms}'
               for k, c in cols.items() if len(c) != n_terms]
    if reasons:
        return reasons
    total = [0.0] * n_joints
    nyquist = math.pi * full['rate_hz']
    for i in range(n_terms):
        j, kind = cols['joint'][i], cols['type'][i]
        if j == -1 or kind == 'none':
            continue
        if not 0 <= j < n_joints:
            reasons.append(f'disturbance.joint[{i}] = {j} is not a joint index in '
                           f'[0, {n_joints})')
            continue
        total[j] += abs(cols['amplitude'][i])
        if kind == 'sinusoid' and cols['frequency'][i] >= nyquist:
            reasons.append(f'disturbance.frequency[{i}] = {cols["frequency"][i]:g} rad/s is not '
                           f'below the Nyquist frequency pi rate_hz = {nyquist:g} rad/s')
    limit = full['disturbance_limit']
    for j, v in enumerate(total):
        if v > limit:
            reasons.append(f'joint {j}: sum of |disturbance.amplitude| = {v:g} N m exceeds '
                           f'disturbance_limit = {limit:g} N m')
    return reasons


def profile_columns(full):
    """Return the kept disturbance terms as columns for :func:`spec_from_columns`.

    Terms with joint -1 or type ``none`` are dropped; ``full`` must have passed
    :func:`validate_node_params`.
    """
    cols = {k: list(full['disturbance.' + k]) for k in _COLUMNS}
    keep = [i for i, (j, kind) in enumerate(zip(cols['joint'], cols['type']))
            if j >= 0 and kind != 'none']
    return [[cols[k][i] for i in keep] for k in _COLUMNS]
