# dob_tools/identify/bags.py - identification runs to and from bags (~/controller_state)
"""Read an identification run from a bag, write a simulated run as one (no rclpy for reading).

The controller's ``~/controller_state`` (``dob_msgs/ControllerState``) carries per joint the
measured link angle, motor angle and rates, the total torque and the identification
excitation (``JointControlState.excitation``), i.e. all the estimator needs. Bags are read with
:meth:`dob_tools.bag.reader.Bag.columns`.
"""

import numpy as np

from dob_tools.analysis import CONTROLLER_STATE_TOPIC
from dob_tools.bag.columns import by_name
from dob_tools.bag.reader import BagError, open_bag
from dob_tools.identify.harness import Recording

__all__ = ['read_recording', 'write_recording', 'excited_joint']

_FIELDS = ('position', 'velocity', 'motor_position', 'motor_velocity', 'total_torque',
           'excitation')


def read_recording(bag_dir, topic=CONTROLLER_STATE_TOPIC):
    """Return the :class:`Recording` of one bag (stamps from the message headers, sorted).

    The joints are those of the first message, in its order.

    Raises
    ------
    ValueError
        Not a bag, a damaged bag, no message on ``topic``, messages without the ``excitation``
        field (a controller older than the identification support), or a message that lacks
        one of the joints (one line).
    """
    try:
        cols = open_bag(bag_dir).columns(topic, ['header.stamp.sec', 'header.stamp.nanosec',
                                                 'joints.name']
                                         + [f'joints.{f}' for f in _FIELDS])
    except BagError as err:
        raise ValueError(str(err)) from None
    names = [str(n) for n in cols['joints.name'][0] if n != '']
    series = []
    for f in _FIELDS:
        values, present = by_name(cols['joints.name'], cols[f'joints.{f}'], names)
        if not present.all():
            raise ValueError(f'{bag_dir}: a {topic} message lacks joints of {names}')
        series.append(values)
    stamps = cols['header.stamp.sec'].astype(float) + 1e-9 * cols['header.stamp.nanosec']
    order = np.argsort(stamps, kind='stable')
    t = stamps[order]
    return Recording(tuple(names), t - t[0], *(s[order] for s in series),
                     meta={'bag': str(bag_dir)})


def excited_joint(rec):
    """Return the index of the one joint whose excitation is not zero (ValueError otherwise)."""
    active = [i for i in range(len(rec.names)) if np.any(rec.excitation[:, i] != 0.0)]
    if len(active) != 1:
        raise ValueError(f"{rec.meta.get('bag', 'run')}: exactly one joint must be excited, "
                         f'found {[rec.names[i] for i in active] or "none"}')
    return active[0]


def write_recording(rec, bag_dir, topic=CONTROLLER_STATE_TOPIC, t0_ns=10**9):
    """Write ``rec`` as a rosbag2 MCAP bag of ``ControllerState`` (needs the built dob_msgs)."""
    from dob_msgs.msg import ControllerState, JointControlState
    from rclpy.serialization import serialize_message

    from dob_tools.bag.writer import BagWriter, qos_dict
    writer = BagWriter(bag_dir)
    writer.add_topic(topic, 'dob_msgs/msg/ControllerState', [qos_dict(depth=10)])
    msg = ControllerState()
    msg.joints = [JointControlState(name=n) for n in rec.names]
    for k in range(rec.t.size):
        ns = t0_ns + int(round(rec.t[k] * 1e9))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        msg.state_stamp = msg.header.stamp
        for i, e in enumerate(msg.joints):
            e.position = float(rec.position[k, i])
            e.velocity = float(rec.velocity[k, i])
            e.motor_position = float(rec.motor_position[k, i])
            e.motor_velocity = float(rec.motor_velocity[k, i])
            e.total_torque = float(rec.total_torque[k, i])
            e.excitation = float(rec.excitation[k, i])
        writer.write(topic, serialize_message(msg), ns)
    writer.close()
    return str(bag_dir)
