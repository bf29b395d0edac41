# flexible_arm_sim/sim_node.py - ROS 2 node around the eq. (19) dynamics
"""Simulator node of the flexible-joint two-link arm (Yun & Su 2014, eq. (19)).

Topics (relative names; remap as usual):

- publishes ``joint_states`` (``sensor_msgs/JointState``): link angle q [rad], link rate
  [rad/s], measured shaft torque ``K_f (q_M - q)`` [N m] as effort.
- publishes ``motor_states`` (``sensor_msgs/JointState``): motor angle q_M, motor rate, and the
  motor torque applied in the step that led to this state. Same stamp as the ``joint_states``
  message of the same instant (published just before it).
- publishes ``/clock`` (``rosgraph_msgs/Clock``) at every simulation step, and ``~/status``
  (``dob_msgs/SimulatorStatus``) at about 10 Hz wall time.
- subscribes ``effort_command`` (``sensor_msgs/JointState``, names + efforts; its stamp names the
  state it answers) and ``effort_controller/commands`` (``std_msgs/Float64MultiArray`` in joint
  order, the ros2_controllers forward-command convention).
- subscribes ``disturbance_torque`` (``sensor_msgs/JointState``: names + efforts [N m]) for an
  arbitrary external torque added to the parameter profile until the next message.

Timing modes (``timing_mode``): ``realtime`` steps on a wall timer at ``rate_hz``; ``lockstep``
advances one period only when the command answering the last published state arrived (or after
``lockstep_timeout`` wall seconds, counted in ``~/status``), so results do not depend on load.
Every message is stamped with the simulated time ``k / rate_hz``.
"""

import math
import time

from builtin_interfaces.msg import Time
from dob_msgs.msg import SimulatorStatus
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from flexible_arm_sim.commands import array_command, named_command, saturate
from flexible_arm_sim.disturbances import build_profile, spec_from_columns
from flexible_arm_sim.integrators import ArmStepper, DEFAULT_SUBSTEPS
from flexible_arm_sim.model import equilibrium_for_posture, with_payload
from flexible_arm_sim.params import load_arm_params
from flexible_arm_sim.spinning import run_node

__all__ = ['SimNode', 'main']

_STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def _desc(text, read_only=False):
    return ParameterDescriptor(description=text, read_only=read_only)


class SimNode(Node):
    """The simulator node; see the module docstring for topics and timing modes."""

    def __init__(self, **kwargs):
        super().__init__('flexible_arm_sim', **kwargs)
        p = self.declare_parameter
        p('arm_config', '', _desc('arm parameter YAML; empty: the paper arm', True))
        p('rate_hz', 1000.0, _desc('simulation / publication rate [Hz]', True))
        p('substeps', DEFAULT_SUBSTEPS, _desc('RK4 substeps per period', True))
        p('timing_mode', 'realtime', _desc('realtime | lockstep', True))
        p('lockstep_timeout', 1.0, _desc('lockstep: wall seconds to wait for a command', True))
        p('command_timeout', 0.05,
          _desc('simulated seconds without a valid command before the motors get zero torque'))
        p('torque_limit', 3000.0, _desc('motor torque saturation, every joint [N m]', True))
        p('payload', -1.0, _desc('tip payload [kg]; -1: the value of arm_config'))
        p('initial_positions', [0.0, 0.0],
          _desc('start at rest in gravity equilibrium at these link angles [rad]', True))
        p('disturbance.side', 'link', _desc('link | motor: where the profile acts', True))
        p('disturbance.joint', [-1], _desc('joint index (0-based) of each term; -1: none', True))
        p('disturbance.type', ['none'], _desc('none | step | sinusoid per term', True))
        p('disturbance.amplitude', [0.0], _desc('[N m] per term', True))
        p('disturbance.t0', [0.0], _desc('step time [s] per term', True))
        p('disturbance.frequency', [0.0], _desc('sinusoid frequency [rad/s] per term', True))
        p('disturbance.phase', [0.0], _desc('sinusoid phase [rad] per term', True))
        p('max_duration', 0.0, _desc('stop stepping at this simulated time [s]; 0: never', True))
        p('exit_at_end', False, _desc('end the node when max_duration is reached', True))
        p('start_delay', 0.0,
          _desc('lockstep: wall seconds to wait before offering the first state (lets '
                'recorders discover the topics first)', True))

        g = self.get_parameter
        cfg = g('arm_config').value or None
        self.arm = load_arm_params(cfg)
        payload = g('payload').value
        if payload >= 0.0:
            self.arm = with_payload(self.arm, payload)
        self.joint_names = list(self.arm.joint_names)
        n = len(self.joint_names)
        self.rate_hz = float(g('rate_hz').value)
        reasons = []
        if not (math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 100000.0):
            reasons.append(f'rate_hz must be in [1, 100000], got {self.rate_hz}')
        self.mode = g('timing_mode').value
        if self.mode not in ('realtime', 'lockstep'):
            reasons.append(f"timing_mode must be 'realtime' or 'lockstep', got {self.mode!r}")
        self.side = g('disturbance.side').value
        if self.side not in ('link', 'motor'):
            reasons.append(f"disturbance.side must be 'link' or 'motor', got {self.side!r}")
        limit = float(g('torque_limit').value)
        if not (math.isfinite(limit) and limit > 0.0):
            reasons.append(f'torque_limit must be > 0, got {limit}')
        q0 = list(g('initial_positions').value)
        if len(q0) != n or not all(math.isfinite(v) for v in q0):
            reasons.append(f'initial_positions needs {n} finite values, got {q0}')
        self.command_timeout = float(g('command_timeout').value)
        if not self.command_timeout > 0.0:
            reasons.append(f'command_timeout must be > 0, got {self.command_timeout}')
        columns = [g('disturbance.' + k).value for k in
                   ('joint', 'type', 'amplitude', 't0', 'frequency', 'phase')]
        keep = [i for i, j in enumerate(columns[0]) if j >= 0 and columns[1][i] != 'none'] \
            if len(columns[0]) == len(columns[1]) else None
        if keep is None:
            reasons.append('disturbance.joint and disturbance.type differ in length')
            spec = None
        else:
            cols = [[c[i] for i in keep] if len(c) == len(columns[0]) else c for c in columns]
            spec, why = spec_from_columns(n, cols[0], cols[1], cols[2], cols[3], cols[4],
                                          cols[5])
            reasons += [f'disturbance: {r}' for r in why]
        if reasons:
            raise ValueError('invalid simulator parameters: ' + '; '.join(reasons))
        self.profile = build_profile(spec, n)

        self.limits = np.full(n, limit)
        self.period_ns = int(round(1e9 / self.rate_hz))
        self.dt = self.period_ns * 1e-9
        self.substeps = int(g('substeps').value)
        self.stepper = ArmStepper(self.arm, self.substeps)
        self.K_f = self.arm.K_f           # shaft stiffnesses, for the measured shaft torque
        self.max_steps = int(round(g('max_duration').value / self.dt)) \
            if g('max_duration').value > 0.0 else None
        _, self.x = equilibrium_for_posture(self.arm, np.asarray(q0, dtype=float))
        self.k = 0
        self.tau = np.zeros(n)               # command held for the next step (after checks)
        self.tau_applied = np.zeros(n)       # what the motors got in the last step
        self.extra = np.zeros(n)             # disturbance_torque topic
        self.last_command_step = None        # step index at which the last command arrived
        self.answered = False                # lockstep: command for the current state arrived
        self.counters = {'accepted': 0, 'rejected': 0, 'lockstep_timeouts': 0}
        self.last_rejection = ''
        self.timeout_active = False

        self.pub_joint = self.create_publisher(JointState, 'joint_states', _STATE_QOS)
        self.pub_motor = self.create_publisher(JointState, 'motor_states', _STATE_QOS)
        self.pub_clock = self.create_publisher(Clock, '/clock', 10)
        self.pub_status = self.create_publisher(SimulatorStatus, '~/status', 10)
        self.create_subscription(JointState, 'effort_command', self.on_named_command, _STATE_QOS)
        self.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                 self.on_array_command, _STATE_QOS)
        self.create_subscription(JointState, 'disturbance_torque', self.on_disturbance, 10)
        self.add_on_set_parameters_callback(self.on_set_parameters)

        self.msg_joint = JointState(name=self.joint_names)
        self.msg_motor = JointState(name=self.joint_names)
        self.msg_clock = Clock()
        self.status_wall = (time.monotonic(), 0)
        self.create_timer(0.1, self.on_status_timer)
        self.last_publish_wall = time.monotonic()
        if self.mode == 'realtime':
            self.create_timer(self.dt, self.on_step_timer)
        else:
            self.create_timer(0.05, self.on_lockstep_watchdog)
        self.lockstep_timeout = float(self.get_parameter('lockstep_timeout').value)
        self.exit_at_end = bool(self.get_parameter('exit_at_end').value)
        self.finished = Future()
        self.start_wall = time.monotonic() + float(self.get_parameter('start_delay').value)
        if self.mode == 'realtime' or self.start_wall <= time.monotonic():
            self.publish_state()
        self.get_logger().info(
            f'{self.mode} simulation of {n} joints {self.joint_names} at {self.rate_hz:g} Hz, '
            f'{self.substeps} RK4 substeps, payload {self.arm.payload:g} kg, disturbance on '
            f'the {self.side} side')

    # ---- parameters -----------------------------------------------------------------------
    def on_set_parameters(self, params):
        """Validate runtime changes (payload, command_timeout); refuse with a reason."""
        for prm in params:
            if prm.name == 'payload' and not (math.isfinite(prm.value) and
                                              (prm.value >= 0.0 or prm.value == -1.0)):
                return SetParametersResult(successful=False,
                                           reason=f'payload must be >= 0 [kg], got {prm.value}')
            if prm.name == 'command_timeout' and not (math.isfinite(prm.value) and
                                                      prm.value > 0.0):
                return SetParametersResult(
                    successful=False, reason=f'command_timeout must be > 0, got {prm.value}')
        for prm in params:
            if prm.name == 'payload' and prm.value >= 0.0 and hasattr(self, 'stepper'):
                self.arm = with_payload(self.arm, prm.value)
                self.stepper = ArmStepper(self.arm, self.substeps)
                self.get_logger().info(f'payload set to {prm.value:g} kg')
            elif prm.name == 'command_timeout':
                self.command_timeout = float(prm.value)
        return SetParametersResult(successful=True)

    # ---- inputs ---------------------------------------------------------------------------
    def _reject(self, reason):
        self.counters['rejected'] += 1
        self.last_rejection = reason
        self.get_logger().warning(f'command refused: {reason}', throttle_duration_sec=1.0)

    def _accept(self, torques, answers_current):
        self.tau = torques
        self.counters['accepted'] += 1
        self.last_command_step = self.k
        if self.mode == 'lockstep' and answers_current:
            self.advance()

    def on_named_command(self, msg):
        """Take a named effort command (stamp = the state it answers)."""
        torques, reason = named_command(msg.name, msg.effort, self.joint_names)
        if torques is None:
            self._reject(reason)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._accept(torques, stamp == self.k * self.period_ns)

    def on_array_command(self, msg):
        """Take a joint-order effort array (answers the latest published state)."""
        torques, reason = array_command(msg.data, len(self.joint_names))
        if torques is None:
            self._reject(reason)
            return
        self._accept(torques, True)

    def on_disturbance(self, msg):
        """Replace the topic part of the external torque (names + efforts)."""
        torques, reason = named_command(msg.name, msg.effort, self.joint_names)
        if torques is None:
            self.get_logger().warning(f'disturbance_torque refused: {reason}',
                                      throttle_duration_sec=1.0)
            return
        self.extra = torques

    # ---- stepping -------------------------------------------------------------------------
    def advance(self):
        """Simulate one period with the held command, then publish the new state."""
        if self.max_steps is not None and self.k >= self.max_steps:
            if self.exit_at_end and not self.finished.done():
                self.get_logger().info(f'reached max_duration at step {self.k}: ending')
                self.finished.set_result(self.k)
            return
        stale = (self.last_command_step is None or
                 (self.k - self.last_command_step) * self.dt > self.command_timeout)
        if stale != self.timeout_active:
            self.timeout_active = stale
            if stale and self.last_command_step is not None:
                self.get_logger().warning('no valid command for %.3f s: motors get zero torque'
                                          % self.command_timeout)
            elif not stale:
                self.get_logger().info('commands resumed')
        tau = np.zeros_like(self.tau) if stale else self.tau
        tau, _ = saturate(tau, self.limits)
        t = self.k * self.dt
        ext = self.profile.evaluate(t) + self.extra
        if self.side == 'link':
            self.x = self.stepper.step(self.x, tau, self.dt, tau_link=ext)
        else:
            self.x = self.stepper.step(self.x, tau, self.dt, tau_motor=ext)
        self.tau_applied = tau
        self.k += 1
        self.publish_state()

    def publish_state(self):
        """Publish /clock, motor_states and joint_states of the current instant."""
        ns = self.k * self.period_ns
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        n = len(self.joint_names)
        x = self.x
        self.msg_clock.clock = stamp
        self.pub_clock.publish(self.msg_clock)
        m = self.msg_motor
        m.header.stamp = stamp
        m.position = x[2 * n:3 * n].tolist()
        m.velocity = x[3 * n:4 * n].tolist()
        m.effort = self.tau_applied.tolist()
        self.pub_motor.publish(m)
        j = self.msg_joint
        j.header.stamp = stamp
        j.position = x[0:n].tolist()
        j.velocity = x[n:2 * n].tolist()
        j.effort = (self.K_f * (x[2 * n:3 * n] - x[0:n])).tolist()
        self.pub_joint.publish(j)
        self.last_publish_wall = time.monotonic()

    def on_step_timer(self):
        """Real-time mode: one period per wall timer tick."""
        self.advance()

    def on_lockstep_watchdog(self):
        """Lockstep mode: advance (counted) when the answer is late; re-offer the first state."""
        now = time.monotonic()
        waited = now - self.last_publish_wall
        if self.last_command_step is None:
            if now < self.start_wall:
                return
            if waited >= 0.2:
                self.publish_state()      # nobody has answered yet: re-offer, keep time still
            return
        if waited < self.lockstep_timeout:
            return
        if self.max_steps is not None and self.k >= self.max_steps:
            return
        self.counters['lockstep_timeouts'] += 1
        self.get_logger().warning('lockstep: no command within %.3f s (timeouts: %d)'
                                  % (self.lockstep_timeout, self.counters['lockstep_timeouts']),
                                  throttle_duration_sec=1.0)
        self.advance()

    def on_status_timer(self):
        """Publish ~/status with counters and the real-time factor of the last period."""
        now = time.monotonic()
        wall0, k0 = self.status_wall
        self.status_wall = (now, self.k)
        msg = SimulatorStatus()
        ns = self.k * self.period_ns
        msg.header.stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        msg.steps = self.k
        msg.commands_accepted = self.counters['accepted']
        msg.commands_rejected = self.counters['rejected']
        msg.lockstep_timeouts = self.counters['lockstep_timeouts']
        msg.command_timeout_active = self.timeout_active
        msg.lockstep = self.mode == 'lockstep'
        msg.real_time_factor = (self.k - k0) * self.dt / max(now - wall0, 1e-9)
        msg.last_rejection = self.last_rejection
        self.pub_status.publish(msg)


def main(args=None):
    """Run the simulator node until SIGINT/SIGTERM (or the end of max_duration)."""
    run_node(SimNode, args, done=lambda node: node.finished.done())


if __name__ == '__main__':
    main()
