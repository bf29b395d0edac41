# flexible_arm_sim/command_echo.py - trivial open-loop commander for tests and benchmarks
"""Answer every ``joint_states`` message with an open-loop effort command.

The command is a function of the answered state's stamp only,
``effort_i = offset_i + amplitude_i sin(frequency t)``, so a lockstep run with this commander
is a fixed open-loop command sequence. Published on ``effort_command`` (``sensor_msgs/
JointState``, stamped with the state it answers) or, with ``convention:=array``, on
``effort_controller/commands`` (``std_msgs/Float64MultiArray``).
"""

import math

from dob_common import params as common
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


__all__ = ['SCHEMA', 'CommandEcho', 'main']

_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

#: The commander's parameters (:mod:`dob_common.params` rows, fixed at start-up); per-joint
#: arrays repeat their last entry for further joints.
SCHEMA = (
    common.Spec('offset', common.DOUBLE_ARRAY, [0.0], 'effort offset per joint [N m]',
                read_only=True),
    common.Spec('amplitude', common.DOUBLE_ARRAY, [0.0], 'sine amplitude per joint [N m]',
                read_only=True),
    common.Spec('frequency', common.DOUBLE, 1.0, 'sine frequency [rad/s]', read_only=True),
    common.Spec('convention', common.STRING, 'named', 'named: sensor_msgs/JointState on '
                'effort_command; array: std_msgs/Float64MultiArray on '
                'effort_controller/commands', read_only=True, choices=('named', 'array')),
)


class CommandEcho(Node):
    """Open-loop commander: one command per received joint state."""

    def __init__(self, **kwargs):
        super().__init__('command_echo', **kwargs)
        values = {}
        for spec in SCHEMA:
            common.declare(self, spec)
            values[spec.name] = common.read(self, spec)
        reasons = common.check_rows(SCHEMA, values)
        for key in ('offset', 'amplitude'):
            if not values[key]:
                reasons.append(f'{key} must not be empty')
        if reasons:
            raise ValueError('invalid parameters: ' + '; '.join(reasons))
        self.offset, self.amplitude = values['offset'], values['amplitude']
        self.frequency, self.convention = values['frequency'], values['convention']
        self.count = 0
        if self.convention == 'array':
            self.pub = self.create_publisher(Float64MultiArray, 'effort_controller/commands',
                                             _QOS)
        else:
            self.pub = self.create_publisher(JointState, 'effort_command', _QOS)
        self.cmd = JointState()
        self.create_subscription(JointState, 'joint_states', self.on_joint_state, _QOS)

    def _value(self, seq, i):
        return seq[i] if i < len(seq) else seq[-1]

    def on_joint_state(self, msg):
        """Answer the state with the open-loop command of its stamp."""
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        s = math.sin(self.frequency * t)
        efforts = [self._value(self.offset, i) + self._value(self.amplitude, i) * s
                   for i in range(len(msg.name))]
        if self.convention == 'array':
            self.pub.publish(Float64MultiArray(data=efforts))
        else:
            cmd = self.cmd
            cmd.header.stamp = msg.header.stamp
            cmd.name = msg.name
            cmd.effort = efforts
            self.pub.publish(cmd)
        self.count += 1


def main(args=None):
    """Run the commander until SIGINT/SIGTERM (the executable is entry_points's)."""
    from flexible_arm_sim.entry_points import command_echo
    return command_echo(args)


if __name__ == '__main__':
    main()
