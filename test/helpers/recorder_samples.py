"""Deterministic messages the recorder tests publish: JointState, Clock, every dob_msgs type.

``TOPICS`` maps a topic to (message class, maker(i)); every dob_msgs type is on one topic.
"""

import math

from builtin_interfaces.msg import Time
from dob_msgs.msg import JointControlState
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from helpers.msg_samples import SAMPLES

__all__ = ['clock', 'joint_control_state', 'joint_state', 'TOPICS']


def joint_state(i):
    """Return JointState number ``i`` (7 joints, known values; ``frame_id`` = ``str(i)``)."""
    msg = JointState()
    msg.header.stamp = Time(sec=1000 + i, nanosec=(123_456_789 * (i + 1)) % 10**9)
    msg.header.frame_id = str(i)
    msg.name = [f'joint{j + 1}' for j in range(7)]
    msg.position = [0.001 * i + 0.1 * j for j in range(7)]
    msg.velocity = [-0.5 * i + j for j in range(7)]
    msg.effort = [math.pi * (j - 3) + i for j in range(7)]
    return msg


def joint_control_state(i):
    """Return JointControlState number ``i`` (a NaN motor velocity on odd ``i``)."""
    msg = JointControlState()
    msg.name = f'joint{i % 7 + 1}'
    (msg.reference, msg.reference_velocity, msg.position, msg.velocity, msg.motor_position,
     msg.motor_velocity, msg.error, msg.pd_torque, msg.disturbance_estimate,
     msg.total_torque) = [i + 0.125 * k for k in range(10)]
    msg.motor_velocity = math.nan if i % 2 else msg.motor_velocity
    msg.saturated = bool(i % 3 == 0)
    return msg


def clock(i):
    """Return Clock number ``i`` (``i`` ms of simulated time)."""
    return Clock(clock=Time(sec=i // 1000, nanosec=(i % 1000) * 1_000_000))


TOPICS = {
    '/clock': (Clock, clock),
    '/joint_states': (JointState, joint_state),
    '/joint_control_state': (JointControlState, joint_control_state),
    '/controller_state': SAMPLES['ControllerState'],
    '/qfilter': SAMPLES['QFilter'],
    '/simulator_status': SAMPLES['SimulatorStatus'],
}
