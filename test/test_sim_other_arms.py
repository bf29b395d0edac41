"""The simulator runs an arm of another joint count, as real processes over DDS.

A one-link arm (link 2 and joint 2 of the paper, Tables A-1 and C-I, on its own) is loaded
from YAML: the node publishes one joint under its own name, holds it in gravity equilibrium,
and the controller configured for that one joint closes the loop over DDS.
"""

import math

from dob_msgs.msg import ControllerState
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from helpers import sim_rig
from helpers.sim_rig import SimProbe
from ros_harness import installed_executable, NodeProcess

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
RATE = 500.0
# the paper's link 2 / joint 2 alone: m = 50 kg, l_C = 0.5 m, I_C = 10 kg m^2, J_M = 100
ONE_LINK = """\
gravity: 9.8
payload: 0.0
links:
  - {length: 1.0, com: 0.5, mass: 50.0, inertia_com: 10.0}
joints:
  - {name: shoulder, K_f: 12000.0, B: 40.0, B_M: 40.0, J_M: 100.0, J_n: 122.5}
"""
G_LEVER = 50.0 * 9.8 * 0.5        # m g l_C [N m]: gravity torque G(q) = G_LEVER cos q
# controller of paper joint 2 (Table B-I gains, Q_opt2 of eq. (26)), J_n = J_M + I_C + m l_C^2
ONE_JOINT_CONTROLLER = """\
/**:
  ros__parameters:
    joints: [shoulder]
    shoulder.kp: 1800.0
    shoulder.kd: 900.0
    shoulder.nominal_inertia: 122.5
    shoulder.nominal_damping: 80.0
    shoulder.q_num: [6.2, 16.6408, 21.2412]
    shoulder.q_den: [1.0, 6.2, 16.6408, 21.2412]
    shoulder.reference.type: step
    shoulder.reference.offset: 0.3
    shoulder.reference.step_time: 0.5
    shoulder.reference.step_value: 0.5
"""


def stamp_s(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


class Probe(SimProbe):
    """In-process node: the arm's states and the controller's state in, commands out."""

    def __init__(self, context):
        super().__init__(context, 'other_arm_probe', qos=QOS)
        self.ctl = []
        self.node.create_subscription(ControllerState, '/dob_controller/controller_state',
                                      self.ctl.append, QOS)


@pytest.fixture
def probe(rclpy_context):
    p = Probe(rclpy_context)
    yield p
    p.close()


def start_sim(arm_file, *params):
    return sim_rig.start_sim(f'arm_config:={arm_file}', 'timing_mode:=lockstep',
                             f'rate_hz:={RATE}', 'lockstep_timeout:=10.0', *params)


def test_one_link_arm_is_published_and_held_in_gravity_equilibrium(probe, tmp_path):
    arm = tmp_path / 'one_link.yaml'
    arm.write_text(ONE_LINK)
    q0 = 0.3
    sim = start_sim(arm, f'initial_positions:=[{q0}]')
    hold = G_LEVER * math.cos(q0)
    answered = set()

    def answer():
        # answer every offered state with the gravity-hold torque, stamped with its stamp
        for msg in probe.joint:
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            if key not in answered:
                answered.add(key)
                probe.cmd.publish(JointState(header=msg.header, name=['shoulder'],
                                             effort=[hold]))
        return len(probe.joint) >= 200

    assert probe.spin_until(answer, 60.0), sim.log()
    for msg in probe.joint[:200] + probe.motor[:200]:
        assert list(msg.name) == ['shoulder']
        assert len(msg.position) == len(msg.velocity) == len(msg.effort) == 1
    stamps = [round(stamp_s(m.header.stamp) * RATE) for m in probe.joint[:200]]
    assert stamps == list(range(stamps[0], stamps[0] + 200))   # one period per answer
    for msg in probe.joint[:200]:
        assert msg.position[0] == pytest.approx(q0, abs=1e-9)
        # published shaft torque K_f (q_M - q) holds gravity: m g l_C cos q0
        assert msg.effort[0] == pytest.approx(hold, rel=1e-9)
    assert sim.stop() == 0, sim.log()


def test_initial_positions_default_fits_any_joint_count(probe, tmp_path):
    # no initial_positions: the one-link arm starts at q = 0 (the default [] means all zero)
    arm = tmp_path / 'one_link.yaml'
    arm.write_text(ONE_LINK)
    sim = start_sim(arm)
    assert probe.spin_until(lambda: len(probe.joint) >= 1, 60.0), sim.log()
    msg = probe.joint[0]
    assert list(msg.name) == ['shoulder'] and msg.position[0] == 0.0
    assert msg.effort[0] == pytest.approx(G_LEVER, rel=1e-9)      # gravity hold at cos 0 = 1
    assert sim.stop() == 0, sim.log()


def test_one_joint_controller_closes_the_loop_on_a_one_link_arm(probe, tmp_path):
    arm = tmp_path / 'one_link.yaml'
    arm.write_text(ONE_LINK)
    ctl_params = tmp_path / 'one_joint.yaml'
    ctl_params.write_text(ONE_JOINT_CONTROLLER)
    sim = start_sim(arm, 'initial_positions:=[0.3]')
    ctl = NodeProcess([installed_executable('dob_controller', 'controller_node'), '--ros-args',
                       '--params-file', str(ctl_params), '-p', f'rate_hz:={RATE}'],
                      name='controller')

    def sim_time():
        return stamp_s(probe.joint[-1].header.stamp) if probe.joint else -1.0

    assert probe.spin_until(lambda: sim_time() >= 8.0, 240.0), ctl.log() + sim.log()
    late = [m for m in probe.joint if stamp_s(m.header.stamp) >= 6.0]
    assert late and all(list(m.name) == ['shoulder'] for m in late)
    # the step 0.3 -> 0.5 rad is tracked: the DOB removes the PD's gravity offset, which
    # alone would leave (m g l_C cos 0.5) / K_P = 0.12 rad
    err = max(abs(m.position[0] - 0.5) for m in late)
    assert err < 0.01, err
    assert G_LEVER * math.cos(0.5) / 1800.0 > 10 * err
    assert probe.ctl and len(probe.ctl[-1].joints) == 1
    assert ctl.stop() == 0 and sim.stop() == 0, ctl.log() + sim.log()
