# dob_tools/design/param_yaml.py - write the controller's --params-file YAML
"""Writer of the ``dob_controller`` parameter file (``--params-file`` layout, float literals).

The parameter names and their types come from the controller's table
(:data:`dob_controller.params.SCHEMA`): every name written is a row of it, expanded over the
joints and profiles, and each value is written as its row's type says (doubles always with a
decimal point). A row renamed in the table fails here instead of writing a dead key.
"""

import re

from dob_controller import params as table

__all__ = ['format_float', 'params_yaml', 'write_params_yaml']

#: Designer joint fields -> controller table rows (checked against the table when written).
_JOINT_ROWS = (('kp', '{joint}.kp'), ('kd', '{joint}.kd'), ('J_n', '{joint}.nominal_inertia'),
               ('B_n', '{joint}.nominal_damping'))
_PLAIN = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')
_YAML_WORDS = {'y', 'n', 'yes', 'no', 'on', 'off', 'true', 'false', 'null'}


def format_float(x):
    """Return ``x`` as a YAML float literal that always reads back as a float.

    Examples
    --------
    >>> format_float(1200), format_float(1e-05)
    ('1200.0', '1.0e-05')
    """
    text = repr(float(x))
    if text in ('inf', '-inf', 'nan'):
        raise ValueError(f'non-finite parameter value {x!r}')
    if 'e' in text:
        mant, exp = text.split('e')
        if '.' not in mant:
            mant += '.0'
        if exp[0] not in '+-':
            exp = '+' + exp
        return f'{mant}e{exp}'
    return text if '.' in text else text + '.0'


def _flist(values):
    return '[' + ', '.join(format_float(v) for v in values) + ']'


def _quote(text):
    return "'" + str(text).replace("'", "''") + "'"


#: Node key of the designer's file: ``/**`` (any node name), like the shipped
#: ``config/paper_dob.yaml``, so the two layer in file order as ``--params-file`` (rclpy gives a
#: ``/**`` entry precedence over a node-named one of an earlier file: mixing the two kinds
#: silently kept the shipped filters). Jazzy's ``ros2 param load`` applies a ``/**`` section
#: unless told ``--no-use-wildcard``; ``design_qfilter --node /dob_controller`` writes a
#: node-named file instead.
DEFAULT_NODE = '/**'


def params_yaml(joints, profiles, active='optimal', node=DEFAULT_NODE):
    """Return the parameter YAML text.

    Parameters
    ----------
    joints : list of dict
        ``{name, kp, kd, J_n, B_n}`` per joint, in order.
    profiles : dict
        ``{profile: {'description': str, joint: {'num': [...], 'den': [...]}}}`` in order.
    active : str
        Active profile; its filters are also written as ``<joint>.q_num/q_den``.
    node : str
        Node name key (default :data:`DEFAULT_NODE`; ``/**`` matches every node, and
        ``ros2 param load`` then needs ``--use-wildcard``).

    Notes
    -----
    The order is chosen for ``ros2 param load``, which sets the parameters one by one in file
    order: the structure (``joints``, ``profiles``, fixed after start-up: a running node
    accepts them unchanged), then every profile's filters (staged by the controller while a
    pair is half set), the gains and live filters, and ``active_profile`` **last**, so that
    the designed profile is (re)activated with all its filters in place. As ``--params-file``
    the order does not matter.
    """
    if active not in profiles:
        raise ValueError(f'active profile {active!r} not among {list(profiles)}')
    names = [j['name'] for j in joints]
    items = [('joints', names), ('profiles', list(profiles))]
    for pname, prof in profiles.items():
        items.append((f'profile.{pname}.description', prof['description']))
        for name in names:
            items += [(f'profile.{pname}.{name}.q_num', prof[name]['num']),
                      (f'profile.{pname}.{name}.q_den', prof[name]['den'])]
    for j in joints:
        filt = profiles[active][j['name']]
        items += [(row.replace('{joint}', j['name']), j[key]) for key, row in _JOINT_ROWS]
        items += [(f"{j['name']}.q_num", filt['num']), (f"{j['name']}.q_den", filt['den'])]
    items.append(('active_profile', active))
    specs = {s.name: s for s in table.expand_schema(names, list(profiles))}
    out = [f'{node}:', '  ros__parameters:']
    prev = []
    for name, value in items:
        if name not in specs:
            raise ValueError(f'{name} is not a parameter of dob_controller (params.SCHEMA)')
        parts = name.split('.')
        same = 0
        while same < min(len(prev), len(parts)) - 1 and prev[same] == parts[same]:
            same += 1
        out += ['  ' * (depth + 2) + parts[depth] + ':' for depth in range(same, len(parts) - 1)]
        out.append('  ' * (len(parts) + 1) + f'{parts[-1]}: {_value(specs[name], value)}')
        prev = parts
    return '\n'.join(out) + '\n'


def _value(spec, value):
    """Return ``value`` as YAML text of its row's type."""
    if spec.type == table.DOUBLE:
        return format_float(value)
    if spec.type == table.DOUBLE_ARRAY:
        return _flist(value)
    if spec.type == table.STRING_ARRAY:
        return '[' + ', '.join(_string(v) for v in value) + ']'
    if spec.type == table.STRING:
        return _string(value)
    raise ValueError(f'{spec.name}: the designer writes no {spec.type} values')


def _string(text):
    """Return a name as is when YAML reads it back as that string, else quoted."""
    text = str(text)
    if _PLAIN.match(text) and text.lower() not in _YAML_WORDS:
        return text
    return _quote(text)


def write_params_yaml(path, joints, profiles, active='optimal', node=DEFAULT_NODE):
    """Write :func:`params_yaml` to ``path`` (all or nothing: temp file, fsync, rename)."""
    from dob_common.files import write_atomic
    write_atomic(path, params_yaml(joints, profiles, active, node))
