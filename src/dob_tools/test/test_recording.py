"""The recorder's taker and writer threads (no rclpy): every sample written or counted as lost."""

import os

from mcap.reader import make_reader

from dob_tools.bag import BagWriter, qos_dict
from dob_tools.bag.recording import Recording, TopicState


class _Sub:
    """A raw subscription holding the given samples ``(data, sequence number)``."""

    msg_type = object

    def __init__(self, samples, publishers=1):
        self.samples = list(samples)
        self.publishers = publishers
        self.handle = self

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def take_message(self, msg_type, raw):
        assert raw
        if not self.samples:
            return None
        data, seq = self.samples.pop(0)
        ns = 1_000_000 * seq
        return data, {'source_timestamp': ns, 'received_timestamp': ns + 5,
                      'publication_sequence_number': seq, 'reception_sequence_number': seq}

    def get_publisher_count(self):
        return self.publishers


def writer_path(tmp_path):
    return os.path.join(tmp_path, 'bag', 'bag_0.mcap')


def _record(tmp_path, subs, max_queue=1_000_000):
    writer = BagWriter(os.path.join(tmp_path, 'bag'), compression='none')
    rec = Recording(writer, depth=1000, max_queue=max_queue, flush_period=0.05)
    for name, sub in subs.items():
        writer.add_topic(name, 'std_msgs/msg/String', [qos_dict()])
        rec.add(TopicState(name, 'std_msgs/msg/String', sub))
    rec.start()
    rec.stop()
    assert rec.error is None
    rec.update_loss_metadata()
    writer.close()
    return rec


def test_sequence_gaps_are_counted_and_every_taken_sample_is_written(tmp_path):
    seqs = [1, 2, 3, 7, 8, 10]          # 3 + 1 missing
    rec = _record(tmp_path, {'/a': _Sub([(b'a%d' % s, s) for s in seqs])})
    state = rec.topics['/a']
    assert (state.received, state.written, state.lost_sequence, state.lost) == (6, 6, 4, 4)
    with open(writer_path(tmp_path), 'rb') as f:
        got = [(m.data, m.sequence, m.publish_time, m.log_time)
               for _, _, m in make_reader(f).iter_messages(log_time_order=True)]
    assert got == [(b'a%d' % s, s, 1_000_000 * s, 1_000_000 * s + 5) for s in seqs]


def test_interleaved_publishers_are_not_counted_as_gaps(tmp_path):
    rec = _record(tmp_path, {'/b': _Sub([(b'x', s) for s in (1, 5, 2, 6, 3, 7)], 2)})
    assert rec.topics['/b'].lost == 0 and rec.topics['/b'].written == 6


def test_a_full_queue_drops_and_counts_every_dropped_sample(tmp_path):
    rec = _record(tmp_path, {'/c': _Sub([(b'c', s) for s in range(1, 51)])}, max_queue=10)
    state = rec.topics['/c']
    assert state.received == 50
    assert state.written + state.lost_queue == 50 and state.lost_queue > 0
    assert state.lost == state.lost_queue
