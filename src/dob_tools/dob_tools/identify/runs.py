# dob_tools/identify/runs.py - what an identification run was, from its sidecar
"""The facts of an identification run, read from the sidecar beside its bag (no rclpy).

``run_experiments`` writes ``<out>/<name>.json`` beside the bag ``<out>/<name>/``
(:mod:`dob_tools.analysis.sidecars`). Identification takes from it, never from the command
line:

- the controller that held the arm: ``live_parameters.start`` (the parameters the controller
  answered at the start of the run): ``joints``, ``<joint>.kp``, ``.kd``,
  ``.nominal_inertia``, ``.nominal_damping``, the live ``<joint>.q_num`` / ``.q_den`` (the
  active profile's filters) and ``dob_enabled``;
- the excited joint: the one joint whose ``<joint>.excitation.type`` is not ``none``, and the
  multisine ``period`` of its ``<joint>.excitation.period``;
- the posture: every joint's ``<joint>.reference.offset`` (the reference must be ``hold``);
- the payload: the simulator's ``payload`` parameter (a negative value or none: the payload
  of its arm file, ``arm_config`` or the shipped ``paper_arm.yaml``).

A condition is one (payload, posture); :func:`group_conditions` collects the runs of each,
one per excited joint, in any argument order, and orders the conditions by payload, then
posture.
"""

import math
import os

from dob_tools.analysis.sidecars import AnalysisError, load_sidecar, simulator_parameters

__all__ = ['controller_from_parameters', 'group_conditions', 'load_run', 'sidecar_path',
           'write_sidecar']

_CONTROLLER_KEYS = (('kp', 'kp'), ('kd', 'kd'), ('j_n', 'nominal_inertia'),
                    ('b_n', 'nominal_damping'))


def sidecar_path(bag):
    """Return the sidecar of ``bag``: ``<bag>.json`` beside the bag directory."""
    return os.path.normpath(str(bag)) + '.json'


def _number(where, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise ValueError(f'{where}: expected a finite number, got {value!r:.40}')
    return float(value)


def controller_from_parameters(p, where):
    """Return ``(names, controller dict)`` from a controller's parameters ``p``.

    ``controller``: ``kp, kd, j_n, b_n`` and ``filters`` (``(num, den)``, the live
    ``<joint>.q_num/q_den``) per joint and ``dob_enabled``. ``where`` names the source in the
    messages (ValueError, one line).
    """
    names = p.get('joints')
    if not isinstance(names, list) or not names or not all(isinstance(j, str) for j in names):
        raise ValueError(f'{where}: joints: expected a list of joint names, got {names!r:.60}')
    ctrl = {k: [] for k, _ in _CONTROLLER_KEYS}
    ctrl.update(filters=[], dob_enabled=bool(p.get('dob_enabled', True)))
    for j in names:
        for key, name in _CONTROLLER_KEYS:
            if f'{j}.{name}' not in p:
                raise ValueError(f'{where}: {j}.{name}: missing')
            ctrl[key].append(_number(f'{where}: {j}.{name}', p[f'{j}.{name}']))
        num, den = p.get(f'{j}.q_num'), p.get(f'{j}.q_den')
        if not all(isinstance(c, list) and 0 < len(c) <= 20 for c in (num, den)):
            raise ValueError(f'{where}: {j}.q_num/q_den: expected lists of at most 20 '
                             'coefficients')
        ctrl['filters'].append((list(num), list(den)))
    return names, ctrl


def _arm_payload(sim, where):
    from flexible_arm_sim.params import load_arm_params
    try:
        return float(load_arm_params(sim.get('arm_config') or None).payload)
    except (OSError, ValueError) as err:
        raise ValueError(f'{where}: simulator arm_config: {err}') from None


def load_run(bag):
    """Return what identification needs of the run recorded in ``bag`` (from its sidecar).

    Returns
    -------
    dict
        ``bag``, ``sidecar`` (path), ``names``, ``controller``
        (:func:`controller_from_parameters`), ``excited`` (joint index), ``period`` [s],
        ``posture`` (tuple [rad], joint order) and ``payload`` [kg].

    Raises
    ------
    ValueError
        One line naming the sidecar and the key: no sidecar, a failed run, no live
        parameters, not exactly one excited joint, a reference that does not hold.
    """
    path = sidecar_path(bag)
    try:
        car = load_sidecar(path)
    except AnalysisError as err:
        raise ValueError(f'{err} (the sidecar run_experiments writes beside the bag)') \
            from None
    if car['status'] != 'ok':
        raise ValueError(f'{path}: status {car["status"]!r}: {car.get("reason")} (a failed run)')
    p = (car.get('live_parameters') or {}).get('start')
    where = f'{path}: live_parameters.start'
    if not isinstance(p, dict):
        raise ValueError(f'{where}: missing (the controller parameters at the start)')
    names, ctrl = controller_from_parameters(p, where)
    excited = [i for i, j in enumerate(names)
               if p.get(f'{j}.excitation.type', 'none') != 'none']
    if len(excited) != 1:
        raise ValueError(f'{where}: exactly one joint must have an excitation.type other than '
                         f"none, got {[names[i] for i in excited] or 'none'}")
    j = names[excited[0]]
    period = _number(f'{where}: {j}.excitation.period', p.get(f'{j}.excitation.period'))
    if period <= 0:
        raise ValueError(f'{where}: {j}.excitation.period: must be > 0, got {period:g}')
    posture = []
    for name in names:
        kind = p.get(f'{name}.reference.type', 'hold')
        if kind != 'hold':
            raise ValueError(f'{where}: {name}.reference.type: {kind!r}: an identification '
                             'run holds the arm (hold)')
        posture.append(_number(f'{where}: {name}.reference.offset',
                               p.get(f'{name}.reference.offset', 0.0)))
    sim = simulator_parameters(car)
    payload = sim.get('payload', -1.0)
    payload = _number(f'{path}: simulator payload', payload)
    if payload < 0:
        payload = _arm_payload(sim, path)
    return {'bag': str(bag), 'sidecar': path, 'names': list(names), 'controller': ctrl,
            'excited': excited[0], 'period': period, 'posture': tuple(posture),
            'payload': payload}


def group_conditions(runs):
    """Return ``[(key, [run of joint 0, run of joint 1, ...])]``, ``key = (payload, posture)``.

    Runs are :func:`load_run` dicts in any order. Every run must have the joints, the
    controller and the multisine period of the first (one line grid); every condition must
    have exactly one run per joint. Conditions are sorted by payload, then posture.
    """
    first = runs[0]
    groups = {}
    for r in runs:
        for key in ('names', 'controller', 'period'):
            if r[key] != first[key]:
                raise ValueError(f'{r["sidecar"]}: {key} differs from that of '
                                 f'{first["sidecar"]} (identify runs of one controller and '
                                 'one multisine period together)')
        key = (r['payload'], tuple(round(q, 9) for q in r['posture']))
        slot = groups.setdefault(key, {})
        if r['excited'] in slot:
            raise ValueError(f'{r["bag"]}: joint {r["names"][r["excited"]]} already excited in '
                             f'{slot[r["excited"]]["bag"]} (the same payload and posture)')
        slot[r['excited']] = r
    out = []
    for key in sorted(groups):
        slot = groups[key]
        missing = [first['names'][i] for i in range(len(first['names'])) if i not in slot]
        if missing:
            raise ValueError(f'condition payload {key[0]:g} kg, posture '
                             f'{[round(q, 6) for q in key[1]]} rad: no run exciting '
                             f'{", ".join(missing)}')
        out.append((key, [slot[i] for i in range(len(first['names']))]))
    return out


def write_sidecar(bag, parameters, simulator=None):
    """Write the sidecar of a run recorded without ``run_experiments`` (the keys read here).

    ``parameters``: the controller's parameters (``live_parameters.start``); ``simulator``:
    the simulator's overrides (``payload``, ...). Used for bags written from the harness.
    """
    import json
    name = os.path.basename(os.path.normpath(str(bag)))
    car = {'format': 'dob_experiment_sidecar/1', 'name': name, 'status': 'ok',
           'run': {'name': name, 'metrics': [], 'simulator': dict(simulator or {})},
           'live_parameters': {'start': dict(parameters)}}
    path = sidecar_path(bag)
    with open(path, 'w', encoding='utf-8') as fh:
        json.dump(car, fh, indent=1)
    return path
