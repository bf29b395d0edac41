# dob_tools/analysis/bags.py - read the controller state of a recorded bag (ROS-free).
"""Read ``/dob_controller/controller_state`` of an experiment's MCAP bag into numpy arrays.

The bags are decoded with the schema they embed (:func:`mcap_ros2.reader.read_ros2_messages`),
so no ROS installation is needed.
"""

import glob
import math
import os

import numpy as np

__all__ = ['CONTROLLER_STATE_TOPIC', 'find_mcap', 'load_controller_state']

CONTROLLER_STATE_TOPIC = '/dob_controller/controller_state'


def find_mcap(bag_dir):
    """Return the MCAP file of a bag directory (``<name>_0.mcap`` preferred).

    Parameters
    ----------
    bag_dir : str
        Bag directory ``<out>/<name>/``.

    Returns
    -------
    str
        Path of the MCAP file.

    Raises
    ------
    FileNotFoundError
        If the directory holds no ``.mcap`` file.
    """
    name = os.path.basename(os.path.normpath(bag_dir))
    first = os.path.join(bag_dir, f'{name}_0.mcap')
    if os.path.isfile(first):
        return first
    files = sorted(glob.glob(os.path.join(bag_dir, '*.mcap')))
    if not files:
        raise FileNotFoundError(f'no .mcap file in {bag_dir}')
    return files[0]


def load_controller_state(bag_dir, topic=CONTROLLER_STATE_TOPIC):
    """Read the controller state of one bag into numpy arrays.

    Parameters
    ----------
    bag_dir : str
        Bag directory holding ``metadata.yaml`` and ``<name>_0.mcap``.
    topic : str, optional
        Topic of ``dob_msgs/msg/ControllerState``.

    Returns
    -------
    dict
        ``t`` (n,) header stamps [s], sorted; ``joints`` names (from the first message);
        ``error``, ``reference``, ``position``, ``d_hat``, ``tau``, ``pd_torque`` dicts of
        joint name -> (n,) arrays ([rad], [N m]; NaN where a message lacks the joint);
        ``active_profile`` (n,) list of str; ``dob_enabled`` (n,) bool array.

    Raises
    ------
    ValueError
        If the bag has no message on ``topic``.
    """
    from mcap_ros2.reader import read_ros2_messages

    fields = {'error': 'error', 'reference': 'reference', 'position': 'position',
              'd_hat': 'disturbance_estimate', 'tau': 'total_torque', 'pd_torque': 'pd_torque'}
    from dob_tools.bag.reader import file_damage
    path = find_mcap(bag_dir)
    damage = file_damage(path)      # BagError: not a regular file, not MCAP
    if damage:
        raise ValueError(f'damaged bag: {damage}')
    stamps, profiles, enabled, rows, joints = [], [], [], [], None
    for item in read_ros2_messages(path, topics=[topic]):
        msg = item.ros_msg
        stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        profiles.append(str(msg.active_profile))
        enabled.append(bool(msg.dob_enabled))
        by_name = {j.name: j for j in msg.joints}
        if joints is None:
            joints = [j.name for j in msg.joints]
        rows.append([[float(getattr(by_name[n], f)) if n in by_name else math.nan
                      for f in fields.values()] for n in joints])
    if not stamps:
        raise ValueError(f'no {topic} message in {bag_dir}')
    order = np.argsort(np.asarray(stamps), kind='stable')
    data = np.asarray(rows, dtype=float)[order]          # (n, joints, fields)
    out = {'t': np.asarray(stamps)[order], 'joints': joints,
           'active_profile': [profiles[i] for i in order],
           'dob_enabled': np.asarray(enabled, dtype=bool)[order]}
    for k, key in enumerate(fields):
        out[key] = {n: data[:, i, k] for i, n in enumerate(joints)}
    return out
