"""Zero loss at 1 kHz under competing CPU load; loss, when forced, is counted and reported.

Real processes: the installed recorder_node, a numbered 1 kHz publisher (reliable,
keep_last(10) like the loop's publishers) and CPU-bound processes competing for the cores.
The bag is read back with rosbags; the loss report with dob_tools.bag.loss. The 60 s figure with
the whole loop is in benchmarks/bench_recorder.py.
"""

import json
import re
import signal

import pytest
import yaml

from helpers.recorder_test_tools import burn_cpu, frames, numbered, start_recorder
from ros_harness import wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def custom_data(bag):
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return meta['custom_data']


def test_zero_loss_at_1khz_under_cpu_load(tmp_path):
    from dob_tools.bag.loss import require_no_loss
    bag = tmp_path / 'load'
    n = 6000                                    # 6 s at 1 kHz
    burn_cpu(2)
    rec = start_recorder(bag, 'topics:=[/numbered]', 'progress_period:=1.0')
    pub = numbered('/numbered', 1000, n)        # keep_last(10), as the loop's publishers
    assert pub.proc.wait(120) == 0, pub.log()
    assert f'published {n}' in pub.log()
    assert rec.stop(signal.SIGINT) == 0, rec.log()
    assert frames(bag, '/numbered') == [str(i) for i in range(n)]
    report = require_no_loss(bag)
    assert report.topics == {'/numbered': {'lost': 0, 'dds': 0, 'sequence': 0, 'queue': 0}}
    assert custom_data(bag)['dob_recorder.complete'] == 'true'
    assert 'Traceback' not in rec.log() and '0 lost' in rec.log()


def latest_status(ctx, timeout=20.0, until=lambda status: True):
    """Return the recorder's latched ~/status once ``until(status)`` holds (or the last one)."""
    import rclpy
    from dob_msgs.msg import RecorderStatus
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    node = rclpy.create_node('status_probe', context=ctx)
    got = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(RecorderStatus, '/dob_recorder/status', got.append, qos)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    wait_for(lambda: executor.spin_once(timeout_sec=0.05) or (got and until(got[-1])), timeout)
    node.destroy_node()
    return got[-1] if got else None


def test_forced_loss_is_counted_exactly_and_reported_everywhere(tmp_path, rclpy_context):
    from dob_tools.bag.loss import BagLossError, read_loss, require_no_loss
    bag = tmp_path / 'lossy'
    # a subscription of depth 1 cannot keep up with a burst: DDS replaces unread samples
    rec = start_recorder(bag, 'topics:=[/numbered]', 'depth:=1')
    n = 20000
    pub = numbered('/numbered', 1000, n, '--burst', '--depth', '1000')
    assert pub.proc.wait(120) == 0, pub.log()
    assert wait_for(lambda: 'message(s) lost so far' in rec.log(), 10.0), rec.log()
    status = latest_status(rclpy_context, until=lambda st: st.queued == 0 and st.topics and
                           st.topics[0].received == st.topics[0].written)
    assert rec.stop(signal.SIGINT) == 0, rec.log()
    got = [int(f) for f in frames(bag, '/numbered')]
    assert got == sorted(got) and got[-1] == n - 1      # the newest sample is always kept
    # every message after the first one received is either in the bag or counted as lost
    missing = (got[-1] - got[0] + 1) - len(got)
    assert missing > 0
    report = read_loss(bag)
    assert report.lost('/numbered') == missing
    entry = status.topics[0]
    assert (entry.name, entry.received, entry.lost, entry.lost_sequence) == (
        '/numbered', len(got), missing, missing)
    assert status.lost == missing
    loss = json.loads(custom_data(bag)['dob_recorder.loss'])
    assert loss['/numbered']['sequence'] == missing
    with pytest.raises(BagLossError, match=f'/numbered {missing}'):
        require_no_loss(bag)
    log = rec.log()
    assert re.search(rf'closed .*: {len(got)} messages, {missing} lost', log), log
    assert f'/numbered: {len(got)} (lost {missing}' in log
    assert 'Traceback' not in log
