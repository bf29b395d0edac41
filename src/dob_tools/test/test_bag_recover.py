"""recover never destroys: injected disk-full errors, twice in a row, copies of failed recovers.

Also: info on bags written by another tool (rosbags' own writer, MCAP and SQLite 3), the loss
report reader, and the one-line CLI errors of ``dob_bag``. ROS-free except for serialising
the sample messages.
"""

import errno
import hashlib
import io
import json
import os
import shutil
import subprocess
import sys

import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from dob_tools.bag import writer as writer_module
from dob_tools.bag.cli import info_text, main as cli_main
from dob_tools.bag.loss import BagLossError, read_loss, require_no_loss, stamp_gaps
from dob_tools.bag.reader import BagError, open_bag
from dob_tools.bag.recover import recover_bag
from dob_tools.bag.writer import BagWriter, qos_dict

JS_TYPE = 'sensor_msgs/msg/JointState'
QOS = [qos_dict(history='unknown', depth=0)]
T0 = 1_700_000_000_000_000_000
PERIOD = 1_000_000


def joint_state_cdr(i, stamp_ns=None):
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    ns = T0 + i * PERIOD if stamp_ns is None else stamp_ns
    msg = JointState(name=['a', 'b'], position=[float(i), 2.0], velocity=[0.5, 1.5],
                     effort=[-1.0, 1.0])
    msg.header.stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
    msg.header.frame_id = str(i)
    return serialize_message(msg)


def killed_bag(path, n=300, flush_every=50, skip=()):
    """Write n messages, flushing every flush_every, then 'die' (no close)."""
    writer = BagWriter(path)
    writer.add_topic('/js', JS_TYPE, QOS)
    for i in range(n):
        if i in skip:
            continue
        writer.write('/js', joint_state_cdr(i), T0 + i * PERIOD)
        if (i + 1) % flush_every == 0:
            writer.flush()
    writer.abort()
    return path


def tree_digest(path):
    """Return {relative path: sha256} of every file under ``path``."""
    out = {}
    for root, _, files in os.walk(path):
        for name in files:
            full = os.path.join(root, name)
            with open(full, 'rb') as f:
                out[os.path.relpath(full, path)] = hashlib.sha256(f.read()).hexdigest()
    return out


def frames(path):
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        return [store.deserialize_cdr(raw, c.msgtype).header.frame_id
                for c, _, raw in reader.messages()]


class _FullDisk(io.RawIOBase):
    """A file that accepts ``budget`` bytes in all (shared), then fails with ENOSPC."""

    def __init__(self, real, budget):
        self.real = real
        self.budget = budget

    def writable(self):
        return True

    def write(self, data):
        if len(data) > self.budget[0]:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.real.name)
        self.budget[0] -= len(data)
        return self.real.write(data)

    def flush(self):
        if not self.real.closed:
            self.real.flush()

    def fileno(self):
        return self.real.fileno()

    def seekable(self):
        return True

    def seek(self, *args):
        return self.real.seek(*args)

    def tell(self):
        return self.real.tell()

    def close(self):
        self.real.close()
        super().close()


def full_disk(monkeypatch, budget_bytes):
    budget = [budget_bytes]

    def opener(path, mode='r', **kwargs):
        real = open(path, mode, **kwargs)
        return _FullDisk(real, budget) if 'b' in mode else _TextFull(real, budget)

    monkeypatch.setattr(writer_module, '_open_file', opener)


class _TextFull(_FullDisk):
    def write(self, text):
        size = len(text.encode())
        if size > self.budget[0]:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.real.name)
        self.budget[0] -= size
        return self.real.write(text)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def test_recover_keeps_a_prefix_and_says_what_and_when(tmp_path):
    bag = killed_bag(tmp_path / 'k', n=300, flush_every=50)
    result = recover_bag(bag)
    assert result.changed and not result.was_complete
    kept = result.message_count
    assert 250 <= kept <= 300
    assert frames(bag) == [str(i) for i in range(kept)]
    assert result.start_ns == T0 and result.end_ns == T0 + (kept - 1) * PERIOD
    assert f'kept {kept} messages from ' in result.describe()
    report = read_loss(bag)
    assert report.complete is False or not report.known
    # second run: nothing to do, not a byte changed
    before = tree_digest(bag)
    again = recover_bag(bag)
    assert not again.changed and again.message_count == kept
    assert 'already complete' in again.describe()
    assert tree_digest(bag) == before


def test_injected_disk_full_during_recover_leaves_every_byte(tmp_path, monkeypatch):
    bag = killed_bag(tmp_path / 'k', n=300, flush_every=50)
    before = tree_digest(bag)
    with monkeypatch.context() as patch:
        full_disk(patch, 2000)          # the copy runs out of space part-way
        with pytest.raises(BagError) as err:
            recover_bag(bag)
    assert 'No space left on device' in str(err.value) and 'left unchanged' in str(err.value)
    assert '\n' not in str(err.value)
    assert tree_digest(bag) == before             # no byte changed, no temporary left
    # a copy of the failed recover's bag recovers fully, twice in a row harmlessly
    copy = tmp_path / 'copy' / 'k'
    shutil.copytree(bag, copy)
    first = recover_bag(copy)
    assert first.changed and frames(copy) == [str(i) for i in range(first.message_count)]
    assert not recover_bag(copy).changed


def test_injected_disk_full_while_recording_leaves_a_recoverable_bag(tmp_path, monkeypatch):
    bag = tmp_path / 'full'
    with monkeypatch.context() as patch:
        full_disk(patch, 60_000)
        writer = BagWriter(bag, compression='none')
        writer.add_topic('/js', JS_TYPE, QOS)
        written = 0
        with pytest.raises(OSError) as err:
            for i in range(100_000):
                writer.write('/js', joint_state_cdr(i), T0 + i * PERIOD)
                written += 1
                if written % 50 == 0:
                    writer.flush()
        assert err.value.errno == errno.ENOSPC
        writer.abort()
    with pytest.raises(BagError, match='incomplete MCAP file'):
        open_bag(bag)
    result = recover_bag(bag)
    assert 0 < result.message_count <= written
    assert frames(bag) == [str(i) for i in range(result.message_count)]


def test_recover_refuses_what_is_not_a_bag(tmp_path):
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk_0.mcap').write_bytes(b'hello world, not mcap')
    for path, reason in ((tmp_path / 'nope', 'no such file'),
                         (tmp_path / 'junk', 'not an MCAP file'),
                         (tmp_path, 'expected one .mcap file')):
        with pytest.raises(BagError, match=reason):
            recover_bag(path)
    assert (tmp_path / 'junk' / 'junk_0.mcap').read_bytes() == b'hello world, not mcap'


def _rosbags_bag(path, storage):
    store = get_typestore(Stores.ROS2_JAZZY)
    js = store.types['sensor_msgs/msg/JointState']
    hdr = store.types['std_msgs/msg/Header']
    tm = store.types['builtin_interfaces/msg/Time']
    import numpy as np
    with Writer(path, version=9, storage_plugin=storage) as writer:
        conn = writer.add_connection('/js', js.__msgtype__, typestore=store)
        for i in range(25):
            if i == 10:
                continue                     # a gap in the stamps
            ns = T0 + i * PERIOD
            msg = js(header=hdr(stamp=tm(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=str(i)),
                     name=['a'], position=np.array([1.0]), velocity=np.array([], dtype=float),
                     effort=np.array([], dtype=float))
            writer.write(conn, ns, store.serialize_cdr(msg, js.__msgtype__))


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_info_reads_bags_written_by_another_tool(tmp_path, storage):
    bag = tmp_path / 'other'
    _rosbags_bag(bag, storage)
    text = info_text(bag)
    assert 'Topic: /js | Type: sensor_msgs/msg/JointState | Count: 24' in text
    assert 'Messages:          24' in text
    assert 'loss unknown' in text
    loaded = open_bag(bag)
    assert [f for _, _, _, f in loaded.messages()][0] is not None
    assert len(list(loaded.messages())) == 24
    with pytest.raises(BagLossError, match='no loss report'):
        require_no_loss(bag)
    require_no_loss(bag, allow_unknown=True)
    assert stamp_gaps(bag, '/js', PERIOD) == [(T0 + 9 * PERIOD, 1)]      # either storage


def test_loss_report_and_require_no_loss(tmp_path):
    bag = tmp_path / 'lossy'
    writer = BagWriter(bag)
    writer.add_topic('/js', JS_TYPE, QOS)
    writer.add_topic('/other', JS_TYPE, QOS)
    for i in range(5):
        writer.write('/js', joint_state_cdr(i), T0 + i)
    writer.set_custom_data('dob_recorder.loss', json.dumps(
        {'/js': {'lost': 3, 'dds': 0, 'sequence': 3, 'queue': 0},
         '/other': {'lost': 0, 'dds': 0, 'sequence': 0, 'queue': 0}}))
    writer.set_custom_data('dob_recorder.complete', 'true')
    writer.close()
    report = read_loss(bag)
    assert report.known and report.complete and report.total == 3 and report.lost('/js') == 3
    with pytest.raises(BagLossError, match='/js 3'):
        require_no_loss(bag)
    require_no_loss(bag, topics=['/other'])
    # the same report is in the MCAP file itself (a bare .mcap file is a bag too)
    assert read_loss(bag / 'lossy_0.mcap').lost('/js') == 3
    assert 'Lost: 3' in info_text(bag)


def test_cli_errors_are_one_line_and_non_zero(tmp_path, capsys):
    (tmp_path / 'text.mcap').write_text('not a bag\n')
    (tmp_path / 'dir').mkdir()
    (tmp_path / 'dir' / 'metadata.yaml').write_text('{{{ not yaml')
    killed_bag(tmp_path / 'killed', n=100)
    cases = [
        (['info', str(tmp_path / 'missing')], 1, 'no such file'),
        (['info', str(tmp_path / 'text.mcap')], 1, 'not an MCAP file'),
        (['info', str(tmp_path / 'dir')], 1, 'not a rosbag2 metadata.yaml'),
        (['info', str(tmp_path / 'killed')], 1, 'incomplete MCAP file'),
        (['recover', str(tmp_path / 'text.mcap')], 1, 'not an MCAP file'),
        (['play', str(tmp_path / 'missing')], 1, 'no such file'),
        (['play', str(tmp_path / 'killed'), '--rate', '-1'], 2, '--rate must be > 0'),
        (['info'], 2, 'required'),
        (['bogus'], 2, 'invalid choice'),
    ]
    for argv, status, reason in cases:
        with pytest.raises(SystemExit) if status == 2 and argv[0] in ('info', 'bogus') \
                else _no_exit() as exit_info:
            code = cli_main(argv)
        if exit_info is not None and hasattr(exit_info, 'value'):
            code = exit_info.value.code
        err = capsys.readouterr().err
        assert code == status, (argv, err)
        assert reason in err and len(err.strip().splitlines()) == 1, (argv, err)
        assert 'Traceback' not in err


class _no_exit:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


@pytest.mark.ros
def test_dob_bag_module_runs_without_rclpy(tmp_path):
    killed_bag(tmp_path / 'k', n=60)
    code = ('import sys; from dob_tools.bag.cli import main; rc = main(sys.argv[1:]); '
            'sys.exit(100 + rc if "rclpy" in sys.modules else rc)')
    out = subprocess.run([sys.executable, '-c', code, 'recover', str(tmp_path / 'k')],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert 'recovered: kept' in out.stdout
