# dob_controller/controller_node.py - the PD + DOB controller as a ROS 2 node
"""PD + disturbance-observer controller node (Yun & Su 2014, Fig. 2), thin around ControlLaw.

Topics (relative names):

- subscribes ``joint_states`` (``sensor_msgs/JointState``: link angle, link velocity) and
  ``motor_states`` (``sensor_msgs/JointState``: motor angle and velocity, same stamp as the link
  state of the same instant); a cycle runs when both halves of one instant have arrived.
- subscribes ``~/reference`` (``sensor_msgs/JointState``: names + positions [rad], optional
  velocities): overrides the parameter reference generator while messages keep arriving
  (within ``reference_timeout``).
- publishes ``effort_command`` (``sensor_msgs/JointState``: names + efforts [N m]) stamped with
  the stamp of the state it answers, and ``~/controller_state`` (``dob_msgs/ControllerState``)
  every cycle.

Parameters: the table of :mod:`dob_controller.params` (``joints``, gains, nominal model, live
filter ``<joint>.q_num/q_den``, profiles ``profile.<name>.<joint>.q_*``, ``active_profile``,
``dob_enabled``, limits, reference) plus ``state_timeout``. Every change through the parameter
services is completed (a profile switch pulls in its filters), validated as a whole and either
applied atomically - filters swapped bumplessly at the next cycle - or refused with the reasons.
"""

import time

from dob_msgs.msg import ControllerState, JointControlState
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from dob_controller import params as P
from dob_controller.dob import CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY
from dob_controller.qfilter import filter_structure
from dob_controller.spinning import run_node

__all__ = ['ControllerNode', 'main']

_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
_TYPES = {
    P.BOOL: Parameter.Type.BOOL, P.DOUBLE: Parameter.Type.DOUBLE,
    P.STRING: Parameter.Type.STRING, P.STRING_ARRAY: Parameter.Type.STRING_ARRAY,
    P.DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY,
}


def _descriptor(spec):
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.type == P.DOUBLE and spec.lo is not None and spec.hi is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo),
                                                     to_value=float(spec.hi), step=0.0)]
    return d


def _stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class ControllerNode(Node):
    """The DOB controller node; topics and parameters in the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('dob_controller', **kwargs)
        head = {s.name: s for s in P.SCHEMA if s.name in ('joints', 'profiles')}
        for name in ('joints', 'profiles'):
            self.declare_parameter(name, _TYPES[head[name].type], _descriptor(head[name]))
        joints = self._read('joints')
        profiles = self._read('profiles') or []
        reasons = P.validate_joints(joints)
        if reasons:
            raise ValueError('; '.join(reasons))
        self.joints = list(joints)
        self.profiles = list(profiles)
        self.specs = [s for s in P.expand_schema(self.joints, self.profiles)
                      if s.name not in ('joints', 'profiles')]
        for spec in self.specs:
            default = spec.default if spec.default is not None else _TYPES[spec.type]
            self.declare_parameter(spec.name, default, _descriptor(spec))
        self.declare_parameter('state_timeout', 0.1, ParameterDescriptor(
            description='seconds of state stamps missing before the controller stops '
                        'commanding and re-initialises its observers on resumption'))
        self.declare_parameter('start_from_measured_torque', True, ParameterDescriptor(
            description='on the first state (and on resumption) start each observer at the '
                        'measured joint torque (JointState effort), as if that torque had been '
                        'holding the arm still; false or no effort: start at zero',
            read_only=True))
        self.declare_parameter('reference_timeout', 0.5, ParameterDescriptor(
            description='the ~/reference topic overrides the parameter reference for this '
                        'long after each message [s]'))

        # complete (active profile -> live filters), validate the whole initial set, fail fast
        values = self._values()
        completed = P.complete_request({}, values)
        fill = {k: v for k, v in completed.items() if values.get(k) is None and v is not None}
        if values.get('active_profile'):
            fill.update({k: v for k, v in completed.items()
                         if k.endswith(('.q_num', '.q_den')) and values.get(k) != v})
        values.update(completed)
        reasons = P.validate_params(values)
        if reasons:
            raise ValueError('invalid parameters: ' + '; '.join(reasons))
        if fill:
            self.set_parameters([Parameter(k, value=list(v)) for k, v in fill.items()])
        self.law = P.control_law_from_params(values)
        self.active_name = values.get('active_profile') or 'custom'
        self.state_timeout = float(self.get_parameter('state_timeout').value)
        self.start_measured = bool(self.get_parameter('start_from_measured_torque').value)
        self.reference_timeout = float(self.get_parameter('reference_timeout').value)
        self.add_pre_set_parameters_callback(self.on_pre_set)
        self.add_on_set_parameters_callback(self.on_set)
        self.add_post_set_parameters_callback(self.on_post_set)

        self.needs_motor = 'motor' in (CHOSEN_PD_VELOCITY, CHOSEN_DOB_VELOCITY)
        self.pub_cmd = self.create_publisher(JointState, 'effort_command', _QOS)
        self.pub_state = self.create_publisher(ControllerState, '~/controller_state', _QOS)
        self.create_subscription(JointState, 'joint_states', self.on_joint_state, _QOS)
        self.create_subscription(JointState, 'motor_states', self.on_motor_state, _QOS)
        self.create_subscription(JointState, '~/reference', self.on_reference, 10)
        self.create_timer(0.5, self.on_watchdog)

        n = len(self.joints)
        self.cmd = JointState(name=self.joints)
        self.diag = ControllerState()
        self.diag.joints = [JointControlState(name=j) for j in self.joints]
        self.index = None                 # joint_states order -> our order
        self.motor_index = None
        self.joint_names_seen = None      # names of the last state (index maps follow them)
        self.motor_names_seen = None
        self.joint_why = self.motor_why = ''
        self.pending_joint = None
        self.last_motor = None
        self.t0_ns = None
        self.last_state_ns = None
        self.last_state_wall = None
        self.stopped = False
        self.override = None              # (r, r_dot, wall time) from ~/reference
        self.q_m = np.full(n, np.nan)
        self.qd_m = np.full(n, np.nan)
        structures = ', '.join(
            f'{j}: (n,k,q)={filter_structure(values[j + ".q_num"], values[j + ".q_den"])}'
            for j in self.joints)
        self.get_logger().info(
            f'PD + DOB on {n} joints {self.joints}, active profile {self.active_name!r}, '
            f'filters {structures}')

    # ---- parameters -----------------------------------------------------------------------
    def _read(self, name):
        try:
            value = self.get_parameter(name).value
        except ParameterUninitializedException:
            return None
        return list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') \
            else value

    def _values(self):
        out = {'joints': self.joints, 'profiles': self.profiles}
        for spec in self.specs:
            out[spec.name] = self._read(spec.name)
        return out

    def on_pre_set(self, parameters):
        """Complete a request: a profile switch pulls in the profile's filters."""
        request = {p.name: p.value for p in parameters}
        completed = P.complete_request(self._values(), request)
        extra = [Parameter(k, value=list(v) if isinstance(v, (list, tuple)) else v)
                 for k, v in completed.items() if k not in request]
        return list(parameters) + extra

    def on_set(self, parameters):
        """Validate the merged set; refuse the whole request with every reason."""
        merged = self._values()
        for p in parameters:
            value = p.value
            merged[p.name] = list(value) if isinstance(value, (list, tuple)) else value
        reasons = P.validate_params(merged)
        if reasons:
            reason = '; '.join(reasons)
            self.get_logger().warning(f'parameter change refused: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def on_post_set(self, parameters):
        """Apply the accepted values; a new filter is swapped bumplessly at the next cycle."""
        names = {p.name for p in parameters}
        if 'state_timeout' in names:
            self.state_timeout = float(self.get_parameter('state_timeout').value)
        if 'reference_timeout' in names:
            self.reference_timeout = float(self.get_parameter('reference_timeout').value)
        P.apply_params(self.law, self._values())
        if 'active_profile' in names or any(n.endswith(('.q_num', '.q_den')) for n in names):
            self.active_name = self._read('active_profile') or 'custom'
            self.get_logger().info(f'filters now: profile {self.active_name!r}')

    # ---- inputs ---------------------------------------------------------------------------
    def _order(self, names):
        pos = {name: i for i, name in enumerate(names)}
        missing = [j for j in self.joints if j not in pos]
        if missing:
            return None, f'joints {missing} missing from {list(names)}'
        return np.array([pos[j] for j in self.joints]), ''

    def on_motor_state(self, msg):
        """Keep the motor half of an instant; run the cycle if the link half is waiting."""
        if msg.name != self.motor_names_seen:       # (re)map only when the names change
            self.motor_index, self.motor_why = self._order(msg.name)
            self.motor_names_seen = list(msg.name)
        if self.motor_index is None:
            self.get_logger().warning(f'motor_states refused: {self.motor_why}',
                                      throttle_duration_sec=1.0)
            return
        if len(msg.position) != len(msg.name) or len(msg.velocity) != len(msg.name):
            return
        self.last_motor = msg
        pj = self.pending_joint
        if pj is not None and _stamp_ns(pj.header.stamp) == _stamp_ns(msg.header.stamp):
            self.pending_joint = None
            self.cycle(pj, msg)

    def on_joint_state(self, msg):
        """Run one cycle when the motor half of this instant is there (or not needed)."""
        if msg.name != self.joint_names_seen:
            self.index, self.joint_why = self._order(msg.name)
            self.joint_names_seen = list(msg.name)
        if self.index is None:
            self.get_logger().warning(f'joint_states refused: {self.joint_why}',
                                      throttle_duration_sec=1.0)
            return
        m = self.last_motor
        if not self.needs_motor or (
                m is not None and _stamp_ns(m.header.stamp) == _stamp_ns(msg.header.stamp)):
            self.cycle(msg, m)
        else:
            self.pending_joint = msg

    def on_reference(self, msg):
        """Override the reference from ~/reference (names + positions [+ velocities])."""
        order, why = self._order(msg.name)
        if order is None or len(msg.position) != len(msg.name):
            self.get_logger().warning(f'reference refused: {why or "positions missing"}',
                                      throttle_duration_sec=1.0)
            return
        r = np.asarray(msg.position, dtype=float)[order]
        rd = (np.asarray(msg.velocity, dtype=float)[order]
              if len(msg.velocity) == len(msg.name) else np.zeros(len(self.joints)))
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(rd))):
            self.get_logger().warning('reference refused: non-finite value',
                                      throttle_duration_sec=1.0)
            return
        self.override = (r, rd, time.monotonic())

    # ---- the cycle ------------------------------------------------------------------------
    def cycle(self, js, ms):
        """Compute and publish one command answering the joint state ``js``."""
        w0 = time.perf_counter()
        ns = _stamp_ns(js.header.stamp)
        if self.last_state_ns is not None and ns <= self.last_state_ns:
            if ns == self.last_state_ns:
                self.pub_cmd.publish(self.cmd)      # the same state offered again: same answer
            else:
                self.get_logger().warning('state older than the last one refused',
                                          throttle_duration_sec=1.0)
            return
        restart = self.t0_ns is None
        if self.t0_ns is None:
            self.t0_ns = ns
        if self.last_state_ns is not None and (ns - self.last_state_ns) * 1e-9 > \
                self.state_timeout:
            self.get_logger().info('joint states resumed after a gap: observers re-initialised')
            restart = True
        self.last_state_ns = ns
        self.last_state_wall = time.monotonic()
        if self.stopped:
            self.stopped = False
            self.get_logger().info('joint states resumed: commanding again')
            restart = True
        idx = self.index
        try:
            q = np.asarray(js.position, dtype=float)[idx]
            qd = np.asarray(js.velocity, dtype=float)[idx]
            if ms is not None:
                q_m = np.asarray(ms.position, dtype=float)[self.motor_index]
                qd_m = np.asarray(ms.velocity, dtype=float)[self.motor_index]
            else:
                q_m, qd_m = q, qd
        except IndexError:
            self.get_logger().warning('state refused: position/velocity arrays too short',
                                      throttle_duration_sec=1.0)
            return
        t = (ns - self.t0_ns) * 1e-9
        law = self.law
        if restart:
            self._start(js, qd if CHOSEN_DOB_VELOCITY == 'link' else qd_m)
        saved_ref = None
        if self.override is not None:
            if time.monotonic() - self.override[2] <= self.reference_timeout:
                saved_ref = law.reference
                law.reference = _Fixed(self.override[0], self.override[1])
            else:
                self.override = None
        try:
            tau, diag = law.update(t, q, qd, q_m, qd_m)
        except ValueError as err:
            self.get_logger().warning(f'state refused: {err}', throttle_duration_sec=1.0)
            return
        finally:
            if saved_ref is not None:
                law.reference = saved_ref
        cmd = self.cmd
        cmd.header.stamp = js.header.stamp
        cmd.effort = tau.tolist()
        self.pub_cmd.publish(cmd)
        d = self.diag
        d.header.stamp = js.header.stamp
        d.state_stamp = js.header.stamp
        d.active_profile = self.active_name
        d.dob_enabled = law.dob_enabled
        sat = (np.abs(diag.tau_total) >= law.torque_limit) | \
            (np.abs(diag.d_estimate) >= law.dob.d_limit)
        for i, e in enumerate(d.joints):
            e.reference = float(diag.reference[i])
            e.reference_velocity = float(diag.reference_rate[i])
            e.position = float(q[i])
            e.velocity = float(qd[i])
            e.motor_position = float(q_m[i]) if ms is not None else float('nan')
            e.motor_velocity = float(qd_m[i]) if ms is not None else float('nan')
            e.error = float(diag.error[i])
            e.pd_torque = float(diag.tau_pd[i])
            e.disturbance_estimate = float(diag.d_hat[i])
            e.total_torque = float(diag.tau_total[i])
            e.saturated = bool(sat[i])
            e.excitation = 0.0 if diag.excitation is None else float(diag.excitation[i])
        d.compute_time = time.perf_counter() - w0
        self.pub_state.publish(d)

    def _start(self, js, omega):
        """(Re)start the observers at rest: at the measured joint torque, else at zero."""
        law = self.law
        law.reset()
        effort = np.asarray(js.effort, dtype=float)
        if self.start_measured and effort.size == len(js.name) and \
                np.all(np.isfinite(effort[self.index])):
            hold = effort[self.index]
            law.tau_applied = hold.copy()
            law.dob.initialise(omega, hold, hold)

    def on_watchdog(self):
        """Say so when joint states stop: no state, no command."""
        if self.last_state_wall is None or self.stopped:
            return
        if time.monotonic() - self.last_state_wall > max(self.state_timeout, 0.2):
            self.stopped = True
            self.get_logger().warning('no joint states: not commanding until they resume')


class _Fixed:
    """Reference generator returning one value (the ~/reference override)."""

    def __init__(self, r, r_dot):
        self.r, self.r_dot = r, r_dot
        self.n_joints = len(r)

    def evaluate(self, t):
        return self.r, self.r_dot


def main(args=None):
    """Run the controller node until SIGINT/SIGTERM."""
    run_node(ControllerNode, args)


if __name__ == '__main__':
    main()
