"""Fault and bad-input suite of the simulator, against the real process over DDS.

Every bad input - start-up parameters (``--ros-args -p``), runtime requests through the
parameter services (any type), and every subscribed topic (values, sizes, names, stamps, rates,
non-finite, huge) - must be refused with its reason while the state stays unchanged (read back
through the parameter services or the status topic and the published states) and the node stays
alive. Fault tests: the commander killed -> the simulator goes safe within its command timeout
(observed in simulated time); a step that would give a non-finite state -> the last good state is
kept, the motors get zero torque, the status says why, and valid input recovers it.

Counts (inputs tried / refused / crashes) are the lengths of the case tables below: every case
is one bad input, every one must be refused, a crash fails the test.
"""

import math
import subprocess
import time

from dob_msgs.msg import SimulatorStatus
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from helpers.sim_rig import HOLD, QOS, SimProbe, start_sim, stamp_ns as ns
from ros_harness import installed_executable, NodeProcess, ros_env

pytestmark = pytest.mark.ros

NAMES = ['joint1', 'joint2']
NODE = '/flexible_arm_sim'


def value_msg(value):
    """Return a ParameterValue of whatever Python type ``value`` has (any type on purpose)."""
    v = ParameterValue()
    if isinstance(value, bool):
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        v.type, v.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, bytes):
        v.type, v.byte_array_value = ParameterType.PARAMETER_BYTE_ARRAY, [bytes([b])
                                                                          for b in value]
    elif all(isinstance(x, str) for x in value):
        v.type, v.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, list(value)
    elif all(isinstance(x, bool) for x in value):
        v.type, v.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, list(value)
    elif all(isinstance(x, int) for x in value):
        v.type, v.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, list(value)
    else:
        v.type, v.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, list(value)
    return v


def plain(v):
    """Python value of a ParameterValue (the ones the simulator declares)."""
    return {ParameterType.PARAMETER_DOUBLE: lambda: v.double_value,
            ParameterType.PARAMETER_INTEGER: lambda: v.integer_value,
            ParameterType.PARAMETER_BOOL: lambda: v.bool_value,
            ParameterType.PARAMETER_STRING: lambda: v.string_value,
            ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value)}[v.type]()


class Probe(SimProbe):
    """In-process peer: states and status in, commands, disturbances, parameter requests out."""

    def __init__(self, context):
        super().__init__(context, 'fault_probe')
        self.status = []
        self.node.create_subscription(SimulatorStatus, NODE + '/status', self.status.append, 100)
        self.arr = self.node.create_publisher(Float64MultiArray, 'effort_controller/commands',
                                              QOS)
        self.dist = self.node.create_publisher(JointState, 'disturbance_torque', QOS)
        self.set_cli = self.node.create_client(SetParameters, NODE + '/set_parameters')
        self.atomic_cli = self.node.create_client(SetParametersAtomically,
                                                  NODE + '/set_parameters_atomically')
        self.get_cli = self.node.create_client(GetParameters, NODE + '/get_parameters')

    def call(self, client, request, timeout=30.0):
        assert client.wait_for_service(timeout_sec=timeout), 'parameter service not found'
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), 'no answer from the simulator'
        return future.result()

    def set(self, name, value):
        """One SetParameters request (as `ros2 param set`); return the result."""
        req = SetParameters.Request(parameters=[ParameterMsg(name=name, value=value_msg(value))])
        return self.call(self.set_cli, req).results[0]

    def set_atomically(self, pairs):
        req = SetParametersAtomically.Request(parameters=[
            ParameterMsg(name=n, value=value_msg(v)) for n, v in pairs])
        return self.call(self.atomic_cli, req).result

    def get(self, *names):
        res = self.call(self.get_cli, GetParameters.Request(names=list(names)))
        return [plain(v) for v in res.values]

    def command(self, names, efforts, stamp_ns=None):
        msg = JointState(name=list(names), effort=[float(e) for e in efforts])
        if stamp_ns is not None:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 10**9)
        self.cmd.publish(msg)

    def fresh_status(self, predicate=lambda s: True, timeout=10.0):
        """Wait for a status report newer than now that satisfies ``predicate``."""
        n = len(self.status)
        assert self.spin_until(lambda: len(self.status) > n and predicate(self.status[-1]),
                               timeout), self.status[-1:] or 'no status'
        return self.status[-1]


@pytest.fixture
def probe(rclpy_context):
    p = Probe(rclpy_context)
    yield p
    p.close()


def _lockstep(probe, *extra):
    sim = start_sim('timing_mode:=lockstep', 'lockstep_timeout:=60.0', *extra)
    assert probe.spin_until(lambda: probe.joint and probe.status, 30.0), sim.log()
    assert probe.spin_until(lambda: probe.cmd.get_subscription_count() > 0 and
                            probe.arr.get_subscription_count() > 0 and
                            probe.dist.get_subscription_count() > 0, 20.0)
    return sim


def _advance(probe, steps, efforts=HOLD):
    """Answer ``steps`` states with ``efforts`` (stamped); return the latest state."""
    for _ in range(steps):
        k0 = ns(probe.joint[-1])
        probe.command(NAMES, efforts, k0)
        assert probe.spin_until(lambda: ns(probe.joint[-1]) > k0, 20.0)
    probe.spin_for(0.1)
    return probe.joint[-1]


def _snapshot(msg):
    return ns(msg), list(msg.position), list(msg.velocity), list(msg.effort)


# ---- start-up parameters: one line naming the parameter, status 2 ------------------------------

STARTUP_CASES = [
    ('payload:=-5.0', 'payload'),                     # started fine before (runtime refused it)
    ('payload:=1e30', 'payload'),                     # turned the state into NaN before
    ('payload:=150.0', 'Max: 100.0'),                 # above the read-only payload_limit
    ('lockstep_timeout:=-1.0', 'lockstep_timeout'),   # started fine before
    ('command_timeout:=nan', 'command_timeout'),
    ('rate_hz:=abc', 'rate_hz'),                      # string for a double
    ('substeps:=2.5', 'substeps'),                    # double for an integer
    ('initial_positions:=[0.0]', 'initial_positions'),  # wrong size
    ('disturbance.amplitude:=[1e300]', 'disturbance'),  # huge
    ('timing_mode:=fast', 'timing_mode'),             # not a choice
    ('arm_config:=/nonexistent/arm.yaml', '/nonexistent/arm.yaml'),
    ('sensing.delay_samples:=-1', 'sensing.delay_samples'),
]


@pytest.mark.parametrize('arg, name', STARTUP_CASES)
def test_start_up_parameter_is_refused_in_one_line(arg, name):
    res = subprocess.run([installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                          '-p', arg], env=ros_env(), capture_output=True, text=True,
                         timeout=120)
    out = (res.stdout + res.stderr).strip()
    assert res.returncode == 2, out
    assert len(out.splitlines()) == 1 and name in out and 'Traceback' not in out, out


# ---- runtime parameter requests: a reason, the old value, the node alive -----------------------

RUNTIME_CASES = [
    ('payload', -5.0, 'payload'),
    ('payload', -0.5, 'must be -1 or in'),
    ('payload', 1e30, 'out of range'),
    ('payload', 150.0, 'Max: 100.0'),                 # the descriptor's top: payload_limit
    ('payload', math.nan, 'out of range'),
    ('payload', math.inf, 'out of range'),
    ('payload', 'heavy', 'type'),                      # string where a double is expected
    ('payload', [1.0, 2.0], 'type'),                   # double array
    ('payload', ['a', 'b'], 'type'),                   # string array
    ('payload', b'\x01\x02', 'type'),                  # byte array
    ('payload', 5, 'type'),                            # integer
    ('payload', True, 'type'),                         # bool
    ('command_timeout', -1.0, 'out of range'),
    ('command_timeout', 1e300, 'out of range'),
    ('command_timeout', 0.0, 'out of range'),
    ('torque_limit', 1.0, 'read-only'),               # read-only limit
    ('payload_limit', 1e9, 'read-only'),
    ('disturbance.amplitude', [1e300], 'read-only'),
    ('no_such_parameter', 1.0, ''),                   # undeclared
]


def test_runtime_parameter_requests_are_refused_and_change_nothing(probe):
    sim = _lockstep(probe, 'payload:=10.0')
    names = ['payload', 'command_timeout', 'torque_limit', 'payload_limit']
    before = probe.get(*names)
    assert before == [10.0, 0.05, 3000.0, 100.0]
    state = _snapshot(probe.joint[-1])
    for name, value, fragment in RUNTIME_CASES:
        result = probe.set(name, value)
        assert not result.successful, (name, value)
        assert result.reason and fragment in result.reason, (name, value, result.reason)
        assert probe.get(*names) == before, (name, value)
        assert sim.alive(), sim.log()
    # atomically: one good and one bad change -> neither is applied
    res = probe.set_atomically([('payload', 5.0), ('command_timeout', -1.0)])
    assert not res.successful and 'command_timeout' in res.reason, res.reason
    assert probe.get(*names) == before
    # state untouched, node still serving: a good request works, a command still advances
    assert _snapshot(probe.joint[-1]) == state
    assert probe.set('payload', 20.0).successful and probe.get('payload') == [20.0]
    assert probe.set('command_timeout', 0.2).successful
    last = _advance(probe, 3)
    assert ns(last) == state[0] + 3_000_000
    assert sim.stop() == 0


# ---- topics: values, sizes, names, stamps, non-finite, huge ------------------------------------

def _bad_commands(k):
    """(description, publish(probe), status counter that must grow)."""
    def named(names, efforts, stamp=k):
        return lambda p: p.command(names, efforts, stamp)

    def array(data):
        return lambda p: p.arr.publish(Float64MultiArray(data=data))
    return [
        ('NaN effort', named(NAMES, [math.nan, 0.0]), 'rejected_non_finite'),
        ('Inf effort', named(NAMES, [0.0, -math.inf]), 'rejected_non_finite'),
        ('1e300 effort', named(NAMES, [1e300, 0.0]), 'rejected_range'),
        ('effort just above torque_limit', named(NAMES, [3000.5, 0.0]), 'rejected_range'),
        ('one joint only', named(['joint1'], [1.0]), 'rejected_size'),
        ('names and efforts of unequal length', named(NAMES, [1.0]), 'rejected_size'),
        ('empty command', named([], []), 'rejected_size'),
        ('three joints', named(NAMES + ['joint3'], [1.0, 2.0, 3.0]), 'rejected_size'),
        ('unknown name', named(['joint1', 'elbow'], [1.0, 2.0]), 'rejected_names'),
        ('duplicate name', named(['joint1', 'joint1'], [1.0, 2.0]), 'rejected_names'),
        ('stamp of an earlier state', named(NAMES, HOLD, k - 2_000_000), 'rejected_stamp'),
        ('unstamped (0) command', named(NAMES, HOLD, 0), 'rejected_stamp'),
        ('array of wrong length', array([1.0, 2.0, 3.0]), 'rejected_size'),
        ('empty array', array([]), 'rejected_size'),
        ('array with NaN', array([math.nan, 1.0]), 'rejected_non_finite'),
        ('array with 1e300', array([1e300, 1.0]), 'rejected_range'),
    ]


def test_bad_commands_are_refused_counted_and_never_reach_the_plant(probe):
    sim = _lockstep(probe)
    last = _advance(probe, 5)
    state = _snapshot(last)
    k = state[0]
    cases = _bad_commands(k)
    for label, send, counter in cases:
        before = probe.fresh_status()
        send(probe)
        after = probe.fresh_status(lambda s, c=counter, b=before: getattr(s, c) >
                                   getattr(b, c))
        assert getattr(after, counter) == getattr(before, counter) + 1, label
        assert after.commands_rejected == before.commands_rejected + 1, label
        assert after.commands_accepted == before.commands_accepted, label
        assert after.last_rejection, label
        assert _snapshot(probe.joint[-1]) == state, label          # time and state unchanged
        assert sim.alive(), sim.log()
    status = probe.fresh_status()
    assert status.commands_rejected >= len(cases) and status.steps == k // 1_000_000
    # a burst of off-grid earlier stamps does not latch: the right answer still advances
    for i in range(20):
        probe.command(NAMES, HOLD, k - 1 - i)
    after = _advance(probe, 2)
    assert ns(after) == k + 2_000_000
    log = sim.log()
    assert log.count('command refused') < len(cases) + 20     # throttled, not one per message
    assert sim.stop() == 0


ROGUE = [HOLD[0] + 600.0, HOLD[1] - 200.0]     # what a rogue commander asks for [N m]
# (label, stamp - current state [ns], periods to the first state at or after it; one beyond
# command_timeout, 0.05 s here)
NEVER_PUBLISHED = [('one period ahead', 1_000_000, 1), ('1 ns ahead', 1, 1),
                   ('between two states', 1_500_000, 2), ('three periods ahead', 3_000_000, 3),
                   ('1e6 s ahead', 10**15, 1)]


def test_an_answer_to_a_state_never_published_costs_no_wait_and_never_reaches_the_plant(
        probe):
    # lockstep_timeout 60 s: a stall would outlast every deadline below; time is read from the
    # state stamps, one period = 1 ms of simulated time
    sim = _lockstep(probe)
    rogue = probe.node.create_publisher(JointState, 'effort_command', QOS)   # a second peer
    assert probe.spin_until(lambda: rogue.get_subscription_count() > 0, 20.0)

    def send(stamp, efforts=ROGUE):
        msg = JointState(name=list(NAMES), effort=list(efforts))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp), 10**9)
        rogue.publish(msg)
    for label, offset, steps in NEVER_PUBLISHED:
        k = ns(_advance(probe, 1))                   # answered with HOLD: the held command
        end = k + steps * 1_000_000                  # the first state at or after the stamp
        before = probe.fresh_status()
        send(k + offset)
        assert probe.spin_until(lambda: ns(probe.joint[-1]) >= end, 30.0), (label, sim.log())
        after = probe.fresh_status(lambda s, b=before: s.rejected_stamp > b.rejected_stamp)
        assert ns(probe.joint[-1]) == end and after.steps == end // 1_000_000, label
        assert after.rejected_stamp == before.rejected_stamp + 1, label
        assert after.commands_accepted == before.commands_accepted, label
        assert after.lockstep_timeouts == 0 and 'future' in after.last_rejection, label
        applied = [list(m.effort) for m in probe.motor if k < ns(m) <= end]
        assert applied == [HOLD] * steps, (label, applied)          # the held command
    # a burst costs one cycle in all (one per accepted command), and the loop goes on
    k = ns(_advance(probe, 1))
    before = probe.fresh_status()
    for i in range(20):
        send(k + 1_000_000 + i)
    after = probe.fresh_status(lambda s: s.rejected_stamp == before.rejected_stamp + 20)
    assert after.steps == k // 1_000_000 + 1 and after.lockstep_timeouts == 0
    # no accepted command since that skip: a stamp on the state grid still moves time there (a
    # controller that took a second rogue state refuses the one it skipped to)
    send(k + 3_000_000)
    assert probe.spin_until(lambda: ns(probe.joint[-1]) == k + 3_000_000, 30.0), sim.log()
    after = probe.fresh_status(lambda s: s.rejected_stamp == before.rejected_stamp + 21)
    assert after.steps == k // 1_000_000 + 3 and after.lockstep_timeouts == 0
    assert ns(_advance(probe, 3)) == k + 6_000_000
    assert all(list(m.effort) != ROGUE for m in probe.motor)        # never reached the plant
    assert sim.alive() and sim.stop() == 0


def test_a_late_answer_is_refused_and_never_applied_later(probe):
    # lockstep: after a lockstep timeout advanced time, the answer to the old state is refused
    sim = start_sim('timing_mode:=lockstep', 'lockstep_timeout:=0.3', 'command_timeout:=1.0')
    assert probe.spin_until(lambda: probe.joint and probe.status, 30.0), sim.log()
    assert probe.spin_until(lambda: probe.cmd.get_subscription_count() > 0, 20.0)
    _advance(probe, 3)
    k = ns(probe.joint[-1])
    assert probe.spin_until(lambda: ns(probe.joint[-1]) > k, 10.0)   # advanced by the timeout
    # a report that counts the timeout: on a loaded machine the next report taken can be one
    # published before it (the status queue drains late), so wait for one that says it
    before = probe.fresh_status(lambda s: s.lockstep_timeouts >= 1, timeout=30.0)
    probe.command(NAMES, [HOLD[0] + 500.0, HOLD[1]], k)              # the late answer
    after = probe.fresh_status(lambda s: s.rejected_stamp > before.rejected_stamp)
    assert after.commands_accepted == before.commands_accepted
    # what the motors got afterwards never contains the late command
    probe.spin_for(1.0)
    assert all(list(m.effort) != [HOLD[0] + 500.0, HOLD[1]] for m in probe.motor)
    assert sim.stop() == 0


def test_realtime_stamps_that_do_not_answer_a_state_are_refused(probe):
    # a long command_timeout: the probe's view of the current state may lag the simulator by
    # a second on a loaded machine, and its valid answers must stay within the timeout
    sim = start_sim('timing_mode:=realtime', 'command_timeout:=3.0')
    assert probe.spin_until(lambda: probe.joint and ns(probe.joint[-1]) > 3.5e9 and
                            probe.status, 60.0), sim.log()
    assert probe.spin_until(lambda: probe.cmd.get_subscription_count() > 0, 20.0)
    cases = [('off-grid stamp', -999_999, 'names no published state'),
             ('future stamp', 10**12, 'in the future'),
             ('older than command_timeout', -3_300_000_000, 'older than command_timeout'),
             ('older than the last accepted command', -1_000_000, 'last accepted')]
    for label, offset, fragment in cases:
        before = probe.fresh_status()
        k = ns(probe.joint[-1])                                       # >= 3.5 s
        probe.command(NAMES, HOLD, k)               # a valid answer to the latest state
        probe.command(NAMES, [HOLD[0] + 700.0, HOLD[1]], k + offset)
        after = probe.fresh_status(lambda s, b=before: s.rejected_stamp > b.rejected_stamp)
        assert after.rejected_stamp == before.rejected_stamp + 1, label
        assert after.commands_accepted == before.commands_accepted + 1, label
        assert fragment in after.last_rejection, (label, after.last_rejection)
    assert all(list(m.effort) != [HOLD[0] + 700.0, HOLD[1]] for m in probe.motor)
    assert sim.alive() and sim.stop() == 0


DISTURBANCE_CASES = [
    ('1e300 N m', NAMES, [0.0, 1e300]),
    ('just above disturbance_limit', NAMES, [1.0e4 + 1.0, 0.0]),
    ('NaN', NAMES, [math.nan, 0.0]),
    ('unknown name', ['joint1', 'wrist'], [1.0, 1.0]),
    ('wrong size', ['joint1'], [1.0]),
]


def test_bad_disturbances_are_refused_and_the_state_stays_finite(probe):
    sim = _lockstep(probe)
    _advance(probe, 3)
    for label, names, efforts in DISTURBANCE_CASES:
        before = probe.fresh_status()
        probe.dist.publish(JointState(name=names, effort=efforts))
        after = probe.fresh_status(lambda s, b=before:
                                   s.disturbances_rejected > b.disturbances_rejected)
        assert after.disturbances_rejected == before.disturbances_rejected + 1, label
        assert after.disturbances_accepted == before.disturbances_accepted, label
        assert 'disturbance_torque' in after.last_rejection, label
    last = _advance(probe, 50)                   # the plant runs on: only HOLD acts on it
    assert all(math.isfinite(v) and abs(v) < 1e-6 for v in last.position), last.position
    assert not probe.status[-1].safe_state
    assert sim.stop() == 0


def test_a_flood_of_invalid_commands_is_counted_and_logged_throttled(probe):
    sim = _lockstep(probe)
    state = _snapshot(_advance(probe, 2))
    before = probe.fresh_status()
    sent = 0
    end = time.monotonic() + 2.5                    # ~10 per 5 ms for 2.5 s: a long flood
    while time.monotonic() < end:
        for _ in range(10):
            probe.command(NAMES, [math.nan, float(sent)], state[0])
            sent += 1
        probe.spin_for(0.005)
    grew = [before.rejected_non_finite]

    def settled(s):                                 # the counter stopped growing
        done = s.rejected_non_finite == grew[-1]
        grew.append(s.rejected_non_finite)
        return done and s.rejected_non_finite > before.rejected_non_finite
    after = probe.fresh_status(settled, timeout=60.0)
    counted = after.rejected_non_finite - before.rejected_non_finite
    # every delivered message is counted; the sim's reader keeps the last 10 when it lags
    assert 0.2 * sent <= counted <= sent, (counted, sent)
    assert after.commands_rejected - before.commands_rejected == counted
    assert _snapshot(probe.joint[-1]) == state and sim.alive()
    lines = sim.log().count('command refused')
    assert 1 <= lines <= 10, lines                  # throttled: about one per second
    assert 'more in the last 1 s' in sim.log()
    assert sim.stop() == 0


def test_rogue_states_ahead_of_the_stream_never_stall_the_loop_with_the_controller(probe):
    """Simulator and controller in lockstep; a second publisher of joint_states/motor_states
    sends copies of the latest state stamped two periods ahead. The controller may answer such
    a state (it is within state_timeout of its last one) and then refuse the real next state as
    older; the simulator then takes one period with the held command instead of waiting
    lockstep_timeout (600 s here: a single stall outlasts every deadline below), and the
    controller pairs the halves of each instant by stamp, whatever arrives between them."""
    from dob_msgs.msg import ControllerState
    from helpers.controller_rig import controller_argv
    sim = start_sim('timing_mode:=lockstep', 'lockstep_timeout:=600.0', 'command_timeout:=1.0')
    ctl = NodeProcess(controller_argv(rate=None), name='controller')     # 1 kHz, as the sim
    states = []
    probe.node.create_subscription(ControllerState, '/dob_controller/controller_state',
                                   states.append, QOS)
    rogue_j = probe.node.create_publisher(JointState, 'joint_states', QOS)
    rogue_m = probe.node.create_publisher(JointState, 'motor_states', QOS)
    sim_j, sim_m = [], {}                # the simulator's states (the probe hears its own too)

    def take_joint(msg):
        if msg.header.frame_id != 'rogue':
            sim_j.append(msg)

    def take_motor(msg):
        if msg.header.frame_id != 'rogue':
            sim_m[ns(msg)] = msg
    probe.node.create_subscription(JointState, 'joint_states', take_joint, QOS)
    probe.node.create_subscription(JointState, 'motor_states', take_motor, QOS)

    def now():
        return ns(sim_j[-1]) if sim_j else -1
    assert probe.spin_until(lambda: now() >= 200_000_000 and states and probe.status, 120.0), \
        sim.log() + ctl.log()
    for _ in range(20):
        k = now()
        assert probe.spin_until(lambda: now() > k, 60.0), sim.log() + ctl.log()
        j = sim_j[-1]
        assert probe.spin_until(lambda: ns(j) in sim_m, 30.0)
        m = sim_m[ns(j)]
        ahead = ns(j) + 2_000_000
        for pub, src in ((rogue_m, m), (rogue_j, j)):
            msg = JointState(name=list(src.name), position=list(src.position),
                             velocity=list(src.velocity), effort=list(src.effort))
            msg.header.frame_id = 'rogue'
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ahead, 10**9)
            pub.publish(msg)
    k = now()
    assert probe.spin_until(lambda: now() >= k + 500_000_000, 120.0), \
        (sim.log() + ctl.log())[-3000:]
    status = probe.fresh_status()
    assert status.lockstep_timeouts == 0 and not status.safe_state, status
    # (a restart is the controller's rule when a loaded machine pauses the stream for
    # state_timeout of wall time; the loop goes on either way, which is what counts here)
    assert max(abs(x.error) for x in states[-1].joints) < 0.5
    assert sim.alive() and ctl.alive()
    assert ctl.stop() == 0 and sim.stop() == 0


# ---- faults ----------------------------------------------------------------------------------

def test_commander_killed_makes_the_simulator_safe_within_its_command_timeout(probe):
    # lockstep with command_echo (a sine command: every answer differs); once it is killed
    # (SIGKILL: no goodbye) time advances only by lockstep timeouts, so the zero-torque instant
    # is exact in simulated time: the last answered state L is where the effort stops changing
    timeout, period = 0.01, 1_000_000
    sim = start_sim('timing_mode:=lockstep', 'lockstep_timeout:=0.05',
                    f'command_timeout:={timeout}')
    assert probe.spin_until(lambda: probe.joint, 30.0), sim.log()
    echo = NodeProcess([installed_executable('flexible_arm_sim', 'command_echo'), '--ros-args',
                        '-p', f'offset:=[{HOLD[0]}, {HOLD[1]}]', '-p', 'amplitude:=[50.0, 50.0]',
                        '-p', 'frequency:=6.0'], name='echo')
    assert probe.spin_until(lambda: ns(probe.joint[-1]) > 300_000_000, 60.0), echo.log()
    echo.stop(sig=9)
    probe.fresh_status(lambda s: s.command_timeout_active, timeout=60.0)
    zero = (0.0, 0.0)
    # a generous deadline for a zero-effort state to reach the probe (a loaded machine)
    assert probe.spin_until(lambda: probe.motor and tuple(probe.motor[-1].effort) == zero,
                            60.0), sim.log()
    seq = sorted({ns(m): tuple(m.effort) for m in probe.motor}.items())
    z = next(i for i in range(len(seq)) if seq[i][1] == zero and
             all(e == zero for _, e in seq[i:]))
    r = z - 1
    while seq[r - 1][1] == seq[z - 1][1]:
        r -= 1
    assert z - r >= 2 and seq[r - 1][1] != seq[r][1]       # a held command, before it a live one
    last_answered = seq[r][0] - period                     # its effort shows one step later
    held = seq[z][0] - last_answered
    assert timeout * 1e9 < held <= timeout * 1e9 + 2 * period, (held, seq[r - 2:z + 2])
    # (a report that says so: the next one taken may have been published before)
    probe.fresh_status(lambda s: s.command_timeout_active and s.lockstep_timeouts >= 10, 30.0)
    assert sim.alive()
    assert sim.stop() == 0


def test_non_finite_step_keeps_the_last_good_state_goes_safe_and_recovers(probe):
    # a deliberately raised disturbance_limit admits 1e9 N m, which diverges in one step
    sim = _lockstep(probe, 'disturbance_limit:=1e9')
    good = _advance(probe, 5)
    probe.dist.publish(JointState(name=NAMES, effort=[0.0, 1e9]))
    probe.fresh_status(lambda s: s.disturbances_accepted >= 1)
    bad = _advance(probe, 3)
    s = probe.fresh_status(lambda s: s.safe_state)
    assert s.non_finite_steps >= 1 and 'state kept' in s.fault, s.fault
    assert '1000000000.0' in s.fault, s.fault             # names the external torque
    after = [m for m in probe.joint if ns(m) > ns(good)]
    assert ns(after[-1]) == ns(bad) and len({ns(m) for m in after}) == 3   # time went on
    for m in after:                                      # never a non-finite state published
        assert all(math.isfinite(v) for v in list(m.position) + list(m.velocity) +
                   list(m.effort))
        assert list(m.position) == list(good.position)    # the last good state, kept
    assert all(list(m.effort) == [0.0, 0.0] for m in probe.motor if ns(m) > ns(good))
    assert sim.alive()
    # valid input recovers: the disturbance removed, commands applied again
    probe.dist.publish(JointState(name=NAMES, effort=[0.0, 0.0]))
    probe.fresh_status(lambda s: s.disturbances_accepted >= 2)
    _advance(probe, 5)
    probe.fresh_status(lambda s: not s.safe_state, 30.0)     # a report after the recovery
    assert list(probe.motor[-1].effort) == HOLD
    assert all(math.isfinite(v) for v in probe.joint[-1].position)
    assert sim.stop() == 0


def test_suite_counts():
    """The closing-note figures: inputs tried, refused (all), crashes (none)."""
    topics = len(_bad_commands(0)) + 1 + len(NEVER_PUBLISHED) + 1 + 20 + 1 + 4 + \
        len(DISTURBANCE_CASES) + 1
    runtime = len(RUNTIME_CASES) + 1
    tried = len(STARTUP_CASES) + runtime + topics
    print(f'\nsimulator bad inputs: {tried} tried (start-up {len(STARTUP_CASES)}, runtime '
          f'{runtime}, topics {topics}); each test asserts every one refused with its reason, '
          f'the state unchanged and the node alive (a crash fails it)')
    assert tried >= 20
