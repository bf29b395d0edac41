"""BagWriter: bags that rosbags and mcap read back intact; flush and recovery after a kill."""

import math
import os
import shutil

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.typesys import get_typestore, Stores
from rosbags.typesys.msg import get_types_from_msg
import yaml

from dob_tools.bag.reader import BagError
from dob_tools.bag.recover import read_salvageable, recover_bag
from dob_tools.bag.writer import BagWriter, qos_dict

JS_TYPE = 'sensor_msgs/msg/JointState'
CS_TYPE = 'dob_msgs/msg/ControllerState'
QOS = [qos_dict(history='unknown', depth=0, reliability='reliable', durability='volatile')]
QOS_TL = [qos_dict(reliability='best_effort', durability='transient_local', depth=5,
                   lifespan_ns=10**10)]
T0 = 1_700_000_000_000_000_000


def joint_state(i):
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import JointState
    msg = JointState()
    msg.header.stamp = Time(sec=100 + i, nanosec=i)
    msg.header.frame_id = f'base_{i}'
    msg.name = ['j1', 'j2', 'j3']
    msg.position = [0.5 * i, -1.25, math.pi]
    msg.velocity = [1e-9, 2.0 + i, -3.0]
    msg.effort = [float(i), 0.0, 7.5]
    return msg


def controller_state(i):
    from dob_msgs.msg import ControllerState, JointControlState
    msg = ControllerState()
    msg.header.frame_id = f'c{i}'
    msg.active_profile = 'optimal'
    msg.dob_enabled = bool(i % 2)
    msg.compute_time = 1.5e-5 * i
    msg.joints = [JointControlState(name=f'joint{k}', position=0.1 * k + i, saturated=k == 1)
                  for k in range(3)]
    return msg


def cdr(msg):
    from rclpy.serialization import serialize_message
    return serialize_message(msg)


def write_sample_bag(bag, n_js=20, n_cs=7, close=True, **kwargs):
    writer = BagWriter(bag, **kwargs)
    writer.add_topic('/joint_states', JS_TYPE, QOS, type_hash='RIHS01_' + 'a' * 64)
    writer.add_topic('/dob/controller_state', CS_TYPE, QOS_TL)
    for i in range(max(n_js, n_cs)):
        if i < n_js:
            writer.write('/joint_states', cdr(joint_state(i)), T0 + 10 * i, T0 + 10 * i - 3)
        if i < n_cs:
            writer.write('/dob/controller_state', cdr(controller_state(i)), T0 + 10 * i + 5)
    if close:
        writer.close()
    return writer


def rosbags_messages(bag):
    """Read a bag with rosbags: {topic: [deserialized message]}, with types from the bag."""
    store = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(bag) as reader:
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn, _, raw in reader.messages(connections=reader.connections):
            out.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
        counts = {c.topic: c.msgcount for c in reader.connections}
    return out, counts


def check_joint_state(got, i):
    ref = joint_state(i)
    assert got.header.stamp.sec == ref.header.stamp.sec
    assert got.header.stamp.nanosec == ref.header.stamp.nanosec
    assert got.header.frame_id == ref.header.frame_id
    assert list(got.name) == list(ref.name)
    for field in ('position', 'velocity', 'effort'):
        assert list(getattr(got, field)) == list(getattr(ref, field))


def check_controller_state(got, i):
    ref = controller_state(i)
    assert (got.header.frame_id, got.active_profile, got.dob_enabled, got.compute_time) == (
        ref.header.frame_id, ref.active_profile, ref.dob_enabled, ref.compute_time)
    assert [(j.name, j.position, j.saturated) for j in got.joints] == [
        (j.name, j.position, j.saturated) for j in ref.joints]


def test_rosbags_reads_every_message_intact(tmp_path):
    bag = tmp_path / 'run1'
    write_sample_bag(bag)
    assert sorted(os.listdir(bag)) == ['metadata.yaml', 'run1_0.mcap']
    msgs, counts = rosbags_messages(bag)
    assert counts == {'/joint_states': 20, '/dob/controller_state': 7}
    assert len(msgs['/joint_states']) == 20 and len(msgs['/dob/controller_state']) == 7
    for i, got in enumerate(msgs['/joint_states']):
        check_joint_state(got, i)
    for i, got in enumerate(msgs['/dob/controller_state']):
        check_controller_state(got, i)


def test_mcap_reader_sees_ros2_profile_schemas_and_times(tmp_path):
    bag = tmp_path / 'b'
    write_sample_bag(bag)
    with open(bag / 'b_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 27
        assert summary.chunk_indexes and all(c.message_index_offsets
                                             for c in summary.chunk_indexes)
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            JS_TYPE: 'ros2msg', CS_TYPE: 'ros2msg'}
        channels = {c.topic: c for c in summary.channels.values()}
        assert {c.message_encoding for c in channels.values()} == {'cdr'}
        assert yaml.safe_load(channels['/joint_states'].metadata['offered_qos_profiles']) == QOS
        assert channels['/joint_states'].metadata['topic_type_hash'] == 'RIHS01_' + 'a' * 64
        js = [(m.log_time, m.publish_time, d.position[0]) for _, _, m, d in
              reader.iter_decoded_messages(topics=['/joint_states'])]
        assert js == [(T0 + 10 * i, T0 + 10 * i - 3, 0.5 * i) for i in range(20)]
        assert [m.name for m in reader.iter_metadata()] == ['rosbag2']


def test_metadata_yaml_has_every_key_and_matches_the_channels(tmp_path):
    bag = tmp_path / 'm'
    write_sample_bag(bag)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert set(info) == {
        'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
        'topics_with_message_count', 'compression_format', 'compression_mode',
        'relative_file_paths', 'files', 'custom_data', 'ros_distro'}
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 27
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['duration']['nanoseconds'] == 10 * 19
    assert info['relative_file_paths'] == ['m_0.mcap']
    assert info['files'][0]['message_count'] == 27
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {k: t['message_count'] for k, t in topics.items()} == {
        '/joint_states': 20, '/dob/controller_state': 7}
    with open(bag / 'm_0.mcap', 'rb') as f:
        channels = {c.topic: c for c in make_reader(f).get_summary().channels.values()}
    for name, entry in topics.items():
        meta = entry['topic_metadata']
        assert meta['serialization_format'] == 'cdr'
        assert meta['offered_qos_profiles'] == yaml.safe_load(
            channels[name].metadata['offered_qos_profiles'])
        assert set(meta['offered_qos_profiles'][0]) == {
            'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}
    assert topics['/dob/controller_state']['topic_metadata']['offered_qos_profiles'][0][
        'lifespan'] == {'sec': 10, 'nsec': 0}


def test_metadata_is_written_at_open(tmp_path):
    writer = BagWriter(tmp_path / 'early')
    info = yaml.safe_load((tmp_path / 'early' / 'metadata.yaml').read_text())
    assert info['rosbag2_bagfile_information']['message_count'] == 0
    writer.close()
    with Reader(tmp_path / 'early') as reader:
        assert reader.message_count == 0


def test_refuses_to_overwrite_a_bag(tmp_path):
    write_sample_bag(tmp_path / 'x')
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / 'x')


def snapshot(bag, dest):
    """Copy a bag directory as it is on disk now: what a SIGKILL at this instant leaves."""
    shutil.copytree(bag, dest)
    return dest


def test_flush_makes_everything_written_so_far_recoverable(tmp_path):
    bag = tmp_path / 'live'
    writer = write_sample_bag(bag, n_js=10, n_cs=4, close=False)
    writer.flush()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 14        # metadata.yaml tracks the flushed state
    for i in range(10, 15):                   # written after the flush, still in the chunk buffer
        writer.write('/joint_states', cdr(joint_state(i)), T0 + 1000 + i)
    killed = snapshot(bag, tmp_path / 'killed')
    # without a footer the indexed readers refuse the file ...
    with pytest.raises(ReaderError):
        with Reader(killed):
            pass
    # ... mcap's stream reader gets every flushed message ...
    schemas, channels, messages, complete = read_salvageable(killed / 'live_0.mcap')
    assert not complete and len(messages) == 14 and len(channels) == 2
    # ... and recovery makes a complete bag of exactly the flushed messages
    assert recover_bag(killed).counts == {'/joint_states': 10, '/dob/controller_state': 4}
    msgs, counts = rosbags_messages(killed)
    assert counts == {'/joint_states': 10, '/dob/controller_state': 4}
    for i, got in enumerate(msgs['/joint_states']):
        check_joint_state(got, i)
    for i, got in enumerate(msgs['/dob/controller_state']):
        check_controller_state(got, i)
    writer.close()                            # the live bag itself closes with all 19
    assert rosbags_messages(bag)[1]['/joint_states'] == 15


def test_recovery_of_a_torn_file_keeps_a_prefix_of_whole_chunks(tmp_path):
    bag = tmp_path / 'torn'
    writer = BagWriter(bag)
    writer.add_topic('/joint_states', JS_TYPE, QOS)
    sizes = []
    for i in range(30):
        writer.write('/joint_states', cdr(joint_state(i)), T0 + i)
        if i % 3 == 2:
            writer.flush()                    # one chunk per three messages
            sizes.append(os.path.getsize(bag / 'torn_0.mcap'))
    data = (bag / 'torn_0.mcap').read_bytes()
    # sizes[k]: file size after flush k + 1, i.e. after chunk k + 1 and its message indexes.
    # A cut inside chunk 6 keeps chunks 1-5; a cut in chunk 6's trailing message index keeps
    # chunk 6 too (the chunk record is whole and its CRC checks; the index is rebuilt).
    cuts = {sizes[4]: 15, sizes[4] + 1: 15, sizes[4] + 100: 15, sizes[5] - 1: 18, 0: None}
    for k, (cut, expected) in enumerate(cuts.items()):
        dest = tmp_path / f'cut{k}' / 'torn'
        shutil.copytree(bag, dest)
        (dest / 'torn_0.mcap').write_bytes(data[:cut])
        if expected is None:            # nothing to salvage: refused, the file left as it was
            with pytest.raises(BagError, match='not an MCAP file'):
                recover_bag(dest)
            assert (dest / 'torn_0.mcap').read_bytes() == data[:cut]
            continue
        result = recover_bag(dest)
        assert result.changed and result.counts == {'/joint_states': expected}, cut
        msgs, _ = rosbags_messages(dest)
        for i, got in enumerate(msgs.get('/joint_states', [])):
            check_joint_state(got, i)
    writer.close()


def test_recovering_a_closed_bag_changes_nothing_readable(tmp_path):
    bag = tmp_path / 'ok'
    write_sample_bag(bag)
    before = rosbags_messages(bag)[1]
    mtime = os.stat(bag / 'ok_0.mcap').st_mtime_ns
    result = recover_bag(bag)
    assert result.counts == before and not result.changed
    assert os.stat(bag / 'ok_0.mcap').st_mtime_ns == mtime
    assert rosbags_messages(bag)[1] == before
