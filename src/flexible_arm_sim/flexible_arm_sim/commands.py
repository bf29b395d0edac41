# flexible_arm_sim/commands.py - checks on effort commands before they may reach the plant
"""Input checks of the simulator (no ROS): a bad command never reaches the plant.

Two conventions are accepted: a named command (``sensor_msgs/JointState``: ``name`` and
``effort`` lists, any joint order, every joint exactly once) and a plain array in joint order
(``std_msgs/Float64MultiArray``, the convention of ros2_controllers' forward command
controllers). Every value must be finite and within ``[-limit, limit]`` (the matching
parameter: ``torque_limit`` for commands, ``disturbance_limit`` for ``disturbance_torque``).

Each check returns ``(torques, '', '')`` or ``(None, kind, reason)``; ``kind`` is one of
:data:`REJECT_KINDS` (the per-reason counters of ``~/status``), ``reason`` a sentence for
people. :func:`check_stamp` is the stamp rule of the two timing modes.
"""

import math

import numpy as np

__all__ = ['REJECT_KINDS', 'named_command', 'array_command', 'check_stamp', 'saturate']

REJECT_KINDS = ('size', 'names', 'non_finite', 'range', 'stamp')


def _values(efforts, n, limit, label):
    torques = np.asarray(efforts, dtype=float)
    if torques.shape != (n,):
        return None, 'size', f'{torques.size} values, the plant has {n} joints'
    peak = float(np.max(np.abs(torques))) if n else 0.0
    if peak <= limit:                         # the fast path: one reduction, NaN fails here
        return torques, '', ''
    for i, value in enumerate(torques):
        if not math.isfinite(value):
            return None, 'non_finite', f'{label(i)} is {value}'
    i = int(np.argmax(np.abs(torques)))
    return None, 'range', (f'{label(i)} = {torques[i]:g} N m outside [-{limit:g}, {limit:g}] '
                           f'N m')


def named_command(names, efforts, joint_names, limit=math.inf, index=None):
    """Return ``(torques, '', '')`` for a valid named command, else ``(None, kind, reason)``.

    Parameters
    ----------
    names : sequence of str
        Joint names of the command.
    efforts : sequence of float
        Torques [N m], same length as ``names``.
    joint_names : sequence of str
        The plant's joints, in plant order.
    limit : float
        Largest allowed ``|effort|`` [N m].
    index : dict, optional
        ``{name: plant index}`` of ``joint_names`` (pass it to save building it per call).

    Returns
    -------
    torques : ndarray or None
        Torques in plant order.
    kind : str
        '' when accepted, else one of :data:`REJECT_KINDS`.
    reason : str
        Why the command was refused ('' when accepted).

    Examples
    --------
    >>> named_command(['b', 'a'], [2.0, 1.0], ['a', 'b'])[0].tolist()
    [1.0, 2.0]

    """
    n = len(joint_names)
    if len(names) != len(efforts):
        return None, 'size', f'{len(names)} names but {len(efforts)} efforts'
    if len(names) != n:
        return None, 'size', (f'{len(names)} joints commanded, the plant has {n} '
                              f'({", ".join(joint_names)})')
    if index is None:
        index = {name: i for i, name in enumerate(joint_names)}
    if list(names) == list(joint_names):
        order = None
    else:
        unknown = [name for name in names if name not in index]
        if unknown:
            return None, 'names', f'unknown joint name(s) {unknown}; expected {list(joint_names)}'
        if len(set(names)) != len(names):
            return None, 'names', f'duplicate joint names in {list(names)}'
        order = [index[name] for name in names]
    torques, kind, why = _values(efforts, n, limit, lambda i: f'effort of {names[i]}')
    if torques is None:
        return None, kind, why
    if order is not None:
        out = np.empty(n)
        out[order] = torques
        torques = out
    return torques, '', ''


def array_command(values, n_joints, limit=math.inf):
    """Return ``(torques, '', '')`` for a valid joint-order array, else ``(None, kind, reason)``.

    Examples
    --------
    >>> array_command([1.0, float('nan')], 2)[2]
    'data[1] is nan'

    """
    if len(values) != n_joints:
        return None, 'size', f'{len(values)} values, the plant has {n_joints} joints'
    torques, kind, why = _values(values, n_joints, limit, lambda i: f'data[{i}]')
    if torques is None:
        return None, kind, why
    return torques.copy(), '', ''


def check_stamp(stamp_ns, k, period_ns, lockstep, last_stamp_ns, max_age_ns):
    """Return '' when a command stamp answers the simulator's current state, else the reason.

    Parameters
    ----------
    stamp_ns : int
        The command's stamp [ns]: the stamp of the state it answers.
    k : int
        Index of the current (latest published) state; its stamp is ``k period_ns``.
    period_ns : int
        Simulation period [ns].
    lockstep : bool
        Lockstep: only the current state may be answered. Realtime: the current state or an
        earlier one not older than ``max_age_ns``, never older than the last accepted one.
    last_stamp_ns : int or None
        Stamp of the last accepted command (realtime: commands never go back in time).
    max_age_ns : int
        Realtime: oldest accepted age [ns] (the command timeout).

    Returns
    -------
    str

    Examples
    --------
    >>> check_stamp(2_000_000, 2, 1_000_000, True, None, 50_000_000)
    ''
    >>> check_stamp(1_000_000, 2, 1_000_000, True, None, 50_000_000)[:20]
    'stamp 0.001 s answer'

    """
    now = k * period_ns
    if stamp_ns == now:
        return ''
    if stamp_ns > now:
        return (f'stamp {stamp_ns * 1e-9:.9g} s is in the future of the current state '
                f'({now * 1e-9:.9g} s)')
    if lockstep:
        return (f'stamp {stamp_ns * 1e-9:.9g} s answers an earlier state, not the current one '
                f'({now * 1e-9:.9g} s)')
    if stamp_ns % period_ns:
        return f'stamp {stamp_ns * 1e-9:.9g} s names no published state (period {period_ns} ns)'
    if now - stamp_ns > max_age_ns:
        return (f'stamp {stamp_ns * 1e-9:.9g} s is older than command_timeout before the '
                f'current state ({now * 1e-9:.9g} s)')
    if last_stamp_ns is not None and stamp_ns < last_stamp_ns:
        return (f'stamp {stamp_ns * 1e-9:.9g} s is older than the last accepted command '
                f'({last_stamp_ns * 1e-9:.9g} s)')
    return ''


def saturate(torques, limits):
    """Clip ``torques`` to ``[-limits, limits]``; return ``(clipped, any_clipped)``."""
    clipped = np.clip(torques, -limits, limits)
    return clipped, bool(np.any(clipped != torques))
