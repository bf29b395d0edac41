# dob_tools/experiments/plan.py - one run of an experiment file -> the processes' arguments.
"""Turn a validated run (:mod:`dob_tools.experiments.schema`) into node arguments (ROS-free).

Joint names come from the data, never from this code: the controller's from the ``joints`` of
its layered ``--params-file`` files (and ``controller`` overrides), the simulator's from its arm
config (``simulator.arm_config``, else the shipped ``paper_arm.yaml``).
"""

import os

import yaml

from dob_tools.param_file import ParamFileError, read_parameters

__all__ = ['PlanError', 'controller_args', 'controller_joints', 'format_value', 'load_params',
           'recorder_args', 'simulator_args', 'simulator_joints']

CONTROLLER_NODE = 'dob_controller'
SIMULATOR_NODE = 'flexible_arm_sim'


class PlanError(ValueError):
    """A run cannot be turned into processes (missing file, unknown joint); one line."""


def format_value(value):
    """Return ``value`` as the text of a ``-p name:=value`` override (YAML, typed as given).

    Examples
    --------
    >>> format_value(1), format_value(1.0), format_value([0, 1]), format_value('hold')
    ('1', '1.0', '[0, 1]', 'hold')
    >>> format_value(True), format_value('true'), format_value(1e-05)
    ('true', "'true'", '1.0e-05')
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(value)
        if 'e' in text:
            mant, exp = text.split('e')
            mant = mant if '.' in mant else mant + '.0'
            return f'{mant}e{exp if exp[0] in "+-" else "+" + exp}'
        return text if '.' in text else text + '.0'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(format_value(v) for v in value) + ']'
    text = str(value)
    if yaml.safe_load(text) != text or any(c in text for c in ',[]{}:#'):
        return "'" + text.replace("'", "''") + "'"
    return text


def load_params(paths, node=CONTROLLER_NODE):
    """Parameters of ``node`` from layered ``--params-file`` files (later files win).

    Parameters
    ----------
    paths : list of str
        Files, in the order given to the node.
    node : str
        Node name; the keys ``/**``, ``/<node>`` and ``<node>`` apply to it (``/**`` first).

    Returns
    -------
    dict
        Flat ``name -> value``.

    Raises
    ------
    PlanError
        If a file is missing or not a parameter file (:mod:`dob_tools.param_file`).
    """
    try:
        return read_parameters(paths, node)
    except ParamFileError as err:
        raise PlanError(str(err)) from None


def controller_joints(run):
    """Joint names of the controller of ``run`` (from its parameter files and overrides)."""
    params = load_params(run['controller_params'])
    params.update(run['controller'])
    joints = params.get('joints')
    if not isinstance(joints, list) or not joints:
        raise PlanError(f'{run["name"]}: no joints in {", ".join(run["controller_params"])}')
    return [str(j) for j in joints]


def simulator_joints(run):
    """Joint names of the simulator of ``run``, in its order (from the arm config)."""
    path = run['simulator'].get('arm_config') or ''
    if not path:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory('flexible_arm_sim'), 'config',
                            'paper_arm.yaml')
    from dob_common.files import InputFileError, load_yaml
    try:
        arm = load_yaml(path)
        return [str(j['name']) for j in arm['joints']]
    except InputFileError as err:
        raise PlanError(f'{run["name"]}: arm config {err}') from None
    except (KeyError, TypeError):
        raise PlanError(f'{run["name"]}: arm config {path}: no joints[].name') from None


def controller_args(run, joints):
    """``--ros-args`` of the controller: parameter files, then the run's overrides."""
    args = ['--ros-args']
    for path in run['controller_params']:
        args += ['--params-file', path]
    # no use_sim_time: the controller times its cycles by the state stamps and its watchdog by
    # the steady clock, so ROS time is only its log stamps; with use_sim_time rclpy subscribes
    # to /clock, one more message per cycle on the critical path (benchmarks/bench_loop_cost.py)
    p = {'active_profile': run['profile'], 'rate_hz': float(run['rate_hz']),
         'use_sim_time': False}
    ref = run['reference']
    for joint in joints:
        fields = dict(ref.get('*', {}))
        fields.update(ref.get(joint, {}))
        for key, val in fields.items():
            p[f'{joint}.reference.{key}'] = val
    unknown = [j for j in ref if j != '*' and j not in joints]
    if unknown:
        raise PlanError(f'{run["name"]}: reference for unknown joint(s) {unknown} '
                        f'(controller joints {joints})')
    p.update(run['excitation'])
    p.update(run['controller'])
    for key, val in p.items():
        args += ['-p', f'{key}:={format_value(val)}']
    return args


def simulator_args(run, joints):
    """``--ros-args`` of the simulator: timing, duration, disturbance terms, overrides."""
    p = {'timing_mode': run['timing'], 'rate_hz': float(run['rate_hz']),
         'max_duration': float(run['duration']), 'exit_at_end': True}
    dist = run['disturbance']
    if dist is not None:
        p['disturbance.side'] = dist['side']
        cols = {k: [] for k in ('joint', 'type', 'amplitude', 't0', 'frequency', 'phase')}
        for term in dist['terms']:
            j = term['joint']
            if j == '*':
                idx = list(range(len(joints)))
            elif isinstance(j, int):
                if j >= len(joints):
                    raise PlanError(f'{run["name"]}: disturbance joint index {j} out of range '
                                    f'(simulator joints {joints})')
                idx = [j]
            elif j in joints:
                idx = [joints.index(j)]
            else:
                raise PlanError(f'{run["name"]}: disturbance joint {j!r} is not a simulator '
                                f'joint ({joints})')
            for i in idx:
                cols['joint'].append(i)
                cols['type'].append(term['type'])
                for key in ('amplitude', 't0', 'frequency', 'phase'):
                    cols[key].append(float(term[key]))
        for key, val in cols.items():
            p[f'disturbance.{key}'] = val
    p.update(run['simulator'])
    args = ['--ros-args']
    for key, val in p.items():
        args += ['-p', f'{key}:={format_value(val)}']
    return args


def recorder_args(bag_dir):
    """``--ros-args`` of the recorder: every topic into ``bag_dir``."""
    return ['--ros-args', '-p', f'output:={bag_dir}', '-p', 'use_sim_time:=true']
