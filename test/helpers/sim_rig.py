"""A simulator process and this process as its peer: states in, commands out (sim tests)."""

import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ros_harness import installed_executable, NodeProcess

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
HOLD = [1029.0, 245.0]          # G(q = 0) of the paper arm [N m]: holds it at rest at q = 0


def start_sim(*params):
    """Start ``sim_node`` with the ``-p`` overrides ``params`` (``'name:=value'`` each)."""
    args = [installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args']
    for p in params:
        args += ['-p', p]
    return NodeProcess(args, name='sim')


def stamp_ns(msg):
    """Return the header stamp of ``msg`` in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def spin_until(executor, predicate, timeout):
    """Spin ``executor`` until ``predicate()`` holds or ``timeout`` [s] passes; return it."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return predicate()


class SimProbe:
    """In-process node collecting joint and motor states, publishing effort commands.

    ``on_state``, when set, is called with every joint state as it arrives (a test answers
    lockstep states with it). Test modules add their own topics and services in a subclass.
    """

    def __init__(self, context, name, qos=QOS):
        self.node = rclpy.create_node(name, context=context)
        self.joint, self.motor = [], []
        self.on_state = None
        self.node.create_subscription(JointState, 'joint_states', self._joint, qos)
        self.node.create_subscription(JointState, 'motor_states', self.motor.append, qos)
        self.cmd = self.node.create_publisher(JointState, 'effort_command', qos)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def _joint(self, msg):
        self.joint.append(msg)
        if self.on_state is not None:
            self.on_state(msg)

    def spin_until(self, predicate, timeout):
        """Spin until ``predicate()`` holds or ``timeout`` [s] passes; return it."""
        return spin_until(self.executor, predicate, timeout)

    def spin_for(self, seconds):
        """Spin for ``seconds`` [s] of wall-clock time."""
        self.spin_until(lambda: False, seconds)

    def close(self):
        """Destroy the node."""
        self.node.destroy_node()
