# dob_tools/design/param_yaml.py - write the controller's --params-file YAML
"""Writer of the ``dob_controller`` parameter file (``--params-file`` layout, ``yaml.safe_dump``).

The parameter names and their types come from the controller's table
(:data:`dob_controller.params.SCHEMA`): every name written is a row of it, expanded over the
joints and profiles, and each value is converted to its row's type (doubles are Python floats,
which ``yaml.safe_dump`` writes with a decimal point). A row renamed in the table fails here
instead of writing a dead key.
"""

import math

from dob_controller import params as table
import yaml

__all__ = ['params_yaml', 'write_params_yaml']

#: Designer joint fields -> controller table rows (checked against the table when written).
_JOINT_ROWS = (('kp', '{joint}.kp'), ('kd', '{joint}.kd'), ('J_n', '{joint}.nominal_inertia'),
               ('B_n', '{joint}.nominal_damping'))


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
    params = {}
    for name, value in items:
        if name not in specs:
            raise ValueError(f'{name} is not a parameter of dob_controller (params.SCHEMA)')
        *path, leaf = name.split('.')
        node_dict = params
        for part in path:
            node_dict = node_dict.setdefault(part, {})
        node_dict[leaf] = _value(specs[name], value)
    return yaml.safe_dump({node: {'ros__parameters': params}}, sort_keys=False,
                          default_flow_style=None, width=100)


def _value(spec, value):
    """Return ``value`` as its row's type says (a double always a float: ``1200.0``)."""
    if spec.type == table.DOUBLE:
        return _float(spec, value)
    if spec.type == table.DOUBLE_ARRAY:
        return [_float(spec, v) for v in value]
    if spec.type == table.STRING_ARRAY:
        return [str(v) for v in value]
    if spec.type == table.STRING:
        return str(value)
    raise ValueError(f'{spec.name}: the designer writes no {spec.type} values')


def _float(spec, value):
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{spec.name}: non-finite parameter value {value!r}')
    return value


def write_params_yaml(path, joints, profiles, active='optimal', node=DEFAULT_NODE):
    """Write :func:`params_yaml` to ``path`` (all or nothing: temp file, fsync, rename)."""
    from dob_common.files import write_atomic
    write_atomic(path, params_yaml(joints, profiles, active, node))
