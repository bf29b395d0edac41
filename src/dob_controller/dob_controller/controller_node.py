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
  every cycle while it has a subscriber (not built otherwise).

Parameters: the table of :mod:`dob_controller.params` (``joints``, gains, nominal model, live
filter ``<joint>.q_num/q_den``, profiles ``profile.<name>.<joint>.q_*``, ``active_profile``,
``dob_enabled``, limits, reference) plus ``state_timeout``. Every change through the parameter
services is completed (a profile switch pulls in its filters), validated as a whole and either
applied atomically - filters swapped bumplessly at the next cycle - or refused with the reasons.
The services are answered by a child process (:mod:`dob_controller.param_process`) that runs
this class's callbacks on a mirror of the parameters and hands the controller the ready
update: no request shares the interpreter with the loop.
"""

import time
import typing

from dob_common import params as common
from dob_common.scheduling import make_realtime
from dob_msgs.msg import ControllerState, JointControlState
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from dob_controller import params as P
from dob_controller.dob import adopt, CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY, prepare
from dob_controller.param_process import ParameterProcess
from dob_controller.param_server import ParameterServer
from dob_controller.qfilter import filter_structure, QFilter

__all__ = ['ControllerNode', 'main']

_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# published at the control rate: a reliable sample that reaches a reader late can only be
# re-sent from the publisher's history, 10 ms deep at 1 kHz with depth 10; 1000 samples (1 s)
# let a briefly busy reader (recorder, probe) catch up instead of losing samples (issue 10).
# Depth plays no part in QoS matching.
_QOS_PUB = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
_WATCHDOG_PERIOD = 0.02     # [s] of the steady clock


def _stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


_plain = common.plain


class _Update(typing.NamedTuple):
    """Everything a cycle needs from the parameters, built off the control thread."""

    kp: np.ndarray
    kd: np.ndarray
    reference: object
    filters: tuple
    j_n: np.ndarray
    b_n: np.ndarray
    dob_enabled: bool
    active: str
    staged: list
    excitation: object        # dob_controller.excitation generator, or None (off)


class ControllerNode(Node):
    """The DOB controller node; topics and parameters in the module docstring.

    The parameter ``parameter_services`` says who answers the node's parameter services:
    ``process`` a process of its own (:mod:`dob_controller.param_process`: no request shares
    the interpreter with the loop), ``thread`` a thread of this process
    (:mod:`dob_controller.param_server`); ``start_parameter_services=True`` gives rclpy's
    own, answered by the node's executor.

    Parameters
    ----------
    node_name : str
        The node's name (the parameter process's mirror has its own).
    kwargs
        Passed to :class:`rclpy.node.Node`.
    """

    #: False in the parameter process's mirror: parameters only, no topics, no loop
    _RUNS_LOOP = True

    def __init__(self, node_name='dob_controller', **kwargs):
        own_services = not kwargs.setdefault('start_parameter_services', False)
        super().__init__(node_name, **kwargs)
        self._node_ready()
        self._server = None
        head = {s.name: s for s in P.SCHEMA if s.name in ('joints', 'profiles')}
        for name in ('joints', 'profiles'):
            common.declare(self, head[name])      # declarations: dob_common.params
        joints = self._read('joints')
        profiles = self._read('profiles') or []
        reasons = P.validate_joints(joints)
        if reasons:
            raise ValueError('parameter joints: ' + '; '.join(reasons))
        bad = [p for p in profiles if not P._JOINT_NAME.match(p)] + \
            [p for p in set(profiles) if profiles.count(p) > 1]
        if bad:
            raise ValueError(f'parameter profiles: names must be unique identifiers, got {bad!r}')
        self.joints = list(joints)
        self.profiles = list(profiles)
        self.specs = [s for s in P.expand_schema(self.joints, self.profiles)
                      if s.name not in ('joints', 'profiles')]
        for spec in self.specs:
            common.declare(self, spec)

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
        try:
            self.law = P.control_law_from_params(values)
        except (ArithmeticError, np.linalg.LinAlgError) as err:
            raise ValueError(f'invalid parameters: numerically unusable ({err})') from None
        self.dt = 1.0 / float(values['rate_hz'])
        self.active_name = values.get('active_profile') or 'custom'
        self.state_timeout = float(values['state_timeout'])
        self.state_timeout_ns = int(self.state_timeout * 1e9)
        self.start_measured = bool(values['start_from_measured_torque'])
        self.reference_timeout = float(values['reference_timeout'])
        self._pending = self._applied = None    # _Update handed from parameters to cycle
        self._depth = 0                         # nesting of parameter requests
        self._dirty = False
        self._asked_active = None
        self._profile_log = [-float('inf'), 0]  # last 'filters now' line [s steady], unsaid
        delegated = own_services and values['parameter_services'] == 'process' and \
            self._RUNS_LOOP
        if not delegated:     # served here: this node validates and applies every request
            self.add_pre_set_parameters_callback(self.on_pre_set)
            self.add_on_set_parameters_callback(self.on_set)
            self.add_post_set_parameters_callback(self.on_post_set)
        if not self._RUNS_LOOP:
            return
        if delegated:
            # before the topics: once a peer sees them, the services are offered too
            self._server = ParameterProcess(self, self._take_update)

        self.needs_motor = 'motor' in (CHOSEN_PD_VELOCITY, CHOSEN_DOB_VELOCITY)
        self.pub_cmd = self.create_publisher(JointState, 'effort_command', _QOS_PUB)
        self.pub_state = self.create_publisher(ControllerState, '~/controller_state', _QOS_PUB)
        self.create_subscription(JointState, 'joint_states', self.on_joint_state, _QOS)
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
        self.pending_joint = None
        self.last_motor = None
        self.t0_ns = None
        self.last_state_ns = None
        self.last_state_wall = None
        self.stopped = False
        self.override = None              # (r, r_dot, wall time) from ~/reference
        self.q_m = np.full(n, np.nan)
        self.qd_m = np.full(n, np.nan)
        self._limits = np.concatenate((np.full(2 * n, P.STATE_POSITION_LIMIT),
                                       np.full(2 * n, P.STATE_VELOCITY_LIMIT)))
        self._ref_lo, self._ref_hi = P.reference_position_range()
        structures = ', '.join(
            f'{j}: (n,k,q)={filter_structure(values[j + ".q_num"], values[j + ".q_den"])}'
            for j in self.joints)
        if own_services and not delegated:
            self._server = ParameterServer(self)
        self.get_logger().info(
            f'PD + DOB on {n} joints {self.joints}, active profile {self.active_name!r}, '
            f'filters {structures}')
        self._make_realtime(int(values['realtime_priority']))

    def _make_realtime(self, priority):
        """Apply ``realtime_priority`` (after every thread of the node exists)."""
        if priority <= 0:
            return
        below = [self._server.thread_id] if self._server is not None else []
        count, why = make_realtime(priority, below=below)
        if why:
            self.get_logger().warning(f'realtime_priority {priority} refused by the system: '
                                      f'{why}; running on the default scheduler')
        else:
            self.get_logger().info(f'realtime: SCHED_FIFO priority {priority} on {count} '
                                   'threads (control and middleware), the thread of parameter '
                                   f'changes one below ({max(1, priority - 1)})')

    def destroy_node(self):
        """Stop the parameter services (thread or process), then destroy the node."""
        if self._server is not None:
            self._server.shutdown()
            self._server = None
        return super().destroy_node()

    # ---- parameters -----------------------------------------------------------------------
    def _read(self, name):
        try:
            return _plain(self.get_parameter(name).value)
        except ParameterUninitializedException:
            return None

    def _values(self):
        """Return ``{name: value}`` of every schema parameter (cached between changes)."""
        cached = getattr(self, '_values_cache', None)
        if cached is None:
            cached = {'joints': self.joints, 'profiles': self.profiles}
            for spec in self.specs:
                cached[spec.name] = self._read(spec.name)
            if getattr(self, '_depth', None) is not None:      # callbacks are registered
                self._values_cache = cached
        return dict(cached)

    def _filter(self, num, den, joint):
        """Return the QFilter of a valid pair (cached: validation finds the poles)."""
        key = (tuple(num), tuple(den))
        cache = self.__dict__.setdefault('_filter_cache', {})
        if key not in cache:
            if len(cache) > 256:
                cache.clear()
            cache[key] = QFilter(num, den, name=joint)
        return cache[key]

    def on_pre_set(self, parameters):
        """Complete a request: a profile switch pulls in the profile's filters.

        Never raises: a request it cannot complete is passed on unchanged (and refused by the
        type check or by :meth:`on_set`).
        """
        try:
            request = {p.name: _plain(p.value) for p in parameters}
            known = {s.name for s in self.specs}
            if not all(name in known for name in request):
                return list(parameters)         # rclpy refuses undeclared names
            completed = P.complete_request(self._values(), request)
            extra = [Parameter(k, value=v) for k, v in completed.items() if k not in request]
            return list(parameters) + extra
        except Exception as err:  # noqa: B902 - a pre-set callback must never raise
            self.get_logger().warning(f'parameter request not completed: {err!r}')
            return list(parameters)

    def on_set(self, parameters):
        """Validate the merged set; refuse the whole request with every reason."""
        try:
            merged = self._values()
            request = {p.name: _plain(p.value) for p in parameters}
            merged.update(request)
            staged = []
            reasons = P.validate_params(merged, request=request, staged=staged)
        except Exception as err:  # noqa: B902 - a callback must never raise
            reasons, staged = [f'request could not be validated: {err!r}'], []
        if reasons:
            reason = '; '.join(reasons)
            self.get_logger().warning(f'parameter change refused: {reason}',
                                      throttle_duration_sec=1.0)
            return SetParametersResult(successful=False, reason=reason)
        touched = [n for n in staged if any(n.startswith(k.rsplit('.', 1)[0] + '.')
                                            for k in request if k.endswith(('q_num', 'q_den')))]
        if touched:
            return SetParametersResult(successful=True, reason='staged, live filter kept until '
                                       'the pair is complete: ' + '; '.join(touched))
        return SetParametersResult(successful=True)

    def on_post_set(self, parameters):
        """Hand the accepted values to the cycle (at once, or at the end of the request)."""
        self._values_cache = None
        try:
            for p in parameters:
                if p.name == 'active_profile' and p.value:
                    self._asked_active = p.value
            if self._depth > 0:
                self._dirty = True
            else:
                self._commit()
        except Exception as err:  # noqa: B902 - a callback must never raise
            self.get_logger().error(f'accepted parameters not applied: {err!r}')

    def begin_request(self):
        """Open a set request (called by the parameter server)."""
        self._depth += 1
        if self._depth == 1:
            self._asked_active = None

    def end_request(self):
        """Close a set request: settle ``active_profile``, make the outcome live."""
        self._depth -= 1
        if self._depth > 0:
            return
        asked, self._asked_active = self._asked_active, None
        if asked and self._read('active_profile') == '' and asked in self.profiles:
            values = self._values()
            if all(P._same(values.get(f'{j}.{part}'), values.get(f'profile.{asked}.{j}.{part}'))
                   for j in self.joints for part in ('q_num', 'q_den')):
                # the request asked for profile `asked` and ended with exactly its filters live
                # (e.g. ros2 param load of a file whose live filters came after active_profile)
                self._depth += 1
                try:
                    self.set_parameters_atomically([Parameter('active_profile', value=asked)])
                finally:
                    self._depth -= 1
        if self._dirty:
            self._dirty = False
            self._commit()

    def _commit(self):
        """Build the cycle's next :class:`_Update` from the parameters (parameter thread)."""
        values = self._values()
        self.state_timeout = float(values['state_timeout'])
        self.state_timeout_ns = int(self.state_timeout * 1e9)
        self.reference_timeout = float(values['reference_timeout'])
        running = self._pending.filters if self._pending is not None else self.law.dob.filters
        filters, staged = [], []
        for i, j in enumerate(self.joints):
            num, den = values[f'{j}.q_num'], values[f'{j}.q_den']
            if P._pair_reasons(num, den, self.dt):
                filters.append(running[i])
                staged.append(j)
            else:
                filters.append(self._filter(num, den, j))
        for prof in self.profiles:
            for j in self.joints:
                stem = f'profile.{prof}.{j}'
                if P._pair_reasons(values[stem + '.q_num'], values[stem + '.q_den'], self.dt):
                    staged.append(stem)
        j_n = P._joint_array(values, 'nominal_inertia')
        b_n = P._joint_array(values, 'nominal_damping')
        plan = prepare(filters, j_n, b_n, self.dt)
        active = values.get('active_profile') or 'custom'
        if staged:
            self.get_logger().warning(f'filters staged (incomplete, not live): {staged}')
        before = self._pending.active if self._pending is not None else self.active_name
        if active != before:
            self._log_profile(active)
        self._hand_over(_Update(P._joint_array(values, 'kp'), P._joint_array(values, 'kd'),
                                P.reference_from_params(values), tuple(filters), j_n, b_n,
                                bool(values['dob_enabled']), active, staged,
                                P.excitation_from_params(values)), plan)

    def _node_ready(self):
        """Run right after ``Node.__init__``, before any declaration (a hook of the mirror)."""

    def _hand_over(self, update, plan):
        """Hand an accepted :class:`_Update` to the cycle (taken at the next cycle)."""
        self._pending = update

    def _take_update(self, update, plan, state_timeout, reference_timeout, forwarded):
        """Take an update the parameter process accepted (its receiving thread).

        ``plan``: the discretised bank, computed there (:func:`dob_controller.dob.adopt`), or
        None (sent before); ``forwarded``: accepted parameters of rclpy's own
        (``use_sim_time``), set here too.
        """
        if plan is not None:
            adopt(*plan)
        self.state_timeout = state_timeout
        self.state_timeout_ns = int(state_timeout * 1e9)
        self.reference_timeout = reference_timeout
        self._pending = update
        if forwarded:
            self.set_parameters(forwarded)

    def _log_profile(self, active):
        """Say which profile is live: at most one line a second, with the changes unsaid.

        Logged here (parameter thread), not where the cycle takes the update, and throttled
        before rclpy is called: an rclpy log call costs 0.3-0.6 ms (it inspects the caller's
        frame), as much as the rest of a swap, and a tool swapping 100 times a second would
        otherwise write 100 lines a second.
        """
        now = time.monotonic()
        last, unsaid = self._profile_log
        if now - last < 1.0:
            self._profile_log[1] = unsaid + 1
            return
        more = f'; {unsaid} more change(s) since the last such line' if unsaid else ''
        self.get_logger().info(f'filters now: profile {active!r} (from the next cycle){more}')
        self._profile_log[:] = [now, 0]

    def _apply_update(self, upd):
        """Take a new :class:`_Update` at a cycle boundary (control thread)."""
        law = self.law
        law.kp, law.kd, law.reference = upd.kp, upd.kd, upd.reference
        law.set_excitation(upd.excitation)
        bank = law.dob
        if (upd.filters != bank.filters or np.any(upd.j_n != bank.j_n)
                or np.any(upd.b_n != bank.b_n)):
            law.request_swap(upd.filters, upd.j_n, upd.b_n)
            self.diag.filter_swaps += 1
        if upd.dob_enabled != law.dob_enabled:
            law.set_dob_enabled(upd.dob_enabled)
        self.active_name = upd.active
        self.diag.staged_filters = upd.staged
        self._applied = upd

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
            self._refuse('joint_states', self.joint_why)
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
        n = len(msg.name)
        if order is None or len(msg.position) != n or len(msg.velocity) not in (0, n):
            self._refuse('reference', why or 'positions (and velocities, if any) must match '
                         'the names')
            return
        r = np.asarray(msg.position, dtype=float)[order]
        rd = (np.asarray(msg.velocity, dtype=float)[order]
              if len(msg.velocity) == n else np.zeros(len(self.joints)))
        if not (np.all((r >= self._ref_lo) & (r <= self._ref_hi))
                and np.all(np.abs(rd) <= P.REFERENCE_VELOCITY_LIMIT)):
            self._refuse('reference', f'positions must lie in [{self._ref_lo:g}, '
                         f'{self._ref_hi:g}] rad and velocities within '
                         f'+-{P.REFERENCE_VELOCITY_LIMIT:g} rad/s (finite)')
            return
        self.override = (r, rd, time.monotonic())

    # ---- the cycle ------------------------------------------------------------------------
    def cycle(self, js, ms):
        """Compute and publish one command answering the joint state ``js``."""
        w0 = time.perf_counter()
        upd = self._pending
        if upd is not self._applied:
            self._apply_update(upd)           # parameters change only at a cycle boundary
        ns = _stamp_ns(js.header.stamp)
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
        restart = last is None
        if restart:
            self.t0_ns = ns
        elif ns < last or ns - last > self.state_timeout_ns:
            # a stamp discontinuity: followed only once the accepted stream has been silent for
            # state_timeout (a restarted simulator), never while it goes on (a bogus stamp)
            if now - self.last_state_wall <= self.state_timeout:
                self._refuse('joint_states', f'stamp {ns * 1e-9:.9f} s is '
                             f'{(ns - last) * 1e-9:+.6g} s from the accepted stream (followed '
                             'once that stream has been silent for state_timeout)')
                return
            restart = True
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
                law.reference = _Fixed(self.override[0], self.override[1])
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
        """Say so when joint states stop (steady clock): no state, no command."""
        if self.last_state_wall is None or self.stopped:
            return
        if time.monotonic() - self.last_state_wall > self.state_timeout:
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
    """Run the controller node until SIGINT/SIGTERM (the executable is entry_points's)."""
    from dob_controller.entry_points import controller_node
    controller_node(args)


if __name__ == '__main__':
    main()
