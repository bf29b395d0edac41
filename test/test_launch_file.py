"""``ros2 launch dob_tools sim_control.launch.xml``: the file, the nodes it starts, and their run.

The wheels have no launch package, so the file is read as launch would read it
(``helpers/launch_mimic.py`` mirrors the Jazzy launch / launch_ros code it relies on and names
it) and the very node set it describes is started from the installed executables with the
command lines launch_ros builds. The file tests need no process; the run test carries ``ros``.
"""

import filecmp
import os
import signal
import time

from ament_index_python.packages import get_package_share_directory
from helpers.launch_mimic import LaunchError, nodes_of
import pytest
from ros_harness import NodeProcess, wait_for, WORKSPACE
import yaml

SOURCE = os.path.join(WORKSPACE, 'src', 'dob_tools', 'launch', 'sim_control.launch.xml')
ARGUMENTS = {'params_file', 'arm_config', 'timing_mode', 'payload', 'record', 'bag',
             'use_sim_time'}


def installed():
    return os.path.join(get_package_share_directory('dob_tools'), 'launch',
                        'sim_control.launch.xml')


def node_specs():
    """Return ``{node name: set of parameter names}`` of each executable's own table."""
    from dob_controller import params as controller
    from dob_tools.bag import recorder as recorder_node
    from flexible_arm_sim import params as sim
    return {'flexible_arm_sim': {s.name for s in sim.NODE_SCHEMA},
            'dob_controller': {s.name for s in controller.SCHEMA},
            'dob_recorder': {s.name for s in recorder_node.SCHEMA}}


def test_the_installed_file_is_the_source_file():
    assert filecmp.cmp(installed(), SOURCE, shallow=False)


def test_arguments_are_the_documented_ones_with_defaults():
    import xml.etree.ElementTree as ET
    args = {a.attrib['name']: a.attrib.get('default')
            for a in ET.parse(SOURCE).getroot().iter('arg')}
    assert set(args) == ARGUMENTS
    assert all(v is not None for v in args.values()), args


@pytest.mark.parametrize('record, names', [
    ('false', ['flexible_arm_sim', 'dob_controller']),
    ('true', ['flexible_arm_sim', 'dob_controller', 'dob_recorder'])])
def test_nodes_are_installed_and_their_files_and_parameters_exist(record, names):
    nodes = nodes_of(installed(), {'record': record})
    assert [n.name for n in nodes] == names
    specs = node_specs()
    for node in nodes:
        assert os.access(node.executable(), os.X_OK), node.executable()
        for path in node.param_files:
            assert os.path.isfile(path), path
        # every name/value parameter is one the node declares (use_sim_time: rclpy's own)
        assert set(node.params) - {'use_sim_time'} <= specs[node.name], node.params


def test_defaults_are_the_shipped_files_and_lockstep():
    sim, ctrl = nodes_of(installed())
    assert ctrl.param_files == [os.path.join(
        get_package_share_directory('dob_controller'), 'config', 'paper_dob.yaml')]
    assert sim.params == {
        'arm_config': os.path.join(get_package_share_directory('flexible_arm_sim'), 'config',
                                   'paper_arm.yaml'),
        'timing_mode': 'lockstep', 'payload': -1.0}
    assert ctrl.params == {'use_sim_time': False}


def test_arguments_reach_the_nodes_typed_as_launch_ros_types_them(tmp_path):
    sim, ctrl, rec = nodes_of(installed(), {
        'record': 'True', 'payload': '5.0', 'timing_mode': 'realtime',
        'bag': str(tmp_path / 'b'), 'use_sim_time': 'true', 'params_file': '/x.yaml'})
    assert sim.params['payload'] == 5.0 and sim.params['timing_mode'] == 'realtime'
    assert ctrl.param_files == ['/x.yaml']
    assert rec.params == {'output': str(tmp_path / 'b'), 'use_sim_time': True}
    argv = rec.argv(str(tmp_path))
    assert argv[1:4] == ['--ros-args', '-r', '__node:=dob_recorder']
    with open(argv[argv.index('--params-file') + 1]) as f:
        assert yaml.safe_load(f) == {'/dob_recorder': {'ros__parameters': rec.params}}


def test_a_condition_that_is_not_a_boolean_is_refused():
    with pytest.raises(LaunchError, match='yes'):
        nodes_of(installed(), {'record': 'yes'})


@pytest.mark.ros
@pytest.mark.slow
def test_the_launched_nodes_run_record_and_end_on_sigint(tmp_path, rclpy_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from dob_msgs.msg import RecorderStatus
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import Reader
    from sensor_msgs.msg import JointState

    # {stamp} as in the file's default bag: the recorder puts its start time there
    procs = [NodeProcess(n.argv(str(tmp_path)), name=n.name)
             for n in nodes_of(installed(), {'record': 'true',
                                             'bag': str(tmp_path / 'bag_{stamp}')})]
    node = rclpy.create_node('launch_probe', context=rclpy_context)
    seen = {'joint_states': [], 'effort_command': []}
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    for topic, got in seen.items():
        node.create_subscription(JointState, topic, got.append, qos)
    written = {}

    def on_status(msg):
        written.update({t.name: t.written for t in msg.topics})
    node.create_subscription(RecorderStatus, '/dob_recorder/status', on_status, qos)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)

    def flowing():
        executor.spin_once(timeout_sec=0.05)
        return ((all(len(v) >= 200 for v in seen.values())
                 and all(written.get(t, 0) > 0 for t in ('/joint_states', '/effort_command')))
                or not all(p.alive() for p in procs))
    try:
        assert wait_for(flowing, 120.0, period=0.0), [p.log() for p in procs]
        assert all(p.alive() for p in procs), [p.log() for p in procs]
        # lockstep: simulated time advances with the commands
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                  for m in seen['joint_states']]
        assert stamps[-1] > stamps[0]
        assert list(seen['effort_command'][-1].name) == ['joint1', 'joint2']
    finally:
        executor.shutdown()
        node.destroy_node()
    # on Ctrl-C ros2 launch sends SIGINT to every process, SIGTERM after sigterm_timeout (5 s)
    # and SIGKILL after sigkill_timeout more (launch/actions/execute_local.py,
    # ExecuteLocal._shutdown_process); the nodes end with 0 on either signal, so a generous
    # deadline for the SIGINT alone is the stricter check
    for p in procs:
        os.kill(p.pid, signal.SIGINT)
    deadline = time.monotonic() + 60.0
    for p in procs:
        returncode = p.proc.wait(timeout=max(1.0, deadline - time.monotonic()))
        assert returncode == 0, p.log()
    bags = list(tmp_path.glob('bag_2*'))
    assert len(bags) == 1, list(tmp_path.iterdir())
    with Reader(bags[0]) as reader:     # the closed bag, read back with rosbags
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert all(counts.get(t, 0) >= written[t] for t in ('/joint_states', '/effort_command')), \
        (counts, written)
