# flexible_arm_sim/commands.py - checks on effort commands before they may reach the plant
"""Effort-command checks of the simulator (no ROS): a bad command never reaches the plant.

Two conventions are accepted: a named command (``sensor_msgs/JointState``: ``name`` and
``effort`` lists, any joint order, every joint exactly once) and a plain array in joint order
(``std_msgs/Float64MultiArray``, the convention of ros2_controllers' forward command
controllers).
"""

import math

import numpy as np

__all__ = ['named_command', 'array_command', 'saturate']


def named_command(names, efforts, joint_names):
    """Return ``(torques, '')`` for a valid named command, else ``(None, reason)``.

    Parameters
    ----------
    names : sequence of str
        Joint names of the command.
    efforts : sequence of float
        Torques [N m], same length as ``names``.
    joint_names : sequence of str
        The plant's joints, in plant order.

    Returns
    -------
    torques : ndarray or None
        Torques in plant order.
    reason : str
        Why the command was refused ('' when accepted).

    Examples
    --------
    >>> named_command(['b', 'a'], [2.0, 1.0], ['a', 'b'])[0].tolist()
    [1.0, 2.0]

    """
    n = len(joint_names)
    if len(names) != len(efforts):
        return None, f'{len(names)} names but {len(efforts)} efforts'
    if len(names) != n:
        return None, f'{len(names)} joints commanded, the plant has {n} ({", ".join(joint_names)})'
    index = {name: i for i, name in enumerate(joint_names)}
    unknown = [name for name in names if name not in index]
    if unknown:
        return None, f'unknown joint name(s) {unknown}; expected {list(joint_names)}'
    if len(set(names)) != len(names):
        return None, f'duplicate joint names in {list(names)}'
    torques = np.empty(n)
    for name, value in zip(names, efforts):
        if not math.isfinite(value):
            return None, f'effort of {name} is {value}'
        torques[index[name]] = value
    return torques, ''


def array_command(values, n_joints):
    """Return ``(torques, '')`` for a valid array command in joint order, else ``(None, reason)``.

    Examples
    --------
    >>> array_command([1.0, float('nan')], 2)[1]
    'data[1] is nan'

    """
    if len(values) != n_joints:
        return None, f'{len(values)} values, the plant has {n_joints} joints'
    torques = np.asarray(values, dtype=float)
    for i, value in enumerate(torques):
        if not math.isfinite(value):
            return None, f'data[{i}] is {value}'
    return torques.copy(), ''


def saturate(torques, limits):
    """Clip ``torques`` to ``[-limits, limits]``; return ``(clipped, any_clipped)``."""
    clipped = np.clip(torques, -limits, limits)
    return clipped, bool(np.any(clipped != torques))
