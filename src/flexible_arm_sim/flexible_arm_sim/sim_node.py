# flexible_arm_sim/sim_node.py - ROS 2 node around the eq. (19) dynamics
"""Simulator node of a flexible-joint arm (Yun & Su 2014, eq. (19)), any number of joints.

The arm comes from ``arm_config`` (default: the paper's vertical two-link arm); the joint count,
joint names and every per-joint array follow it.

Topics (relative names; remap as usual):

- publishes ``joint_states`` (``sensor_msgs/JointState``): measured link angle q [rad], link
  rate [rad/s] and shaft torque ``K_f (q_M - q)`` [N m] (from the measured angles) as effort.
- publishes ``motor_states`` (``sensor_msgs/JointState``): measured motor angle q_M, motor rate,
  and the motor torque applied in the step that led to this state. Same stamp as the
  ``joint_states`` message of the same instant (published just before it).
- publishes ``/clock`` (``rosgraph_msgs/Clock``) at every simulation step, and ``~/status``
  (``dob_msgs/SimulatorStatus``) at about 10 Hz wall time and at once on a safe-state change.
- subscribes ``effort_command`` (``sensor_msgs/JointState``, names + efforts; its stamp names the
  state it answers) and ``effort_controller/commands`` (``std_msgs/Float64MultiArray`` in joint
  order, the ros2_controllers forward-command convention; answers the current state).
- subscribes ``disturbance_torque`` (``sensor_msgs/JointState``: names + efforts [N m]) for an
  arbitrary external torque added to the parameter profile until the next message.

Parameters: the table :data:`flexible_arm_sim.params.NODE_SCHEMA` (rows of
:mod:`dob_common.params`: declaration with ranges, one validator for start-up and runtime
requests, the README table).

Timing modes (``timing_mode``): ``realtime`` steps on a wall timer at ``rate_hz``; ``lockstep``
advances one period only when the command answering the last published state arrived (or after
``lockstep_timeout`` wall seconds, counted in ``~/status``; at once with the held command to a
refused command's stamp of a state never published), so results do not depend on load.
Every message is stamped with the simulated time ``k / rate_hz``. The stamp rule, the ranges
and the safe state are in the package README.
"""

import time

from builtin_interfaces.msg import Time
from dob_common import params as common
from dob_common.plant.integrators import ArmStepper
from dob_common.plant.model import equilibrium_for_posture, with_payload
from dob_common.signals.disturbance import build_profile, spec_from_columns
from dob_msgs.msg import SimulatorStatus
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from flexible_arm_sim import params as P
from flexible_arm_sim.commands import array_command, check_stamp, named_command, REJECT_KINDS
from flexible_arm_sim.sensing import SensorModel

__all__ = ['SimNode', 'main']

# 1000 commands queued: a flood of invalid ones (benchmarks/bench_flood.py) must not push the
# valid answer out (stale ones are refused by their stamp); 1000 states kept for lagging readers
_CMD_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
_PUB_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
_LOG_PERIOD = 1.0            # [s] wall: at most one warning of each kind per period


def _stamp(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class _Throttle:
    """At most one log line per key and period; counts what it held back."""

    def __init__(self, logger):
        self.logger = logger
        self.last = {}
        self.held = {}

    def warn(self, key, text):
        now = time.monotonic()
        if now - self.last.get(key, -1e9) >= _LOG_PERIOD:
            held = self.held.pop(key, 0)
            more = f' (+{held} more in the last {_LOG_PERIOD:g} s)' if held else ''
            self.logger.warning(text + more)
            self.last[key] = now
        else:
            self.held[key] = self.held.get(key, 0) + 1


class SimNode(Node):
    """The simulator node; see the module docstring for topics and timing modes."""

    def __init__(self, **kwargs):
        super().__init__('flexible_arm_sim', **kwargs)
        for spec in P.NODE_SCHEMA:
            hi = None
            if spec.name == 'payload':
                hi = max(float(self.get_parameter('payload_limit').value), 0.0)
            common.declare(self, spec, hi)
        values = self._values()
        self.arm = P.load_arm_params(values['arm_config'] or None)
        self.joint_names = list(self.arm.joint_names)
        n = len(self.joint_names)
        reasons = P.validate_node_params(values, n)
        if reasons:
            raise ValueError('invalid simulator parameters: ' + '; '.join(reasons))
        cols = P.profile_columns(values)
        spec, why = spec_from_columns(n, *cols)
        if why:
            raise ValueError('invalid simulator parameters: disturbance: ' + '; '.join(why))
        self.profile = build_profile(spec, n)
        self.base_payload = self.arm.payload        # of arm_config: what payload = -1 means
        if values['payload'] >= 0.0:
            self.arm = with_payload(self.arm, values['payload'])
        self.values = values
        self.index = {name: i for i, name in enumerate(self.joint_names)}

        self.rate_hz = float(values['rate_hz'])
        self.mode = values['timing_mode']
        self.side = values['disturbance.side']
        self.torque_limit = float(values['torque_limit'])
        self.disturbance_limit = float(values['disturbance_limit'])
        self.command_timeout = float(values['command_timeout'])
        self.period_ns = int(round(1e9 / self.rate_hz))
        self.dt = self.period_ns * 1e-9
        self.substeps = int(values['substeps'])
        self.stepper = ArmStepper(self.arm, self.substeps)
        self.K_f = self.arm.K_f           # shaft stiffnesses, for the measured shaft torque
        self.max_steps = int(round(values['max_duration'] / self.dt)) \
            if values['max_duration'] > 0.0 else None
        self.sensor = SensorModel.from_params(values)
        posture = np.asarray(values['initial_positions'] or np.zeros(n), float)
        _, self.x = equilibrium_for_posture(self.arm, posture)
        self.k = 0
        self.tau = np.zeros(n)               # command held for the next step (after checks)
        self.tau_applied = np.zeros(n)       # what the motors got in the last step
        self.zero = np.zeros(n)
        self.extra = np.zeros(n)             # disturbance_torque topic
        self.last_command_step = None        # step index at which the last command arrived
        self.last_stamp_ns = None            # stamp of the last accepted named command
        self.skip_armed = False              # lockstep: a future stamp may end the wait
        self.counters = dict.fromkeys(
            ('accepted', 'rejected', 'duplicate', 'dist_accepted', 'dist_rejected',
             'lockstep_timeouts', 'bad_steps') + REJECT_KINDS, 0)
        self.last_rejection = ''
        self.fault = ''
        self.safe = False
        self.timeout_active = False
        self.throttle = _Throttle(self.get_logger())

        self.pub_joint = self.create_publisher(JointState, 'joint_states', _PUB_QOS)
        self.pub_motor = self.create_publisher(JointState, 'motor_states', _PUB_QOS)
        self.pub_clock = self.create_publisher(Clock, '/clock', _PUB_QOS)
        self.pub_status = self.create_publisher(SimulatorStatus, '~/status', 10)
        self.create_subscription(JointState, 'effort_command', self.on_named_command, _CMD_QOS)
        self.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                 self.on_array_command, _CMD_QOS)
        self.create_subscription(JointState, 'disturbance_torque', self.on_disturbance, 10)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)

        self.msg_joint = JointState(name=self.joint_names)
        self.msg_motor = JointState(name=self.joint_names)
        self.msg_clock = Clock()
        self._measure()
        self.status_wall = (time.monotonic(), 0)
        self.create_timer(0.1, self.publish_status)     # about 10 Hz
        self.last_publish_wall = time.monotonic()
        if self.mode == 'realtime':
            self.create_timer(self.dt, self.on_step_timer)
        else:
            self.create_timer(0.05, self.on_lockstep_watchdog)
        self.lockstep_timeout = float(values['lockstep_timeout'])
        self.exit_at_end = bool(values['exit_at_end'])
        self.finished = Future()
        self.start_wall = time.monotonic() + float(values['start_delay'])
        self.started = not values['start_on_trigger']
        if not self.started:
            self.create_service(Trigger, '~/start', self.on_start)
        elif self.mode == 'realtime' or self.start_wall <= time.monotonic():
            self.publish_state()
        sensing = 'exact sensing' if not self.sensor.enabled else (
            f'sensing: resolution link {self.sensor.link_resolution:g} / motor '
            f'{self.sensor.motor_resolution:g} rad, rate noise {self.sensor.velocity_noise_std:g}'
            f' rad/s (seed {self.sensor.seed}), delay {self.sensor.delay_samples} samples')
        self.get_logger().info(
            f'{self.mode} simulation of {n} joint{"s" if n != 1 else ""} {self.joint_names} at '
            f'{self.rate_hz:g} Hz, '
            f'{self.substeps} RK4 substeps, payload {self.arm.payload:g} kg, disturbance on '
            f'the {self.side} side, {sensing}')

    # ---- parameters -----------------------------------------------------------------------
    def _values(self):
        return {s.name: common.read(self, s) for s in P.NODE_SCHEMA}

    def on_set_parameters(self, params):
        """Validate a runtime request merged onto the current values (no side effects)."""
        merged = dict(self.values)
        for prm in params:
            merged[prm.name] = common.plain(prm.value)
        reasons = P.validate_node_params(merged, len(self.joint_names))
        if reasons:
            return SetParametersResult(successful=False, reason='; '.join(reasons))
        return SetParametersResult(successful=True)

    def on_parameters_set(self, params):
        """Apply accepted changes (payload, command_timeout)."""
        for prm in params:
            value = common.plain(prm.value)
            self.values[prm.name] = value
            if prm.name == 'payload':
                self.arm = with_payload(self.arm, self.base_payload if value == -1.0 else value)
                self.stepper = ArmStepper(self.arm, self.substeps)
                self.get_logger().info(f'payload set to {self.arm.payload:g} kg')
            elif prm.name == 'command_timeout':
                self.command_timeout = float(value)

    # ---- inputs ---------------------------------------------------------------------------
    def _reject(self, kind, reason, topic='effort_command'):
        c = self.counters
        c['rejected'] += 1
        c[kind] += 1
        self.last_rejection = f'{topic}: {reason}'
        self.throttle.warn('command', f'command refused ({kind}): {self.last_rejection}')

    def _accept(self, torques, advance, topic='effort_command'):
        if not self.started:            # start_on_trigger: no state has been offered yet
            self._reject('stamp', 'before ~/start: no state has been offered yet', topic)
            return
        self.tau = torques
        self.counters['accepted'] += 1
        self.skip_armed = True
        self.last_command_step = self.k
        if self.safe:
            self.safe = False
            self.get_logger().info('valid command after the safe state: motors resume')
            self.publish_status()
        if advance:
            self.advance()

    def on_named_command(self, msg):
        """Take a named effort command (stamp = the state it answers)."""
        torques, kind, reason = named_command(msg.name, msg.effort, self.joint_names,
                                              self.torque_limit, self.index)
        if torques is None:
            self._reject(kind, reason)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        lockstep = self.mode == 'lockstep'
        if lockstep and stamp == self.last_stamp_ns and stamp < self.k * self.period_ns:
            self.counters['duplicate'] += 1     # a re-offered state answered twice
            return
        why = check_stamp(stamp, self.k, self.period_ns, lockstep, self.last_stamp_ns,
                          int(self.command_timeout * 1e9))
        if why:
            self._reject('stamp', why)
            ahead = stamp - self.k * self.period_ns
            if lockstep and ahead > 0:
                # an answer to a state never published (its commander took a rogue peer's and
                # refuses the states before it): on at once with the held command to the first
                # state at or after it (one period if that is beyond command_timeout). Once per
                # accepted command, and each time for a stamp on the state grid within
                # command_timeout: a commander that took a second rogue state before the real
                # one it skipped to refuses that one too, and would stall the loop
                steps = -(-ahead // self.period_ns)
                within = steps * self.dt <= self.command_timeout
                if self.skip_armed or (within and stamp % self.period_ns == 0):
                    self.skip_armed = False
                    for _ in range(steps if within else 1):
                        self.advance()
            return
        self.last_stamp_ns = stamp
        self._accept(torques, lockstep)

    def on_array_command(self, msg):
        """Take a joint-order effort array (answers the latest published state)."""
        torques, kind, reason = array_command(msg.data, len(self.joint_names), self.torque_limit)
        if torques is None:
            self._reject(kind, reason, 'effort_controller/commands')
            return
        self._accept(torques, self.mode == 'lockstep', 'effort_controller/commands')

    def on_disturbance(self, msg):
        """Replace the topic part of the external torque (names + efforts)."""
        torques, kind, reason = named_command(msg.name, msg.effort, self.joint_names,
                                              self.disturbance_limit, self.index)
        if torques is None:
            self.counters['dist_rejected'] += 1
            self.last_rejection = f'disturbance_torque: {reason}'
            self.throttle.warn('disturbance', f'disturbance_torque refused ({kind}): {reason}')
            return
        self.counters['dist_accepted'] += 1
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
        tau = self.zero if (stale or self.safe) else self.tau
        t = self.k * self.dt
        ext = self.profile.evaluate(t) + self.extra
        if self.side == 'link':
            x = self.stepper.step(self.x, tau, self.dt, tau_link=ext)
        else:
            x = self.stepper.step(self.x, tau, self.dt, tau_motor=ext)
        if float(np.max(np.abs(x))) <= P.STATE_BOUND:      # NaN fails the comparison too
            self.x = x
        else:
            self._state_fault(x, tau, ext)
            tau = self.zero
        self.tau_applied = tau
        self.k += 1
        self._measure()
        self.publish_state()

    def _state_fault(self, x, tau, ext):
        """Refuse a non-finite (or diverged) step: keep the last good state, go safe."""
        self.counters['bad_steps'] += 1
        self.fault = (f'step {self.k} (t = {self.k * self.dt:.6g} s) gave a '
                      f'{"non-finite" if not np.all(np.isfinite(x)) else "diverged"} state '
                      f'(bound {P.STATE_BOUND:g}); motor torque {np.round(tau, 6).tolist()}, '
                      f'external torque {ext.tolist()} N m: state kept, zero motor torque until '
                      f'a valid command')
        self.tau = self.zero
        if not self.safe:
            self.safe = True
            self.get_logger().error('safe state: ' + self.fault)
            self.publish_status()
        else:
            self.throttle.warn('fault', 'still safe: ' + self.fault)

    def _measure(self):
        """Take the published (measured) values of the current state from the sensor model."""
        n = len(self.joint_names)
        x = self.x
        self.meas = self.sensor.measure(x[0:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:4 * n])

    def publish_state(self):
        """Publish motor_states, joint_states and /clock of the current instant.

        In this order: the controller answers joint_states (with the motor half already
        there), so /clock, which it does not need, goes out while it computes.
        """
        stamp = _stamp(self.k * self.period_ns)
        q, qd, q_m, qd_m = self.meas
        m = self.msg_motor
        m.header.stamp = stamp
        m.position = q_m.tolist()
        m.velocity = qd_m.tolist()
        m.effort = self.tau_applied.tolist()
        self.pub_motor.publish(m)
        j = self.msg_joint
        j.header.stamp = stamp
        j.position = q.tolist()
        j.velocity = qd.tolist()
        j.effort = (self.K_f * (q_m - q)).tolist()
        self.pub_joint.publish(j)
        self.msg_clock.clock = stamp
        self.pub_clock.publish(self.msg_clock)
        self.last_publish_wall = time.monotonic()

    def on_start(self, request, response):
        """``~/start`` (start_on_trigger): offer the first state; time runs from now on."""
        if self.started:
            response.success = False
            response.message = 'already started'
            return response
        self.started = True
        self.start_wall = time.monotonic()
        self.last_publish_wall = self.start_wall
        self.publish_state()
        self.get_logger().info('started by ~/start')
        response.success = True
        response.message = f'started: first state offered at step {self.k}'
        return response

    def on_step_timer(self):
        """Real-time mode: one period per wall timer tick."""
        if self.started:
            self.advance()

    def on_lockstep_watchdog(self):
        """Lockstep mode: advance (counted) when the answer is late; re-offer the first state."""
        if not self.started:
            return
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
        self.throttle.warn('lockstep', 'lockstep: no command within %.3f s (timeouts: %d)'
                           % (self.lockstep_timeout, self.counters['lockstep_timeouts']))
        self.advance()

    def publish_status(self):
        """Publish ~/status with the counters and the real-time factor since the last one."""
        now = time.monotonic()
        wall0, k0 = self.status_wall
        self.status_wall = (now, self.k)
        c = self.counters
        msg = SimulatorStatus()
        msg.header.stamp = _stamp(self.k * self.period_ns)
        msg.steps = self.k
        msg.commands_accepted = c['accepted']
        msg.commands_rejected = c['rejected']
        msg.rejected_size = c['size']
        msg.rejected_names = c['names']
        msg.rejected_non_finite = c['non_finite']
        msg.rejected_range = c['range']
        msg.rejected_stamp = c['stamp']
        msg.commands_duplicate = c['duplicate']
        msg.disturbances_accepted = c['dist_accepted']
        msg.disturbances_rejected = c['dist_rejected']
        msg.lockstep_timeouts = c['lockstep_timeouts']
        msg.non_finite_steps = c['bad_steps']
        msg.command_timeout_active = self.timeout_active
        msg.safe_state = self.safe
        msg.lockstep = self.mode == 'lockstep'
        msg.real_time_factor = (self.k - k0) * self.dt / max(now - wall0, 1e-9)
        msg.last_rejection = self.last_rejection
        msg.fault = self.fault
        self.pub_status.publish(msg)


def main(args=None):
    """Run the simulator node until SIGINT/SIGTERM (or the end of max_duration).

    The executable ``sim_node`` is :func:`flexible_arm_sim.entry_points.sim_node`, which
    installs the signal handlers before importing this module.
    """
    from flexible_arm_sim.entry_points import sim_node
    return sim_node(args)


if __name__ == '__main__':
    main()
