"""flexible_arm_sim's node as a real process over DDS: rate, commands, safety, lockstep."""

import math
import time

from dob_msgs.msg import SimulatorStatus
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from helpers.sim_rig import HOLD, QOS, SimProbe, stamp_ns, start_sim

pytestmark = pytest.mark.ros


class Probe(SimProbe):
    """In-process node collecting joint/motor states and status, sending commands."""

    def __init__(self, context):
        super().__init__(context, 'sim_probe')
        self.status = []
        self.node.create_subscription(SimulatorStatus, '/flexible_arm_sim/status',
                                      self.status.append, 10)
        self.arr = self.node.create_publisher(Float64MultiArray, 'effort_controller/commands',
                                              QOS)

    def command(self, names, efforts, stamp_msg=None):
        msg = JointState(name=list(names), effort=list(efforts))
        if stamp_msg is not None:
            msg.header.stamp = stamp_msg.header.stamp
        self.cmd.publish(msg)


@pytest.fixture
def probe(rclpy_context):
    p = Probe(rclpy_context)
    yield p
    p.close()


def test_publishes_joint_states_at_the_set_rate(probe):
    sim = start_sim('timing_mode:=realtime', 'rate_hz:=500.0')
    assert probe.spin_until(lambda: len(probe.joint) > 50, 20.0), sim.log()
    n0, t0, s0 = len(probe.joint), time.monotonic(), stamp_ns(probe.joint[-1])
    probe.spin_until(lambda: False, 2.0)
    wall = time.monotonic() - t0
    rate = (len(probe.joint) - n0) / wall
    sim_per_wall = (stamp_ns(probe.joint[-1]) - s0) * 1e-9 / wall
    # a wall timer never runs ahead of real time; how far it falls behind depends on the load
    # of the machine (a load average of 9 on 2 cores gave 0.7), so the lower bound only says
    # it runs on its own, not stalled
    assert sim_per_wall < 1.1 and rate < 1.1 * 500, (sim_per_wall, rate)
    assert sim_per_wall > 0.2 and rate > 0.2 * 500, (sim_per_wall, rate)
    stamps = [stamp_ns(m) for m in probe.joint[-200:]]
    steps = {b - a for a, b in zip(stamps, stamps[1:])}
    assert steps == {2_000_000}                    # simulated time advances 1/rate per message
    last = probe.joint[-1]
    assert list(last.name) == ['joint1', 'joint2']
    assert len(last.position) == len(last.velocity) == len(last.effort) == 2
    # link and motor states of the same instant carry the same stamp
    motor_stamps = {stamp_ns(m) for m in probe.motor}
    assert stamp_ns(probe.joint[-20]) in motor_stamps
    assert sim.stop() == 0


def test_lockstep_responds_to_commands_and_refuses_malformed_ones(probe):
    sim = start_sim('timing_mode:=lockstep', 'lockstep_timeout:=30.0')
    assert probe.spin_until(lambda: len(probe.joint) > 0, 20.0), sim.log()
    names = ['joint1', 'joint2']
    # answer 200 states with the gravity-holding torque plus 100 N m on joint 2
    answered = []

    def answer(msg):
        if len(answered) < 200:
            answered.append(msg)
            probe.command(names, [HOLD[0], HOLD[1] + 100.0], msg)
    probe.on_state = answer
    probe.command(names, [HOLD[0], HOLD[1] + 100.0], probe.joint[-1])
    assert probe.spin_until(lambda: len(answered) >= 200 and
                            stamp_ns(probe.joint[-1]) >= 200_000_000, 30.0), sim.log()
    probe.on_state = None
    # the state after the last answer (a loaded machine may deliver it late), then a while
    # longer: no further step comes without a command
    assert probe.spin_until(lambda: stamp_ns(probe.joint[-1]) >= 201_000_000, 30.0), sim.log()
    probe.spin_until(lambda: False, 0.3)
    last = probe.joint[-1]
    assert stamp_ns(last) == 201_000_000        # exactly one step per answered state
    assert last.position[1] > 1e-4              # the extra torque lifts link 2
    before = (stamp_ns(last), list(last.position), list(last.velocity))
    status_before = len(probe.status)
    bad = [
        (['joint1', 'joint2'], [math.nan, 0.0]),          # NaN
        (['joint1', 'joint2'], [math.inf, 0.0]),          # Inf
        (['joint1'], [1.0]),                              # wrong number of joints
        (['joint1', 'elbow'], [1.0, 2.0]),                # unknown name
        (['joint1', 'joint1'], [1.0, 2.0]),               # duplicate name
    ]
    for names_bad, efforts in bad:
        probe.command(names_bad, efforts, last)
    probe.arr.publish(Float64MultiArray(data=[1.0, 2.0, 3.0]))   # wrong length array
    probe.arr.publish(Float64MultiArray(data=[math.nan, 2.0]))   # NaN array
    assert probe.spin_until(
        lambda: len(probe.status) > status_before and
        probe.status[-1].commands_rejected >= len(bad) + 2, 10.0), sim.log()
    probe.spin_until(lambda: False, 0.3)
    after = probe.joint[-1]
    assert (stamp_ns(after), list(after.position), list(after.velocity)) == before
    assert probe.status[-1].commands_rejected == len(bad) + 2
    assert probe.status[-1].lockstep_timeouts == 0
    assert sim.stop() == 0


def test_goes_safe_when_commands_stop(probe):
    # realtime, observed in simulated time: the probe answers every state (stamped with it,
    # as a controller does), then falls silent; the motors must get zero torque once
    # command_timeout of simulated time has passed since the last answered state, whatever
    # the load did to wall-clock timing
    timeout = 0.5      # long enough that the answers of a probe lagging on a loaded machine count
    sim = start_sim('timing_mode:=realtime', f'command_timeout:={timeout}')
    assert probe.spin_until(lambda: len(probe.joint) > 10, 20.0), sim.log()
    names = ['joint1', 'joint2']
    answered = []
    answering = [True]

    def answer(msg):
        if answering[0]:
            answered.append(stamp_ns(msg))
            probe.command(names, HOLD, msg)
    probe.on_state = answer
    held = lambda: sum(1 for m in probe.motor if list(m.effort) == HOLD)  # noqa: E731
    assert probe.spin_until(lambda: held() > 200, 60.0), sim.log()
    answering[0] = False
    last = answered[-1]
    # wait (generously) until simulated time is well past the timeout and status says so
    assert probe.spin_until(
        lambda: stamp_ns(probe.motor[-1]) > last + int(5 * timeout * 1e9) and probe.status and
        probe.status[-1].command_timeout_active, 60.0), sim.log()
    after = [(stamp_ns(m), list(m.effort)) for m in probe.motor if stamp_ns(m) > last]
    first_zero = next(s for s, e in after if e == [0.0, 0.0])
    assert all(e == [0.0, 0.0] for s, e in after if s >= first_zero)   # and stays safe
    # the timeout counts from the arrival of the last command (a few periods after its
    # state, up to the probe's lag under load), so the zero torque starts between timeout
    # and timeout + 1 s of simulated time after the last answered state
    assert timeout * 1e9 < first_zero - last <= (timeout + 1.0) * 1e9, (first_zero, last)
    answering[0] = True                        # resumes cleanly
    n = len(probe.motor)
    assert probe.spin_until(lambda: any(list(m.effort) == HOLD for m in probe.motor[n:]),
                            30.0), sim.log()
    assert sim.stop() == 0


def _lockstep_run(probe, steps, *extra):
    """Run ``steps`` lockstep periods under a fixed open-loop command sequence.

    The probe itself answers every state with the law of ``command_echo`` (offset + amplitude
    sin(frequency t) of the state's stamp): the simulator publishes state k + 1 only after the
    answer to state k, so the probe cannot miss a state however loaded the machine is (an
    observer beside a separate commander lost samples of the fast stream at a load of 9).
    """
    probe.joint.clear()
    sim = start_sim('timing_mode:=lockstep', f'max_duration:={steps / 1000.0}',
                    'lockstep_timeout:=30.0', *extra)
    offset, amplitude, frequency = HOLD, [300.0, 150.0], 6.0
    names = ['joint1', 'joint2']

    def answer(msg):
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        s = math.sin(frequency * t)
        probe.command(names, [o + a * s for o, a in zip(offset, amplitude)], msg)
    probe.on_state = answer
    ok = probe.spin_until(lambda: probe.joint and stamp_ns(probe.joint[-1]) >= steps * 10**6,
                          120.0)
    probe.on_state = None
    assert ok, sim.log()
    probe.spin_until(lambda: False, 0.2)
    assert sim.stop() == 0
    stream = {}
    for m in probe.joint:       # the first state may be offered more than once
        stream[stamp_ns(m)] = (tuple(m.position), tuple(m.velocity), tuple(m.effort))
    return stream


def test_lockstep_runs_are_bit_identical(probe):
    a = _lockstep_run(probe, 1500)
    b = _lockstep_run(probe, 1500)
    assert len(a) == 1501
    assert a == b                             # exact float equality, every field
    assert max(abs(v[0][1]) for v in a.values()) > 1e-3   # the arm really moved


def test_sensing_publishes_measured_values_repeatably_per_seed(probe):
    res, sigma = 1e-4, 0.01
    sensing = (f'sensing.link_resolution:={res}', f'sensing.motor_resolution:={res}',
               f'sensing.velocity_noise_std:={sigma}', 'sensing.delay_samples:=1',
               'sensing.seed:=42')
    exact = _lockstep_run(probe, 400)
    a = _lockstep_run(probe, 400, *sensing)
    b = _lockstep_run(probe, 400, *sensing)
    assert a == b                                   # same seed: bit-identical measurements
    c = _lockstep_run(probe, 400, *sensing[:-1], 'sensing.seed:=43')
    assert c != a
    stamps = sorted(a)
    assert len(stamps) == 401
    for t in stamps:
        pos, vel, eff = a[t]
        assert all(abs(p / res - round(p / res)) < 1e-6 for p in pos)      # encoder counts
    # one sample of delay: the state published at k is the measurement of k - 1; the first
    # two are the same sample. The true rates (sensing off) are smooth; the measured ones
    # carry the noise (std sigma) around the true rate of the previous step
    assert a[stamps[0]] == a[stamps[1]]
    ex = sorted(exact)
    dv = [a[stamps[k]][1][j] - exact[ex[k - 1]][1][j] for k in range(2, 401) for j in (0, 1)]
    mean = sum(dv) / len(dv)
    std = (sum((d - mean) ** 2 for d in dv) / len(dv)) ** 0.5
    assert 0.8 * sigma < std < 1.2 * sigma and abs(mean) < 0.2 * sigma, (mean, std)
    dq = [a[stamps[k]][0][j] - exact[ex[k - 1]][0][j] for k in range(2, 401) for j in (0, 1)]
    assert max(abs(d) for d in dq) <= res / 2 + 1e-12          # quantised true angle of k-1


def test_disturbance_topic_adds_an_external_torque(probe):
    sim = start_sim('timing_mode:=lockstep', 'lockstep_timeout:=30.0')
    assert probe.spin_until(lambda: len(probe.joint) > 0, 20.0), sim.log()
    pub = probe.node.create_publisher(JointState, 'disturbance_torque', 10)
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
    pub.publish(JointState(name=['joint2', 'joint1'], effort=[150.0, 0.0]))
    probe.spin_until(lambda: False, 0.5)
    names = ['joint1', 'joint2']
    answered = []

    def answer(msg):
        if len(answered) < 300:
            answered.append(msg)
            probe.command(names, HOLD, msg)          # exactly the gravity-holding torque
    probe.on_state = answer
    probe.command(names, HOLD, probe.joint[-1])
    assert probe.spin_until(lambda: len(answered) >= 300, 30.0), sim.log()
    last = probe.joint[-1]
    assert last.position[1] > 1e-3                  # only the external torque lifts link 2
    assert sim.stop() == 0


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_start_on_trigger_publishes_nothing_until_started(probe, mode):
    from std_srvs.srv import Trigger
    sim = start_sim(f'timing_mode:={mode}', 'start_on_trigger:=true', 'lockstep_timeout:=30.0')
    client = probe.node.create_client(Trigger, '/flexible_arm_sim/start')
    assert probe.spin_until(lambda: client.service_is_ready(), 30.0), sim.log()
    # up and reporting, but no state and no step; a command now is refused, never applied
    assert probe.spin_until(lambda: len(probe.status) >= 3, 30.0), sim.log()
    names = ['joint1', 'joint2']
    probe.command(names, HOLD, JointState())              # stamp 0: would answer step 0
    probe.arr.publish(Float64MultiArray(data=HOLD))
    n = len(probe.status)
    assert probe.spin_until(lambda: len(probe.status) > n + 2 and
                            probe.status[-1].commands_rejected >= 2, 30.0), sim.log()
    assert probe.joint == [] and probe.status[-1].steps == 0
    assert probe.status[-1].commands_accepted == 0
    assert 'before ~/start' in probe.status[-1].last_rejection

    def call():
        fut = client.call_async(Trigger.Request())
        assert probe.spin_until(fut.done, 30.0), sim.log()
        return fut.result()

    first = call()
    assert first.success, first.message
    assert probe.spin_until(lambda: len(probe.joint) > 0, 30.0), sim.log()
    assert stamp_ns(probe.joint[0]) == 0                  # the run's first state comes first
    again = call()
    assert not again.success and again.message == 'already started'
    if mode == 'lockstep':                                # time runs from the answer on
        probe.on_state = lambda msg: probe.command(names, HOLD, msg)
        probe.command(names, HOLD, probe.joint[0])
        assert probe.spin_until(lambda: stamp_ns(probe.joint[-1]) >= 100_000_000, 30.0), \
            sim.log()
        probe.on_state = None
    assert sim.stop() == 0
