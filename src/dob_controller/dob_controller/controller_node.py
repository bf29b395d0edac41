# dob_controller/controller_node.py - the PD + DOB controller as a ROS 2 node
"""PD + disturbance-observer controller node (Yun & Su 2014, Fig. 2), thin around ControlLaw.

Topics (relative names):

- subscribes ``joint_states`` (``sensor_msgs/JointState``: link angle, link velocity) and
  ``motor_states`` (``sensor_msgs/JointState``: motor angle and velocity, same stamp as the link
  state of the same instant); a cycle runs when both halves of one instant have arrived.
- subscribes ``~/reference`` (names + positions [rad], optional velocities): overrides the
  parameter reference while messages keep arriving (within ``reference_timeout``).
- publishes ``effort_command`` (names + efforts [N m]) stamped as the state it answers, and
  ``~/controller_state`` (``dob_msgs/ControllerState``) while it has a subscriber.

Parameters: the table of :mod:`dob_controller.params`, answered by rclpy's own services through
:mod:`dob_controller.parameter_path`; the cycle takes each accepted update by one reference swap
at its start: filters swapped bumplessly, never half a request.
"""

import copy
import time

from dob_common import params as common
from dob_common.dob import CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY
from dob_common.qfilter import filter_structure
from dob_common.scheduling import make_realtime
from dob_msgs.msg import ControllerState, JointControlState
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from dob_controller import params as P
from dob_controller import validation
from dob_controller.law import (control_law_from_params, FixedReference,
                                reference_position_range, REFERENCE_VELOCITY_LIMIT)
from dob_controller.parameter_path import ParameterPath

__all__ = ['ControllerNode', 'main']

_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# published at the control rate: a reliable sample that reaches a reader late can only be
# re-sent from the publisher's history, 10 ms deep at 1 kHz with depth 10; 1000 samples (1 s)
# let a briefly busy reader (recorder, probe) catch up instead of losing samples.
# Depth plays no part in QoS matching.
_QOS_PUB = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
_WATCHDOG_PERIOD = 0.02     # [s] of the steady clock
_PUBLISHER_CHECK = 50       # watchdog ticks between two counts of the state publishers (1 s)


def _stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


_plain = common.plain
#: rclpy's own read-only parameter (Jazzy's type description service); fixed like ours
_TYPE_DESCRIPTION = 'start_type_description_service'


def _keep(held, ns, msg, size=8):
    """Hold ``msg`` under its stamp ``ns`` in ``held``, dropping the oldest beyond ``size``."""
    held[ns] = msg
    if len(held) > size:
        del held[next(iter(held))]


class ControllerNode(ParameterPath, Node):
    """The DOB controller node; topics and parameters in the module docstring.

    Parameters
    ----------
    node_name : str
        The node's name.
    kwargs
        Passed to :class:`rclpy.node.Node`.
    """

    def __init__(self, node_name='dob_controller', **kwargs):
        super().__init__(node_name, **kwargs)
        head = {s.name: s for s in P.SCHEMA if s.name in ('joints', 'profiles')}
        for name in ('joints', 'profiles'):
            common.declare(self, head[name], fixed_by_node=True)   # dob_common.params
        joints = self._read('joints')
        profiles = self._read('profiles') or []
        reasons = validation.validate_joints(joints)
        if reasons:
            raise ValueError('parameter joints: ' + '; '.join(reasons))
        bad = [p for p in profiles if not P.JOINT_NAME.match(p)] + \
            [p for p in set(profiles) if profiles.count(p) > 1]
        if bad:
            raise ValueError(f'parameter profiles: names must be unique identifiers, got {bad!r}')
        self.joints = list(joints)
        self.profiles = list(profiles)
        self.specs = [s for s in P.expand_schema(self.joints, self.profiles)
                      if s.name not in ('joints', 'profiles')]
        for spec in self.specs:
            common.declare(self, spec, fixed_by_node=True)
        if self.has_parameter(_TYPE_DESCRIPTION):
            # rclpy's descriptor object itself (describe_parameter returns it): writable, and
            # fixed by on_pre_set like every fixed row, so that a dump of this node loads back
            # without a failure (set_descriptor refuses a read-only parameter)
            own = self.describe_parameter(_TYPE_DESCRIPTION)
            own.read_only = False
            own.additional_constraints = common.FIXED_TEXT

        # complete (active profile -> live filters), validate the whole initial set, fail fast
        values = self._values_now()
        completed = validation.complete_request({}, values)
        fill = {k: v for k, v in completed.items() if values.get(k) is None and v is not None}
        if values.get('active_profile'):
            fill.update({k: v for k, v in completed.items()
                         if k.endswith(('.q_num', '.q_den')) and values.get(k) != v})
        values.update(completed)
        reasons = validation.validate_params(values)
        if reasons:
            raise ValueError('invalid parameters: ' + '; '.join(reasons))
        if fill:
            self.set_parameters([Parameter(k, value=list(v)) for k, v in fill.items()])
        try:
            self.law = control_law_from_params(values)
        except (ArithmeticError, np.linalg.LinAlgError) as err:
            raise ValueError(f'invalid parameters: numerically unusable ({err})') from None
        self.dt = 1.0 / float(values['rate_hz'])
        self.active_name = values.get('active_profile') or 'custom'
        self.state_timeout = float(values['state_timeout'])
        self.state_timeout_ns = int(self.state_timeout * 1e9)
        self.start_measured = bool(values['start_from_measured_torque'])
        self.reference_timeout = float(values['reference_timeout'])
        self._values = {'joints': self.joints, 'profiles': self.profiles,
                        **{k: v for k, v in values.items() if k not in ('joints', 'profiles')}}
        if self.has_parameter(_TYPE_DESCRIPTION):
            self._values[_TYPE_DESCRIPTION] = self._read(_TYPE_DESCRIPTION)
        self._known = frozenset(self.list_parameters([], 0).names)    # ours and rclpy's own
        self._fixed = frozenset([s.name for s in P.SCHEMA if s.read_only and '{' not in s.name]
                                + [s.name for s in self.specs if s.read_only]
                                + [_TYPE_DESCRIPTION])
        self._asked = values.get('active_profile') or None
        self._outcome = None                    # (parameters, outcome) from pre-set to post-set
        self._pending = self._applied = None    # changes.Update handed from parameters to cycle
        self._profile_log = [-float('inf'), 0]  # last 'filters now' line [s steady], unsaid
        self.add_pre_set_parameters_callback(self.on_pre_set)
        self.add_on_set_parameters_callback(self.on_set)
        self.add_post_set_parameters_callback(self.on_post_set)

        self.needs_motor = 'motor' in (CHOSEN_PD_VELOCITY, CHOSEN_DOB_VELOCITY)
        self.pub_cmd = self.create_publisher(JointState, 'effort_command', _QOS_PUB)
        self.pub_state = self.create_publisher(ControllerState, '~/controller_state', _QOS_PUB)
        sub = self.create_subscription(JointState, 'joint_states', self.on_joint_state, _QOS)
        self._state_topic = sub.topic_name
        self._ticks = 0
        self.create_subscription(JointState, 'motor_states', self.on_motor_state, _QOS)
        self.create_subscription(JointState, '~/reference', self.on_reference, 10)
        # the watchdog runs on the steady clock: with use_sim_time a dead simulator stops /clock
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(_WATCHDOG_PERIOD, self.on_watchdog, clock=self._steady)

        n = len(self.joints)
        self.cmd = JointState(name=self.joints)
        self.diag = ControllerState()
        self.diag.joints = [JointControlState(name=j) for j in self.joints]
        self.index = None                 # joint_states order -> our order
        self.motor_index = None
        self.joint_names_seen = None      # names of the last state (index maps follow them)
        self.motor_names_seen = None
        self.joint_why = self.motor_why = ''
        # the two halves of an instant, by stamp (a few each: a second publisher's state
        # between the motor and the link half of one instant must not orphan it)
        self.pending_joints, self.motors = {}, {}
        self.t0_ns = None
        self.last_state_ns = None
        self.last_state_wall = None
        self.stopped = False
        self._before_restart = None       # (law, t0, last stamp) until a restart is confirmed
        self._outlier = None
        self._min_step_ns = int(0.5e9 / float(values['rate_hz']))
        self.override = None              # (r, r_dot, wall time) from ~/reference
        self.q_m = np.full(n, np.nan)
        self.qd_m = np.full(n, np.nan)
        self._limits = np.concatenate((np.full(2 * n, P.STATE_POSITION_LIMIT),
                                       np.full(2 * n, P.STATE_VELOCITY_LIMIT)))
        self._ref_lo, self._ref_hi = reference_position_range()
        structures = ', '.join(
            f'{j}: (n,k,q)={filter_structure(values[j + ".q_num"], values[j + ".q_den"])}'
            for j in self.joints)
        self.get_logger().info(
            f'PD + DOB on {n} joints {self.joints}, active profile {self.active_name!r}, '
            f'filters {structures}')
        self._make_realtime(int(values['realtime_priority']))

    def _make_realtime(self, priority):
        """Apply ``realtime_priority`` (after every thread of the node exists)."""
        if priority <= 0:
            return
        count, why = make_realtime(priority)
        if why:
            self.get_logger().warning(f'realtime_priority {priority} refused by the system: '
                                      f'{why}; running on the default scheduler')
        else:
            self.get_logger().info(f'realtime: SCHED_FIFO priority {priority} on {count} '
                                   'threads (control and middleware)')

    # ---- inputs ---------------------------------------------------------------------------
    def _refuse(self, kind, why):
        """Count a refused message; log it throttled (never one line per message)."""
        d = self.diag
        if kind == 'reference':
            d.references_refused += 1
            n = d.references_refused
        else:
            d.states_refused += 1
            n = d.states_refused
        d.last_refusal = f'{kind}: {why}'
        msg = f'{kind} refused ({n} so far): {why}'
        log = self.get_logger()
        # one call site per topic: rclpy throttles per call site
        if kind == 'reference':
            log.warning(msg, throttle_duration_sec=1.0)
        elif kind == 'motor_states':
            log.warning(msg, throttle_duration_sec=1.0)
        else:
            log.warning(msg, throttle_duration_sec=1.0)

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
            self._refuse('motor_states', self.motor_why)
            return
        if len(msg.position) != len(msg.name) or len(msg.velocity) != len(msg.name):
            self._refuse('motor_states', 'position/velocity arrays do not match the names')
            return
        ns = _stamp_ns(msg.header.stamp)
        _keep(self.motors, ns, msg)
        pj = self.pending_joints.pop(ns, None)
        if pj is not None:
            self.cycle(pj, msg)

    def on_joint_state(self, msg):
        """Run one cycle when the motor half of this instant is there (or not needed)."""
        if msg.name != self.joint_names_seen:
            self.index, self.joint_why = self._order(msg.name)
            self.joint_names_seen = list(msg.name)
        if self.index is None:
            self._refuse('joint_states', self.joint_why)
            return
        ns = _stamp_ns(msg.header.stamp)
        m = self.motors.get(ns)
        if not self.needs_motor or m is not None:
            self.cycle(msg, m)
        else:
            _keep(self.pending_joints, ns, msg)

    def on_reference(self, msg):
        """Override the reference from ~/reference (names + positions [+ velocities])."""
        order, why = self._order(msg.name)
        n = len(msg.name)
        if order is None or len(msg.position) != n or len(msg.velocity) not in (0, n):
            self._refuse('reference', why or 'positions (and velocities, if any) must match '
                         'the names')
            return
        r = np.asarray(msg.position, dtype=float)[order]
        rd = (np.asarray(msg.velocity, dtype=float)[order]
              if len(msg.velocity) == n else np.zeros(len(self.joints)))
        if not (np.all((r >= self._ref_lo) & (r <= self._ref_hi))
                and np.all(np.abs(rd) <= REFERENCE_VELOCITY_LIMIT)):
            self._refuse('reference', f'positions must lie in [{self._ref_lo:g}, '
                         f'{self._ref_hi:g}] rad and velocities within '
                         f'+-{REFERENCE_VELOCITY_LIMIT:g} rad/s (finite)')
            return
        self.override = (r, rd, time.monotonic())

    # ---- the cycle ------------------------------------------------------------------------
    def cycle(self, js, ms):
        """Compute and publish one command answering the joint state ``js``."""
        w0 = time.perf_counter()
        ns = _stamp_ns(js.header.stamp)
        upd = self._pending
        if upd is not self._applied and ns >= upd.at_ns:
            self._apply_update(upd)           # parameters change only at a cycle boundary
        last = self.last_state_ns
        if ns == last:
            self.pub_cmd.publish(self.cmd)    # the same state offered again: same answer
            return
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
            self._refuse('joint_states', 'position/velocity arrays too short')
            return
        if not (np.abs(np.concatenate((q, q_m, qd, qd_m))) <= self._limits).all():
            self._refuse('joint_states', 'non-finite or implausible value (|angle| > '
                         f'{P.STATE_POSITION_LIMIT:g} rad or |velocity| > '
                         f'{P.STATE_VELOCITY_LIMIT:g} rad/s)')
            return
        now = time.monotonic()
        held = self._before_restart
        if held is not None:
            # the state after a followed discontinuity decides it: the new stream goes on (a
            # restarted simulator), or the old one does (one outlier state: restored)
            self._before_restart = None
            old_law, old_t0, old_last = held
            continues_new = last < ns <= last + self.state_timeout_ns
            if not continues_new and old_last < ns <= old_last + self.state_timeout_ns:
                self.law, self.t0_ns, self.last_state_ns, last = old_law, old_t0, old_last, \
                    old_last
                self.diag.restarts -= 1
                self._refuse('joint_states', f'the state stamped {self._outlier * 1e-9:.9f} s '
                             'was an outlier (the accepted stream went on): observers restored')
        restart = last is None
        if restart:
            self.t0_ns = ns
            self.diag.state_publishers = self.count_publishers(self._state_topic)
        elif 0 < ns - last < self._min_step_ns:
            self._refuse('joint_states', f'stamp {ns * 1e-9:.9f} s is only {ns - last} ns after '
                         'the accepted state (less than half a control period)')
            return
        elif ns < last or ns - last > self.state_timeout_ns:
            # a stamp discontinuity: followed only once the accepted stream has been silent for
            # state_timeout (a restarted simulator), never while it goes on (a bogus stamp); and
            # undone if the next state continues the old stream
            if now - self.last_state_wall <= self.state_timeout:
                self._refuse('joint_states', f'stamp {ns * 1e-9:.9f} s is '
                             f'{(ns - last) * 1e-9:+.6g} s from the accepted stream (followed '
                             'once that stream has been silent for state_timeout)')
                return
            restart = True
            self._before_restart = (copy.deepcopy(self.law), self.t0_ns, last)
            self._outlier = ns
            self.diag.restarts += 1
            if ns < last:
                self.t0_ns = ns
                self.get_logger().info(f'state stamps went back from {last * 1e-9:.6f} s to '
                                       f'{ns * 1e-9:.6f} s (clock restarted): observers and '
                                       'reference time re-initialised')
            else:
                self.get_logger().info('joint states resumed after a gap: observers '
                                       're-initialised')
        self.last_state_ns = ns
        self.last_state_wall = now
        if self.stopped:
            # the wall-clock watchdog had stopped the commands; the observers are re-initialised
            # only when the stamps say states were missed (above): a lockstep loop that stalled
            # on a loaded machine resumes exactly where it was, so its results do not depend
            # on the load
            self.stopped = False
            self.get_logger().info('joint states resumed: commanding again' + (
                '' if restart else ' (stamps continuous: observers kept)'))
        t = (ns - self.t0_ns) * 1e-9
        law = self.law
        if restart:
            self._start(js, qd if CHOSEN_DOB_VELOCITY == 'link' else qd_m)
        saved_ref = None
        if self.override is not None:
            if time.monotonic() - self.override[2] <= self.reference_timeout:
                saved_ref = law.reference
                law.reference = FixedReference(self.override[0], self.override[1])
            else:
                self.override = None
        try:
            tau, diag = law.update(t, q, qd, q_m, qd_m)
        except ValueError as err:
            self._refuse('joint_states', str(err))
            return
        finally:
            if saved_ref is not None:
                law.reference = saved_ref
        cmd = self.cmd
        cmd.header.stamp = js.header.stamp
        cmd.effort = tau.tolist()
        self.pub_cmd.publish(cmd)
        if not self.pub_state.get_subscription_count():
            return          # nobody records or watches ~/controller_state: not built (cheaper)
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
            hold = np.clip(effort[self.index], -law.dob.d_limit, law.dob.d_limit)
            law.tau_applied = hold.copy()
            law.dob.initialise(omega, hold, hold)

    def on_watchdog(self):
        """Say so when joint states stop (steady clock): no state, no command.

        Once a second it also counts the publishers of ``joint_states``
        (``ControllerState.state_publishers``): more than one is a second source of states.
        """
        self._ticks += 1
        if self._ticks % _PUBLISHER_CHECK == 0:
            count = self.count_publishers(self._state_topic)
            if count > 1 and self.diag.state_publishers <= 1:
                self.get_logger().warning(f'{count} publishers of {self._state_topic}: a second '
                                          'source of joint states')
            self.diag.state_publishers = count
        if self.last_state_wall is None or self.stopped:
            return
        if time.monotonic() - self.last_state_wall > self.state_timeout:
            self.stopped = True
            self.get_logger().warning('no joint states: not commanding until they resume')


def main(args=None):
    """Run the controller node until SIGINT/SIGTERM (the executable is entry_points's)."""
    from dob_controller.entry_points import controller_node
    controller_node(args)


if __name__ == '__main__':
    main()
