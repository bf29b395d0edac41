"""A controller process and this process as its arm and parameter client (fault tests)."""

import os
import time

from builtin_interfaces.msg import Time
from dob_msgs.msg import ControllerState
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from ros_harness import installed_executable, NodeProcess, WORKSPACE

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
PAPER_PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')
RATE = 500.0
PERIOD_NS = int(1e9 / RATE)
NAMES = ['joint1', 'joint2']


def controller_argv(params=PAPER_PARAMS, args=(), rate=RATE):
    """Return the command line of a controller at ``rate`` Hz (None: the file's rate)."""
    files = [params] if isinstance(params, str) else list(params)
    argv = [installed_executable('dob_controller', 'controller_node'), '--ros-args']
    for f in files:
        argv += ['--params-file', str(f)]
    return argv + (['-p', f'rate_hz:={rate}'] if rate else []) + list(args)


def stamp(ns):
    """Return a builtin_interfaces/Time of ``ns`` nanoseconds."""
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


class Rig:
    """Controller process + an in-process node that plays the arm and calls the services."""

    def __init__(self, context, params=PAPER_PARAMS, args=(), start=True, rate=RATE):
        self.ctl = NodeProcess(controller_argv(params, args, rate), name='controller') \
            if start else None
        self.node = rclpy.create_node('fault_probe', context=context)
        self.pub_j = self.node.create_publisher(JointState, 'joint_states', QOS)
        self.pub_m = self.node.create_publisher(JointState, 'motor_states', QOS)
        self.pub_ref = self.node.create_publisher(JointState, '/dob_controller/reference', QOS)
        self.answers = []
        self.states = []                # the last 200
        self.states_seen = 0
        self.node.create_subscription(JointState, 'effort_command', self._on_cmd, QOS)
        self.node.create_subscription(ControllerState, '/dob_controller/controller_state',
                                      self._on_state, QOS)
        self.params = AsyncParameterClient(self.node, '/dob_controller')
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.k = 1000

    def _on_cmd(self, msg):
        self.answers.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                             list(msg.effort)))

    def _on_state(self, msg):
        self.states_seen += 1
        self.states.append(msg)
        del self.states[:-200]

    def spin(self, seconds, until=lambda: False):
        """Spin for ``seconds`` or until ``until()``; return ``until()``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            self.executor.spin_once(timeout_sec=0.01)
        return until()

    def wait_ready(self, timeout=30.0):
        """Wait until the controller's services and subscriptions are there."""
        assert self.params.wait_for_services(timeout_sec=timeout), self.ctl.log()
        assert self.spin(timeout, lambda: self.pub_j.get_subscription_count() > 0
                         and self.pub_m.get_subscription_count() > 0), self.ctl.log()

    def publish_state(self, ns, names=NAMES, position=None, velocity=None, effort=None,
                      motor=True, joint=True):
        """Publish the motor and the link half of one instant stamped ``ns``."""
        n = len(names)
        position = [0.0] * n if position is None else position
        velocity = [0.0] * n if velocity is None else velocity
        effort = [1029.0, 245.0][:n] if effort is None else effort
        header = Header(stamp=stamp(ns))
        if motor:
            self.pub_m.publish(JointState(header=header, name=list(names),
                                          position=[0.0] * n, velocity=[0.0] * n))
        if joint:
            self.pub_j.publish(JointState(header=header, name=list(names), position=position,
                                          velocity=velocity, effort=effort))

    def next_ns(self):
        """Advance this arm's clock by one period; return the stamp [ns]."""
        self.k += 1
        return self.k * PERIOD_NS

    def answered(self, ns):
        """Return True when a command stamped ``ns`` came back."""
        return any(a[0] == ns for a in self.answers[-50:])

    def send_good(self, n=20, timeout=30.0):
        """Send ``n`` valid states a period apart; return True if the last one is answered."""
        for _ in range(n):
            ns = self.next_ns()
            self.publish_state(ns)
            self.spin(0.002)
        return self.spin(timeout, lambda: self.answered(ns))

    def call(self, future, timeout=30.0):
        """Spin until ``future`` is done; return its result."""
        assert self.spin(timeout, future.done), self.ctl.log() if self.ctl else ''
        return future.result()

    def set_atomically(self, params):
        return self.call(self.params.set_parameters_atomically(params)).result

    def set_each(self, params):
        """The SetParameters service (ros2 param set / load): one result per parameter."""
        return self.call(self.params.set_parameters(params)).results

    def snapshot(self):
        """Return every parameter of the controller as ``{name: value}``."""
        names = self.call(self.params.list_parameters()).result.names
        values = self.call(self.params.get_parameters(list(names))).values
        return {n: parameter_value_to_python(v) for n, v in zip(names, values)}

    def last_state(self, timeout=60.0):
        """Return a ControllerState newer than the call (after sending good states).

        One state at a time, until its ControllerState comes back: the controller builds
        ``~/controller_state`` only while it has a subscriber, and this node's may be matched
        after the state was answered (a loaded machine).
        """
        deadline = time.monotonic() + timeout
        while True:
            count = self.states_seen
            ns = self.next_ns()
            self.publish_state(ns)
            if self.spin(min(2.0, max(0.0, deadline - time.monotonic())),
                         lambda: self.states_seen > count and any(
                             s.header.stamp == stamp(ns) for s in self.states[-20:])):
                return self.states[-1]
            assert time.monotonic() < deadline, self.ctl.log() if self.ctl else ''

    def close(self):
        self.node.destroy_node()
