"""dob_bag info and play round trips: record, replay into another process, compare every byte.

A publisher process sends every sample type (JointState, Clock, all dob_msgs) to the installed
recorder; ``dob_bag info`` must list what rosbags reads; ``dob_bag play`` replays the bag into a
raw subscriber process, which must receive every message of every topic, byte for byte, in order,
from a publisher offering the recorded QoS. A second replay selects one topic at a rate factor
with ``--clock``.
"""

import json
import os
import signal
import subprocess

import pytest
from rosbags.rosbag2 import Reader

from helpers.recorder_samples import TOPICS
from helpers.recorder_test_tools import start_recorder
from ros_harness import installed_executable, NodeProcess, ros_env, wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]

HELPERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'helpers')
SINK = os.path.join(HELPERS, 'recorder_raw_sink.py')
PUBLISHER = os.path.join(HELPERS, 'publish_recorder_samples.py')


def bag_messages(bag):
    """Return ({topic: [raw bytes]}, {topic: type}, {topic: count}) read with rosbags."""
    out, types, counts = {}, {}, {}
    with Reader(bag) as reader:
        for conn in reader.connections:
            types[conn.topic] = conn.msgtype
            counts[conn.topic] = conn.msgcount
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out, types, counts


def replay(bag, tmp_path, specs, *play_args):
    out = tmp_path / f'sink{len(list(tmp_path.glob("sink*")))}.jsonl'
    sink = NodeProcess.python(SINK, [str(out), *specs], name='sink')
    assert wait_for(lambda: 'ready' in sink.log() or not sink.alive(), 30.0), sink.log()
    play = subprocess.run([installed_executable('dob_tools', 'dob_bag'), 'play', str(bag),
                           '--wait-for-subscribers', '30', *play_args],
                          capture_output=True, text=True, env=ros_env(), timeout=120)
    assert play.returncode == 0, play.stdout + play.stderr
    assert 'Traceback' not in play.stderr
    assert sink.stop(signal.SIGINT) == 0, sink.log()
    got, qos = {}, {}
    for line in out.read_text().splitlines():
        item = json.loads(line)
        if 'qos' in item:
            qos[item['qos']] = item['publishers']
        else:
            got.setdefault(item['topic'], []).append(bytes.fromhex(item['data']))
    return got, qos, play.stdout


def test_info_and_play_round_trip_every_message(tmp_path):
    bag = tmp_path / 'run'
    rec = start_recorder(bag, 'topics:=[' + ', '.join(TOPICS) + ']')
    pub = NodeProcess.python(PUBLISHER, ['0', '40', *TOPICS], name='publisher')
    assert pub.proc.wait(60) == 0, pub.log()
    assert rec.stop(signal.SIGINT) == 0, rec.log()
    recorded, types, counts = bag_messages(bag)
    assert counts == {t: 40 for t in TOPICS}
    # info: every topic, type and count rosbags sees, plus the loss report
    info = subprocess.run([installed_executable('dob_tools', 'dob_bag'), 'info', str(bag)],
                          capture_output=True, text=True, env=ros_env())
    assert info.returncode == 0, info.stderr
    for topic in TOPICS:
        assert f'Topic: {topic} | Type: {types[topic]} | Count: 40 | Lost: 0 |' in info.stdout
    assert f'Messages:          {40 * len(TOPICS)}' in info.stdout
    assert '0 message(s) lost; recording closed normally' in info.stdout
    # play everything into another process: byte for byte, in order, recorded QoS
    specs = [f'{t}={types[t]}' for t in TOPICS]
    got, qos, stdout = replay(bag, tmp_path, specs)
    assert f'published {40 * len(TOPICS)} of {40 * len(TOPICS)} messages' in stdout
    assert got == recorded
    assert all(qos[t] == [['reliable', 'volatile']] for t in TOPICS), qos
    # one topic, 4x faster, with /clock from the bag time
    got, _, stdout = replay(bag, tmp_path, ['/joint_states=' + types['/joint_states'],
                                           '/clock=rosgraph_msgs/msg/Clock'],
                            '--topics', '/joint_states', '/clock', '--rate', '4',
                            '--clock', '200')
    assert 'the recorded /clock is not replayed' in stdout
    assert got['/joint_states'] == recorded['/joint_states']
    assert got.get('/clock'), 'no /clock published'
    assert set(got) == {'/joint_states', '/clock'}
