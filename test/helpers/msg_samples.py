"""Deterministic sample messages of every dob_msgs type (shared by publisher and test)."""

import math

from builtin_interfaces.msg import Time
from dob_msgs.msg import ControllerState, JointControlState, QFilter, SimulatorStatus

__all__ = ['SAMPLES', 'as_dict']


def _controller_state(i):
    msg = ControllerState()
    msg.header.stamp = Time(sec=12 + i, nanosec=345_678_901)
    msg.header.frame_id = f'frame_{i}'
    msg.state_stamp = Time(sec=12 + i, nanosec=344_678_901)
    msg.active_profile = 'optimal' if i % 2 else 'binomial'
    msg.dob_enabled = bool(i % 2)
    msg.compute_time = 1.25e-5 * (i + 1)
    joints = []
    for j in range(7):      # a 7-joint arm: nothing is sized for two joints
        js = JointControlState()
        js.name = f'joint{j + 1}'
        base = 0.1 * (j + 1) + i
        (js.reference, js.reference_velocity, js.position, js.velocity, js.motor_position,
         js.motor_velocity, js.error, js.pd_torque, js.disturbance_estimate,
         js.total_torque) = [base + 0.01 * k for k in range(10)]
        js.motor_velocity = math.nan if j == 6 else js.motor_velocity
        js.saturated = j == 3
        joints.append(js)
    msg.joints = joints
    return msg


def _qfilter(i):
    msg = QFilter()
    msg.profile = 'optimal'
    msg.joint = f'joint{i + 1}'
    msg.numerator = [8.2, 28.8476, 48.2734 + i]
    msg.denominator = [1.0, 8.2, 28.8476, 48.2734 + i]
    msg.order = 3
    msg.relative_order = 1
    msg.internal_model_order = 2
    msg.cutoff = math.nan
    msg.gamma = 0.123456789 + i
    msg.summary = f'H-inf optimal (n=3, k=1, q=2) #{i}'
    return msg


def _simulator_status(i):
    msg = SimulatorStatus()
    msg.header.stamp = Time(sec=i, nanosec=1)
    msg.steps = 2**40 + i
    msg.commands_accepted = 1000 + i
    msg.commands_rejected = 3 + i
    msg.lockstep_timeouts = i
    msg.command_timeout_active = bool(i % 2)
    msg.lockstep = True
    msg.real_time_factor = 2.5 + i
    msg.last_rejection = 'effort[1] is NaN'
    return msg


SAMPLES = {
    'ControllerState': (ControllerState, _controller_state),
    'QFilter': (QFilter, _qfilter),
    'SimulatorStatus': (SimulatorStatus, _simulator_status),
}


def as_dict(msg):
    """Return a message as nested plain data (NaN kept as the string 'nan' for comparison)."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return {name: as_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == 'array':
        return [as_dict(v) for v in msg]
    if isinstance(msg, float) and math.isnan(msg):
        return 'nan'
    return msg
