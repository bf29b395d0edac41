"""dob_controller's node with the simulator, as real processes over DDS (issues 4 and 5)."""

import math
import os
import subprocess
import time

from dob_msgs.msg import ControllerState
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ros_harness import closed_after, installed_executable, NodeProcess, WORKSPACE

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
PAPER_PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')
DESIGN_SPEC = os.path.join(WORKSPACE, 'src', 'dob_tools', 'config', 'design',
                           'paper_design.yaml')
RATE = 500.0


def stamp_s(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


class Loop:
    """Simulator + controller processes and an in-process observer/parameter client."""

    def __init__(self, context, params_file=PAPER_PARAMS, controller_args=(), sim_args=()):
        self.sim = NodeProcess([installed_executable('flexible_arm_sim', 'sim_node'),
                                '--ros-args', '-p', 'timing_mode:=lockstep',
                                '-p', f'rate_hz:={RATE}', '-p', 'lockstep_timeout:=10.0']
                               + list(sim_args), name='sim')
        self.ctl = NodeProcess([installed_executable('dob_controller', 'controller_node'),
                                '--ros-args', '--params-file', params_file,
                                '-p', f'rate_hz:={RATE}'] + list(controller_args),
                               name='controller')
        self.node = rclpy.create_node('loop_probe', context=context)
        self.states = []
        self.node.create_subscription(ControllerState, '/dob_controller/controller_state',
                                      self.states.append, QOS)
        self.params = AsyncParameterClient(self.node, '/dob_controller')
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def sim_time(self):
        return stamp_s(self.states[-1].header.stamp) if self.states else -1.0

    def call(self, future, timeout=20.0):
        assert self.spin_until(future.done, timeout), self.ctl.log()
        return future.result()

    def set_atomically(self, params):
        return self.call(self.params.set_parameters_atomically(params)).result

    def get(self, names):
        values = self.call(self.params.get_parameters(names)).values
        return [parameter_value_to_python(v) for v in values]

    def close(self):
        self.node.destroy_node()


@pytest.fixture
def loop_factory(rclpy_context):
    yield from closed_after(lambda **kwargs: Loop(rclpy_context, **kwargs))


def test_tracks_fig9_reference_and_swaps_bumplessly(loop_factory):
    lp = loop_factory(controller_args=['-p', 'active_profile:=binomial'])
    assert lp.params.wait_for_services(timeout_sec=20.0), lp.ctl.log()
    # the probe may match the controller's publisher after the loop started (lockstep runs
    # faster than real time): wait for 4 s of loop time and 2 s of it observed before the swap
    assert lp.spin_until(lambda: lp.sim_time() >= 4.0 and len(lp.states) >= 2 * RATE, 90.0), \
        lp.ctl.log() + lp.sim.log()
    assert lp.states[-1].active_profile == 'binomial'
    result = lp.set_atomically([Parameter('active_profile', value='optimal')])
    assert result.successful, result.reason
    assert lp.spin_until(lambda: lp.states[-1].active_profile == 'optimal', 20.0)
    t_swap = lp.sim_time()
    assert lp.spin_until(lambda: lp.sim_time() >= t_swap + 2.0, 60.0)
    states = lp.states
    # every cycle answered exactly one state: consecutive stamps 1/RATE apart
    stamps = [round(stamp_s(s.header.stamp) * RATE) for s in states]
    assert stamps == list(range(stamps[0], stamps[0] + len(stamps)))
    # tracking of 1 rad at 0.4 rad/s: after the start transient the error stays small
    late = [s for s in states if stamp_s(s.header.stamp) > 3.0]
    for j in range(2):
        err = max(abs(s.joints[j].error) for s in late)
        assert err < 0.05, (j, err)
    # bumpless: the disturbance estimate and the torque do not jump at the switch
    k = next(i for i, s in enumerate(states) if s.active_profile == 'optimal')
    for j in range(2):
        d = [s.joints[j].disturbance_estimate for s in states[k - 200:k + 1]]
        tau = [s.joints[j].total_torque for s in states[k - 200:k + 1]]
        usual_d = max(abs(b - a) for a, b in zip(d[:-2], d[1:-1]))
        usual_tau = max(abs(b - a) for a, b in zip(tau[:-2], tau[1:-1]))
        jump_d, jump_tau = abs(d[-1] - d[-2]), abs(tau[-1] - tau[-2])
        # stated bound: the switch step is no larger than 2x the largest step of the
        # 200 cycles before it, and below 2 N m
        assert jump_d <= max(2.0 * usual_d, 1e-9) and jump_d < 2.0, (j, jump_d, usual_d)
        assert jump_tau <= 2.0 * usual_tau and jump_tau < 2.0, (j, jump_tau, usual_tau)
    assert lp.ctl.stop() == 0 and lp.sim.stop() == 0


@pytest.mark.parametrize('num, den, words', [
    ([1.0, 2.0], [1.0, -1.0, 2.0], 'unstable'),                        # unstable denominator
    ([1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 3.0, 4.0], 'relative order'),    # biproper, k = 0
    ([8.2, math.nan, 48.2734], [1.0, 8.2, 28.8476, 48.2734], 'finite'),  # NaN
    ([8.2, 28.8476, 48.2734, 1.0, 2.0], [1.0, 8.2, 28.8476, 48.2734], 'relative order'),
    ([8.2, 28.8476, 24.0], [1.0, 8.2, 28.8476, 48.2734], 'DC gain'),   # DC gain 1/2
    ([1.0], [1.0], 'degree 0'),                                        # wrong length
    ([], [1.0, 8.2], 'type'),          # empty list: rclpy types it BYTE_ARRAY, refused too
])
def test_invalid_filters_are_refused_and_the_loop_keeps_running(loop_factory, num, den,
                                                                 words):
    lp = loop_factory()
    assert lp.params.wait_for_services(timeout_sec=20.0), lp.ctl.log()
    assert lp.spin_until(lambda: lp.sim_time() >= 0.5, 60.0), lp.ctl.log() + lp.sim.log()
    before = lp.get(['joint1.q_num', 'joint1.q_den', 'active_profile'])
    result = lp.set_atomically([Parameter('joint1.q_num', value=num),
                                Parameter('joint1.q_den', value=den)])
    assert not result.successful
    assert words.lower() in result.reason.lower(), result.reason
    assert lp.get(['joint1.q_num', 'joint1.q_den', 'active_profile']) == before
    t = lp.sim_time()
    assert lp.spin_until(lambda: lp.sim_time() >= t + 0.5, 30.0)   # still running
    assert lp.states[-1].active_profile == 'optimal'
    assert lp.ctl.alive()
    assert lp.ctl.stop() == 0 and lp.sim.stop() == 0


def test_designed_yaml_loads_and_is_reported_back(loop_factory, tmp_path):
    """The YAML that design_qfilter writes runs the node; the node reports its coefficients."""
    out = tmp_path / 'design'
    res = subprocess.run([installed_executable('dob_tools', 'design_qfilter'), DESIGN_SPEC,
                          '--out-dir', str(out), '--no-plots', '--quiet'],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    import yaml
    written = yaml.safe_load((out / 'dob_params.yaml').read_text())['/**']['ros__parameters']
    lp = loop_factory(params_file=str(out / 'dob_params.yaml'),
                      controller_args=['--params-file', PAPER_PARAMS, '--params-file',
                                       str(out / 'dob_params.yaml')])
    assert lp.params.wait_for_services(timeout_sec=20.0), lp.ctl.log()
    assert lp.spin_until(lambda: lp.sim_time() >= 0.2, 60.0), lp.ctl.log()
    for prof in written['profiles']:
        for joint in written['joints']:
            got = lp.get([f'profile.{prof}.{joint}.q_num', f'profile.{prof}.{joint}.q_den'])
            want = written['profile'][prof][joint]
            assert got == [want['q_num'], want['q_den']]
    active = written['active_profile']
    for joint in written['joints']:
        assert lp.get([f'{joint}.q_num'])[0] == written['profile'][active][joint]['q_num']
    assert lp.states[-1].active_profile == active
    assert lp.ctl.stop() == 0 and lp.sim.stop() == 0


def test_stops_commanding_without_states_and_resumes(rclpy_context):
    """This process plays the arm: states stop for 1 s, the controller says so, then resumes."""
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header
    ctl = NodeProcess([installed_executable('dob_controller', 'controller_node'), '--ros-args',
                       '--params-file', PAPER_PARAMS, '-p', f'rate_hz:={RATE}'],
                      name='controller')
    node = rclpy.create_node('fake_arm', context=rclpy_context)
    pub_j = node.create_publisher(JointState, 'joint_states', QOS)
    pub_m = node.create_publisher(JointState, 'motor_states', QOS)
    answers, reports = [], []
    node.create_subscription(JointState, 'effort_command', answers.append, QOS)
    node.create_subscription(ControllerState, '/dob_controller/controller_state',
                             reports.append, QOS)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)

    def spin(seconds, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            ex.spin_once(timeout_sec=0.01)

    spin(20.0, lambda: pub_j.get_subscription_count() > 0 and pub_m.get_subscription_count() > 0)
    k = [0]
    names = ['joint1', 'joint2']

    def send(n):
        for _ in range(n):
            k[0] += 1
            ns = k[0] * 2_000_000
            stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
            for pub, effort in ((pub_m, [0.0, 0.0]), (pub_j, [1029.0, 245.0])):
                n_j = len(names)
                pub.publish(JointState(header=Header(stamp=stamp), name=list(names),
                                       position=[0.0] * n_j, velocity=[0.0] * n_j,
                                       effort=effort[:n_j]))
            spin(0.002)
    good = ['joint1', 'joint2']
    names[:] = ['joint1']                         # a state that lacks joint2 is refused
    send(20)
    spin(0.3)
    assert answers == []
    names[:] = good
    send(100)
    spin(0.5)
    first = len(answers)
    assert first >= 50, ctl.log()       # (the first answers may precede discovery)
    assert reports and reports[-1].states_refused >= 1, ctl.log()
    assert 'joint2' in reports[-1].last_refusal, reports[-1].last_refusal
    spin(1.0)                                     # no states: no commands
    assert len(answers) == first
    assert 'no joint states' in ctl.log()
    k[0] += 1000                                  # the arm comes back, later in time
    send(50)
    spin(0.5)
    assert len(answers) >= first + 45
    # the stamp jump is followed (a restart), not refused
    assert reports[-1].restarts >= 1, ctl.log()
    node.destroy_node()
    assert ctl.stop() == 0
