# dob_tools/bag/recover.py - make a bag whose writer was killed readable again (ROS-free).
"""Recover a bag whose writer died before :meth:`BagWriter.close` (SIGKILL, power loss, disk full).

Such an MCAP file has no summary and no footer, which indexed readers (rosbags, rosbag2) refuse.
Its data section is still a sequence of complete records up to the last flush, possibly followed
by one torn record. :func:`recover_bag` reads records in order with mcap's stream reader (chunk
CRCs checked), stops at the first incomplete or corrupt record, and writes a complete bag (same
schemas, channels, QoS metadata, messages in file order, the recorder's ``custom_data``) plus a
fresh ``metadata.yaml`` - what ``ros2 bag reindex`` does for rosbag2's own bags.

It never destroys data: the new bag is written into a temporary directory inside the bag
directory (same file system), read back and compared message by message with what was salvaged,
and only then moved over the original file (``os.replace``, atomic), then ``metadata.yaml``. A
failure at any step (disk full, unwritable directory, verification mismatch) removes the
temporary files and leaves every byte of the original in place. A bag that is already complete
with a matching ``metadata.yaml`` is left untouched, so running it twice is harmless.

Hand-written on purpose (10.7): neither ``mcap``, ``mcap-ros2-support`` nor ``rosbags`` recovers
a torn file; the record parsing itself is ``mcap``'s ``StreamReader``.

Usage: ``dob_bag recover <bag_dir>`` (or ``python -m dob_tools.bag.recover <bag_dir>``).
"""

import hashlib
import os
import shutil
import sys
import time

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
import yaml

from dob_tools.bag.loss import COMPLETE_KEY, RECOVERED_KEY
from dob_tools.bag.reader import BagError
from dob_tools.bag.writer import BagWriter

__all__ = ['find_mcap', 'read_salvageable', 'recover_bag', 'RecoverResult']

_MAGIC = b'\x89MCAP0\r\n'


def _records(mcap_path):
    """Yield the complete records of an MCAP file in order; return True if the footer was read.

    A chunk is yielded (as its records) only once it was read whole and its CRC checked.
    """
    with open(mcap_path, 'rb') as f:
        reader = StreamReader(f, validate_crcs=True)
        try:
            for record in reader.records:
                yield record
        except Exception:       # noqa: B902 - any torn or corrupt record ends the readable part
            return False
    return True


def read_salvageable(mcap_path):
    """Return the complete records of an MCAP file, stopping at the first torn one.

    Parameters
    ----------
    mcap_path : str
        An MCAP file, complete or cut off.

    Returns
    -------
    schemas : dict
        ``{id: mcap.records.Schema}``.
    channels : dict
        ``{id: mcap.records.Channel}`` in file order.
    messages : list of mcap.records.Message
        In file order.
    complete : bool
        True if the footer was reached (the file was closed properly).

    """
    schemas, channels, messages = {}, {}, []
    complete = _walk(mcap_path, schemas, channels, messages.append)
    return schemas, channels, messages, complete


def _walk(mcap_path, schemas, channels, on_message):
    """Collect schemas and channels, hand each message to ``on_message``; True if complete."""
    gen = _records(mcap_path)
    while True:
        try:
            record = next(gen)
        except StopIteration as stop:
            return bool(stop.value)
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels.setdefault(record.id, record)
        elif isinstance(record, Message):
            on_message(record)


def _scan(mcap_path):
    """Return (schemas, channels, count per channel, digest, t0, t1, complete) of a file."""
    schemas, channels, counts = {}, {}, {}
    digest = hashlib.blake2b(digest_size=16)
    span = []

    def on_message(record):
        if record.channel_id not in channels or \
                channels[record.channel_id].schema_id not in schemas:
            return
        counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
        _digest(digest, channels[record.channel_id].topic, record)
        span[:] = [min(span[0], record.log_time), max(span[1], record.log_time)] if span \
            else [record.log_time, record.log_time]

    complete = _walk(mcap_path, schemas, channels, on_message)
    t0, t1 = span if span else (None, None)
    return schemas, channels, counts, digest.hexdigest(), t0, t1, complete


def _digest(digest, topic, msg):
    digest.update(topic.encode())
    digest.update(msg.log_time.to_bytes(8, 'little'))
    digest.update(msg.publish_time.to_bytes(8, 'little'))
    digest.update(len(msg.data).to_bytes(8, 'little'))
    digest.update(msg.data)


def find_mcap(bag_dir):
    """Return the file name of a bag's MCAP file.

    Parameters
    ----------
    bag_dir : str
        Bag directory.

    Returns
    -------
    str
        The first of ``relative_file_paths`` in ``metadata.yaml`` if that parses and the file
        exists, else the only ``*.mcap`` file of the directory.

    Raises
    ------
    FileNotFoundError
        If there is no such file, or several ``*.mcap`` and no usable ``metadata.yaml``.

    """
    try:
        with open(os.path.join(bag_dir, 'metadata.yaml'), encoding='utf-8') as f:
            info = yaml.safe_load(f)['rosbag2_bagfile_information']
        name = os.path.basename(info['relative_file_paths'][0])
        if os.path.isfile(os.path.join(bag_dir, name)):
            return name
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, IndexError, TypeError):
        pass
    found = sorted(n for n in os.listdir(bag_dir) if n.endswith('.mcap'))
    if len(found) != 1:
        raise FileNotFoundError(f'{bag_dir}: expected one .mcap file, found {found}')
    return found[0]


class RecoverResult:
    """What :func:`recover_bag` did.

    Attributes
    ----------
    counts : dict
        ``{topic: messages}`` of the bag now.
    start_ns, end_ns : int or None
        Log time of the first and last kept message.
    changed : bool
        False if the bag was already complete (nothing written).
    was_complete : bool
        True if the original file had its footer.

    """

    def __init__(self, counts, start_ns, end_ns, changed, was_complete):
        self.counts = counts
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.changed = changed
        self.was_complete = was_complete

    @property
    def message_count(self):
        """Return the number of messages kept."""
        return sum(self.counts.values())

    def describe(self):
        """Return one line: how many messages from which time range, what changed."""
        n = self.message_count
        span = (f'from {_iso(self.start_ns)} to {_iso(self.end_ns)} '
                f'({(self.end_ns - self.start_ns) / 1e9:.3f} s)' if n else '(empty)')
        if not self.changed:
            return f'already complete: {n} messages {span}; nothing changed'
        what = 'rewritten (metadata.yaml was stale)' if self.was_complete else 'recovered'
        return f'{what}: kept {n} messages {span}'


def _iso(ns):
    if ns is None:
        return '?'
    return time.strftime('%Y-%m-%dT%H:%M:%S', time.gmtime(ns // 10**9)) + \
        f'.{ns % 10**9 // 10**6:03d}Z'


def _old_metadata(meta_path):
    try:
        with open(meta_path, encoding='utf-8') as f:
            info = yaml.safe_load(f)['rosbag2_bagfile_information']
        return info if isinstance(info, dict) else None
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError):
        return None


def _metadata_matches(info, file_name, topic_counts):
    if info is None:
        return False
    try:
        listed = {t['topic_metadata']['name']: t['message_count']
                  for t in info['topics_with_message_count']}
        return (info['relative_file_paths'] == [file_name] and listed == topic_counts
                and info['message_count'] == sum(topic_counts.values()))
    except (KeyError, TypeError):
        return False


def recover_bag(bag_dir, keep_original=False):
    """Make a bag complete again, never losing a byte of the original on failure.

    Parameters
    ----------
    bag_dir : str
        Bag directory (written by :class:`~dob_tools.bag.writer.BagWriter` or rosbag2's MCAP
        storage), or its ``.mcap`` file.
    keep_original : bool, optional
        Keep the cut-off file as ``<file>.mcap.orig`` (a hard link: no extra space).

    Returns
    -------
    RecoverResult

    Raises
    ------
    dob_tools.bag.reader.BagError
        One line naming the file and the reason (missing, not MCAP, nothing salvageable, write
        or verification failure); the original is then unchanged.

    """
    path = os.path.abspath(os.fspath(bag_dir))
    if os.path.isfile(path):
        bag_dir, file_name = os.path.split(path)
    elif os.path.isdir(path):
        bag_dir = path
        try:
            file_name = find_mcap(bag_dir)
        except FileNotFoundError as err:
            raise BagError(str(err)) from None
    else:
        raise BagError(f'{path}: no such file or directory')
    mcap_path = os.path.join(bag_dir, file_name)
    meta_path = os.path.join(bag_dir, 'metadata.yaml')
    try:
        with open(mcap_path, 'rb') as f:
            if f.read(len(_MAGIC)) != _MAGIC:
                raise BagError(f'{mcap_path}: not an MCAP file (bad magic); left unchanged')
    except OSError as err:
        raise BagError(f'{mcap_path}: cannot read ({err.strerror})') from None
    schemas, channels, counts, digest, t0, t1, complete = _scan(mcap_path)
    topic_counts = {}
    for cid, ch in channels.items():
        if ch.schema_id in schemas:
            topic_counts[ch.topic] = topic_counts.get(ch.topic, 0) + counts.get(cid, 0)
    old = _old_metadata(meta_path)
    if complete and _metadata_matches(old, file_name, topic_counts):
        return RecoverResult(topic_counts, t0, t1, False, True)
    if not topic_counts:
        raise BagError(f'{mcap_path}: no complete channel or chunk to recover; left unchanged')
    tmp_dir = os.path.join(bag_dir, f'.recover-{os.getpid()}-{time.monotonic_ns()}')
    try:
        _write_copy(tmp_dir, file_name, schemas, channels, mcap_path, old, complete,
                    sum(topic_counts.values()), t0, t1)
        _verify(os.path.join(tmp_dir, file_name), topic_counts, digest)
        if keep_original:
            orig = mcap_path + '.orig'
            if os.path.exists(orig):
                orig = f'{mcap_path}.orig.{time.strftime("%Y%m%d-%H%M%S")}'
            os.link(mcap_path, orig)
        os.replace(os.path.join(tmp_dir, file_name), mcap_path)
        os.replace(os.path.join(tmp_dir, 'metadata.yaml'), meta_path)
        _fsync_dir(bag_dir)
    except (OSError, ValueError) as err:
        reason = getattr(err, 'strerror', None) or str(err)
        raise BagError(f'{mcap_path}: recover failed ({reason}); original left unchanged') \
            from None
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    return RecoverResult(topic_counts, t0, t1, True, complete)


def _write_copy(tmp_dir, file_name, schemas, channels, mcap_path, old, complete, n, t0, t1):
    distro = (old or {}).get('ros_distro') or None
    writer = BagWriter(tmp_dir, file_name=file_name, ros_distro=distro)
    try:
        for key, value in ((old or {}).get('custom_data') or {}).items():
            writer.set_custom_data(key, value)
        if not complete:
            writer.set_custom_data(COMPLETE_KEY, 'false')
            writer.set_custom_data(
                RECOVERED_KEY, f'kept {n} messages from {_iso(t0)} to {_iso(t1)}; '
                'what followed the last complete chunk is lost')
        topic_of = {}
        for cid, channel in channels.items():
            schema = schemas.get(channel.schema_id)
            if schema is None:
                continue
            if not writer.has_topic(channel.topic):
                qos_text = channel.metadata.get('offered_qos_profiles', '')
                qos = yaml.safe_load(qos_text) if qos_text else []
                writer.add_topic(channel.topic, schema.name,
                                 qos if isinstance(qos, list) else [],
                                 type_hash=channel.metadata.get('topic_type_hash', ''),
                                 schema_text=schema.data.decode('utf-8'))
            topic_of[cid] = channel.topic
        for record in _records(mcap_path):
            if isinstance(record, Message) and record.channel_id in topic_of:
                writer.write(topic_of[record.channel_id], record.data, record.log_time,
                             record.publish_time, record.sequence)
        writer.close()
    except BaseException:
        writer.abort()
        raise


def _verify(path, topic_counts, digest):
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        reader = make_reader(f)
        if reader.get_summary() is None:
            raise ValueError(f'verification: {path} has no summary')
        check = hashlib.blake2b(digest_size=16)
        seen = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            _digest(check, channel.topic, message)
    if seen != {t: n for t, n in topic_counts.items() if n} or check.hexdigest() != digest:
        raise ValueError('verification: the rewritten file differs from what was salvaged')


def _fsync_dir(path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def main(argv=None):
    """Recover the bags given on the command line; 0 if every one is complete now."""
    from dob_tools.bag.cli import _Parser
    parser = _Parser(prog='dob_bag recover', description=__doc__.splitlines()[0])
    parser.add_argument('bags', nargs='+', help='bag directories (or their .mcap files)')
    parser.add_argument('--keep-original', action='store_true',
                        help='keep the cut-off file as <bag>_0.mcap.orig (hard link)')
    args = parser.parse_args(argv)
    status = 0
    for bag in args.bags:
        try:
            result = recover_bag(bag, keep_original=args.keep_original)
        except BagError as err:
            print(f'error: {err}', file=sys.stderr, flush=True)
            status = 1
            continue
        print(f'{bag}: {result.describe()}', *(f'  {t}: {n}' for t, n in
                                               sorted(result.counts.items())), sep='\n',
              flush=True)
    return status


if __name__ == '__main__':
    sys.exit(main())
