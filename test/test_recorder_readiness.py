"""wait_recorder_ready: the loop may start once the recorder matched every publisher (graph).

The recorder runs as its installed executable, a second publisher as another process; the test
process publishes right after wait_recorder_ready returns and every message must be in the bag,
the first one included.
"""

import os
import signal

import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

from helpers.recorder_samples import joint_state
from ros_harness import installed_executable, NodeProcess, wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]

HOLD = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'helpers',
                    'recorder_hold_publisher.py')


def test_publishing_right_after_ready_loses_nothing(tmp_path, rclpy_context):
    from sensor_msgs.msg import JointState

    from dob_tools.bag.readiness import wait_recorder_ready
    bag = tmp_path / 'ready'
    rec = NodeProcess([installed_executable('dob_tools', 'recorder_node'), '--ros-args',
                       '-p', f'output:={bag}', '-p', 'topics:=[/ready_a, /ready_b]',
                       '-p', 'discovery_period:=0.2'], name='recorder')
    hold = NodeProcess.python(HOLD, ['/ready_b'], name='hold')
    assert wait_for(lambda: 'holding' in hold.log() or not hold.alive(), 30.0), hold.log()
    node = rclpy.create_node('ready_probe', context=rclpy_context)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(JointState, t, qos) for t in ('/ready_a', '/ready_b')]
    # once this process's graph lists 1 publisher of /ready_a and 2 of /ready_b (this process
    # and `hold`; discovery of `hold` may come later than the recorder's), the wait must cover
    # both of /ready_b
    assert wait_for(lambda: len(node.get_publishers_info_by_topic('/ready_b')) == 2, 60.0)
    wait_recorder_ready(node, ['/ready_a', 'ready_b'], timeout_s=60.0)
    n = 50
    for i in range(n):
        for pub in pubs:
            pub.publish(joint_state(i))
    for pub in pubs:
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
    assert rec.stop(signal.SIGINT) == 0, rec.log()
    store = get_typestore(Stores.ROS2_JAZZY)
    frames = {}
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            frames.setdefault(conn.topic, []).append(msg.header.frame_id)
    assert frames == {t: [str(i) for i in range(n)] for t in ('/ready_a', '/ready_b')}


def test_timeout_names_the_missing_topics(tmp_path, rclpy_context):
    from sensor_msgs.msg import JointState

    from dob_tools.bag.readiness import wait_recorder_ready
    rec = NodeProcess([installed_executable('dob_tools', 'recorder_node'), '--ros-args',
                       '-p', f'output:={tmp_path / "t"}', '-p', 'topics:=[/ready_c]'],
                      name='recorder')
    node = rclpy.create_node('ready_probe', context=rclpy_context)
    node.create_publisher(JointState, '/ready_c', 10)
    wait_recorder_ready(node, ['/ready_c'], timeout_s=60.0)
    # /ready_d has no publisher, /ready_e one the recorder does not record
    node.create_publisher(JointState, '/ready_e', 10)
    with pytest.raises(TimeoutError) as err:
        wait_recorder_ready(node, ['/ready_c', '/ready_d', '/ready_e'], timeout_s=1.5)
    text = str(err.value)
    assert '\n' not in text and '/ready_c' not in text
    assert '/ready_d (no publisher in the ROS graph)' in text
    assert '/ready_e (not recorded yet' in text
    # a recorder that does not run: no status at all
    with pytest.raises(TimeoutError, match=r'/ready_c \(no recorder status yet\)'):
        wait_recorder_ready(node, ['/ready_c'], timeout_s=1.0, recorder='/no_such_recorder')
    assert rec.stop(signal.SIGINT) == 0, rec.log()


def test_dob_bag_ready_for_shell_scripts(tmp_path, rclpy_context):
    import subprocess
    from sensor_msgs.msg import JointState

    from ros_harness import ros_env
    rec = NodeProcess([installed_executable('dob_tools', 'recorder_node'), '--ros-args',
                       '-p', f'output:={tmp_path / "s"}', '-p', 'topics:=[/ready_f]'],
                      name='recorder')
    node = rclpy.create_node('ready_pub', context=rclpy_context)
    node.create_publisher(JointState, '/ready_f', 10)
    dob_bag = installed_executable('dob_tools', 'dob_bag')
    ok = subprocess.run([dob_bag, 'ready', '/ready_f', '--timeout', '60'],
                        capture_output=True, text=True, env=ros_env())
    assert ok.returncode == 0, ok.stderr
    assert 'recorder /dob_recorder ready: /ready_f' in ok.stdout
    bad = subprocess.run([dob_bag, 'ready', '/ready_f', '/ready_g', '--timeout', '3'],
                         capture_output=True, text=True, env=ros_env())
    assert bad.returncode == 1
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        'error: recorder /dob_recorder not ready after 3.0 s: ')
    assert '/ready_g (no publisher in the ROS graph)' in lines[0]
    assert rec.stop(signal.SIGINT) == 0, rec.log()
