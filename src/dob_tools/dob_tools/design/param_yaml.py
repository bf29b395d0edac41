# dob_tools/design/param_yaml.py - write the controller's --params-file YAML
"""Writer of the ``dob_controller`` parameter file (``--params-file`` layout, float literals)."""

__all__ = ['format_float', 'params_yaml', 'write_params_yaml']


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
#: silently kept the shipped filters). ``ros2 param load`` reads a ``/**`` section only with
#: ``--use-wildcard``; ``design_qfilter --node /dob_controller`` writes a node-named file that
#: plain ``ros2 param load /dob_controller FILE`` takes.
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
    order: the structure (``joints``, ``profiles``, read-only: refused by a running node unless
    unchanged), then every profile's filters (staged by the controller while a pair is half
    set), the gains and live filters, and ``active_profile`` **last**, so that the designed
    profile is (re)activated with all its filters in place. As ``--params-file`` the order
    does not matter.
    """
    if active not in profiles:
        raise ValueError(f'active profile {active!r} not among {list(profiles)}')
    names = [j['name'] for j in joints]
    out = [f'{node}:', '  ros__parameters:',
           f"    joints: [{', '.join(names)}]",
           f"    profiles: [{', '.join(profiles)}]",
           '    profile:']
    for pname, prof in profiles.items():
        out += [f'      {pname}:', f"        description: {_quote(prof['description'])}"]
        for name in names:
            out += [f'        {name}:',
                    f"          q_num: {_flist(prof[name]['num'])}",
                    f"          q_den: {_flist(prof[name]['den'])}"]
    for j in joints:
        filt = profiles[active][j['name']]
        out += [f"    {j['name']}:",
                f"      kp: {format_float(j['kp'])}",
                f"      kd: {format_float(j['kd'])}",
                f"      nominal_inertia: {format_float(j['J_n'])}",
                f"      nominal_damping: {format_float(j['B_n'])}",
                f"      q_num: {_flist(filt['num'])}",
                f"      q_den: {_flist(filt['den'])}"]
    out.append(f'    active_profile: {active}')
    return '\n'.join(out) + '\n'


def write_params_yaml(path, joints, profiles, active='optimal', node=DEFAULT_NODE):
    """Write :func:`params_yaml` to ``path``."""
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(params_yaml(joints, profiles, active, node))
