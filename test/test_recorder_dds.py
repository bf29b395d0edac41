"""recorder_node records what other processes publish; SIGINT loses nothing, SIGKILL the tail.

The recorder runs as its installed executable, the publisher as another process, both with
LOCALHOST discovery and this run's ROS_DOMAIN_ID; bags are read back with rosbags (an
independent reader) and a typestore whose dob_msgs types come from the installed .msg files.
"""

import glob
import math
import os
import re
import signal

from ament_index_python.packages import get_package_share_directory
import pytest
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.typesys import get_typestore, Stores
from rosbags.typesys.msg import get_types_from_msg
import yaml

from helpers.msg_samples import as_dict
from helpers.recorder_samples import TOPICS
from ros_harness import installed_executable, NodeProcess, wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]

HELPERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'helpers')
PUBLISHER = os.path.join(HELPERS, 'publish_recorder_samples.py')


def start_recorder(output, *params):
    argv = [installed_executable('dob_tools', 'recorder_node'), '--ros-args',
            '-p', f'output:={output}', '-p', 'progress_period:=0.1']
    for param in params:
        argv += ['-p', param]
    rec = NodeProcess(argv, name='recorder')
    assert wait_for(lambda: 'recording to' in rec.log() or not rec.alive(), 20.0), rec.log()
    assert rec.alive(), rec.log()
    return rec


def publish(start, count, *topics, wait=True):
    pub = NodeProcess.python(PUBLISHER, [str(start), str(count), *topics], name='publisher')
    if wait:
        assert pub.proc.wait(60) == 0, pub.log()
        assert f'published {count * len(topics)}' in pub.log()
    return pub


def recorded(rec, topic):
    """Return the latest count the recorder logged for ``topic`` (0 if none yet)."""
    found = re.findall(re.escape(topic) + r' (\d+) \(', rec.log())
    return int(found[-1]) if found else 0


def typestore():
    """Return a Jazzy typestore plus dob_msgs, parsed from the installed .msg files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    share = get_package_share_directory('dob_msgs')
    types = {}
    for path in sorted(glob.glob(os.path.join(share, 'msg', '*.msg'))):
        name = 'dob_msgs/msg/' + os.path.splitext(os.path.basename(path))[0]
        with open(path) as f:
            types.update(get_types_from_msg(f.read(), name))
    store.register(types)
    return store


def plain(value):
    """Convert a rosbags message to nested plain data, as msg_samples.as_dict does for rclpy."""
    if hasattr(value, '__dataclass_fields__'):
        return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__
                if k != '__msgtype__'}
    if hasattr(value, 'tolist'):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return 'nan'
    return value


def read_bag(bag):
    """Return ({topic: [plain message]}, {topic: (type, count in metadata)}, reader times)."""
    store = typestore()
    messages, info, times = {}, {}, {}
    with Reader(bag) as reader:
        for conn in reader.connections:
            info[conn.topic] = (conn.msgtype, conn.msgcount)
        for conn, stamp, raw in reader.messages(connections=reader.connections):
            messages.setdefault(conn.topic, []).append(
                plain(store.deserialize_cdr(raw, conn.msgtype)))
            times.setdefault(conn.topic, []).append(stamp)
    return messages, info, times


def test_records_every_type_with_every_field_intact(tmp_path):
    bag = tmp_path / 'all'
    rec = start_recorder(bag, 'exclude:=[/rosout]')
    count = 12
    publish(0, count, *TOPICS)
    assert rec.stop(signal.SIGINT) == 0, rec.log()
    messages, info, times = read_bag(bag)
    assert '/rosout' not in info
    assert info['/parameter_events'][0] == 'rcl_interfaces/msg/ParameterEvent'
    for topic, (msg_type, make) in TOPICS.items():
        ros_type = msg_type.__module__.split('.')[0] + '/msg/' + msg_type.__name__
        assert info[topic] == (ros_type, count), topic
        assert messages[topic] == [as_dict(make(i)) for i in range(count)], topic
        assert times[topic] == sorted(times[topic])
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert meta['message_count'] == sum(counts.values())
    assert all(counts[t] == count for t in TOPICS)


def test_sigint_loses_nothing_received(tmp_path):
    bag = tmp_path / 'sigint'
    # no periodic flush before the signal: everything must come from close()
    rec = start_recorder(bag, 'topics:=[/joint_states]', 'flush_period:=600.0')
    n = 300
    publish(0, n, '/joint_states')
    assert wait_for(lambda: recorded(rec, '/joint_states') == n, 20.0), rec.log()
    assert rec.stop(signal.SIGINT) == 0, rec.log()
    messages, info, _ = read_bag(bag)
    assert list(info) == ['/joint_states']
    assert info['/joint_states'][1] == n
    assert [m['header']['frame_id'] for m in messages['/joint_states']] == [
        str(i) for i in range(n)]


def test_sigterm_right_after_the_publisher_finishes_loses_nothing(tmp_path):
    bag = tmp_path / 'sigterm'
    rec = start_recorder(bag, 'topics:=[/joint_states]', 'flush_period:=600.0')
    n = 300
    publish(0, n, '/joint_states')   # returns once every sample was acknowledged by the recorder
    assert rec.stop(signal.SIGTERM) == 0, rec.log()
    messages, _, _ = read_bag(bag)
    assert [m['header']['frame_id'] for m in messages['/joint_states']] == [
        str(i) for i in range(n)]


def test_sigkill_keeps_everything_up_to_the_last_flush(tmp_path):
    from dob_tools.bag.recover import read_salvageable, recover_bag
    bag = tmp_path / 'sigkill'
    rec = start_recorder(bag, 'topics:=[/joint_states]', 'flush_period:=0.3')
    n1 = 100

    def flushed():
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
        topics = meta['rosbag2_bagfile_information']['topics_with_message_count']
        return sum(t['message_count'] for t in topics)

    publish(0, n1, '/joint_states')
    # metadata.yaml is rewritten right after each flush: n1 there means n1 flushed
    assert wait_for(lambda: flushed() == n1, 10.0, period=0.01), rec.log()
    # a second batch the recorder receives, then SIGKILL at once: its flush may not have run
    publish(n1, 100, '/joint_states')
    assert wait_for(lambda: recorded(rec, '/joint_states') == n1 + 100, 20.0), rec.log()
    assert rec.stop(signal.SIGKILL) == -signal.SIGKILL
    # the killed directory is listed and its metadata.yaml parses; the MCAP has no footer
    assert flushed() >= n1
    with pytest.raises(ReaderError):
        with Reader(bag):
            pass
    _, _, salvage, complete = read_salvageable(bag / 'sigkill_0.mcap')
    assert not complete and len(salvage) >= n1
    counts = recover_bag(bag).counts
    messages, info, _ = read_bag(bag)
    kept = len(messages['/joint_states'])
    assert counts == {'/joint_states': kept} and info['/joint_states'][1] == kept
    assert n1 <= kept <= n1 + 100
    # what survives is exactly a prefix of what was sent, every field intact
    _, make = TOPICS['/joint_states']
    assert messages['/joint_states'] == [as_dict(make(i)) for i in range(kept)]
