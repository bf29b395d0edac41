# dob_tools/bag/recover.py - make a bag whose writer was killed readable again (ROS-free).
"""Recover a bag whose writer died before :meth:`BagWriter.close` (SIGKILL, power loss, disk full).

Such an MCAP file has no summary and no footer, which indexed readers (rosbags, rosbag2) refuse.
Its data section is still a sequence of complete records up to the last flush, possibly followed
by one torn record. :func:`recover_bag` reads every intact record with
:func:`dob_tools.bag.scan.scan_mcap` (chunk CRCs checked; a corrupt chunk is skipped, not the end
of the reading) and writes a complete bag (same schemas, channels, QoS metadata, messages in
file order, the recorder's ``custom_data``) plus a fresh ``metadata.yaml`` - what
``ros2 bag reindex`` does for rosbag2's own bags.

It never destroys data. The new bag is written into a temporary directory on the same file
system, read back and compared message by message with what was read. It replaces the original
file (``os.replace``, atomic, then ``metadata.yaml``) only if the original holds nothing else:
after a torn tail the original stays as ``<file>.orig`` (hard link), and a file with a corrupt
chunk is not replaced at all - the salvaged bag goes to ``<bag>.recovered`` and the command
ends with status 1. A failure at any step (disk full, unwritable directory, verification
mismatch) removes the temporary files and leaves every byte of the original in place. A bag
that is already complete with a matching ``metadata.yaml`` is left untouched, so running it
twice is harmless.

Hand-written on purpose: neither ``mcap``, ``mcap-ros2-support`` nor ``rosbags`` recovers a
torn or damaged file; the record parsing itself is ``mcap``'s.

Usage: ``dob_bag recover <bag_dir>`` (:mod:`dob_tools.bag.cli`).
"""

import hashlib
import os
import shutil
import time

from dob_common.files import check_regular, InputFileError, load_yaml, parse_yaml

from dob_tools.bag.loss import COMPLETE_KEY, RECOVERED_KEY
from dob_tools.bag.reader import BagError, MAX_MCAP_BYTES, MAX_METADATA_BYTES
from dob_tools.bag.scan import scan_mcap
from dob_tools.bag.writer import BagWriter

__all__ = ['find_mcap', 'read_salvageable', 'recover_bag', 'RecoverResult']


def read_salvageable(mcap_path):
    """Return the intact records of an MCAP file (every intact chunk, also after a bad one).

    Returns
    -------
    schemas : dict
        ``{id: mcap.records.Schema}``.
    channels : dict
        ``{id: mcap.records.Channel}`` in file order.
    messages : list of mcap.records.Message
        In file order.
    complete : bool
        True if the footer was reached and nothing of the file went unread.

    """
    messages = []
    scan = scan_mcap(mcap_path, lambda record, _: messages.append(record))
    return scan.schemas, scan.channels, messages, scan.complete and scan.intact


def _scan(mcap_path, on_kept=None):
    """Return (messages per topic, digest, t0, t1, ScanResult) of a file.

    Only messages whose channel and schema came before them are kept (and handed to
    ``on_kept(channel, schema, message)``).
    """
    counts, span = {}, []
    digest = hashlib.blake2b(digest_size=16)

    def on_message(record, scan):
        channel = scan.channels.get(record.channel_id)
        if channel is None or channel.schema_id not in scan.schemas:
            return
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        _digest(digest, channel.topic, record)
        span[:] = [min(span[0], record.log_time), max(span[1], record.log_time)] if span \
            else [record.log_time, record.log_time]
        if on_kept is not None:
            on_kept(channel, scan.schemas[channel.schema_id], record)

    result = scan_mcap(mcap_path, on_message)
    t0, t1 = span if span else (None, None)
    return counts, digest.hexdigest(), t0, t1, result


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
        The first of ``relative_file_paths`` in ``metadata.yaml`` if that parses and names a
        regular file of the directory itself, else the only ``*.mcap`` file of the directory.

    Raises
    ------
    FileNotFoundError
        If there is no such file, or several ``*.mcap`` and no usable ``metadata.yaml``.

    """
    info = _old_metadata(os.path.join(bag_dir, 'metadata.yaml'))
    try:
        name = str(info['relative_file_paths'][0])
        if os.path.basename(name) == name and os.path.isfile(os.path.join(bag_dir, name)):
            return name
    except (KeyError, IndexError, TypeError):
        pass            # no usable metadata.yaml: the directory's only .mcap file below
    found = sorted(n for n in os.listdir(bag_dir) if n.endswith('.mcap'))
    if len(found) != 1:
        raise FileNotFoundError(f'{bag_dir}: expected one .mcap file, found {found}')
    return found[0]


class RecoverResult:
    """What :func:`recover_bag` did.

    Attributes
    ----------
    counts : dict
        ``{topic: messages}`` of the bag now (or of the salvaged copy, see ``out_dir``).
    start_ns, end_ns : int or None
        Log time of the first and last kept message.
    changed : bool
        False if the bag was already complete (nothing written).
    was_complete : bool
        True if the original file had its footer.
    original : str or None
        Where the original file was kept (``<file>.orig``) when it was replaced.
    out_dir : str or None
        Set when the file had corrupt chunks: the salvaged bag was written here and the
        original bag left untouched.
    problems : str
        What the original holds that could not be read (``''`` if nothing).

    """

    def __init__(self, counts, start_ns, end_ns, changed, was_complete, original=None,
                 out_dir=None, problems=''):
        self.counts = counts
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.changed = changed
        self.was_complete = was_complete
        self.original = original
        self.out_dir = out_dir
        self.problems = problems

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
        if self.out_dir:
            return (f'NOT recovered in place: {self.problems}; the {n} readable messages '
                    f'{span} were written to {self.out_dir}; the original is left unchanged')
        what = 'rewritten (metadata.yaml was stale)' if self.was_complete else 'recovered'
        kept = f'; original kept as {self.original}' if self.original else ''
        lost = f' ({self.problems})' if self.problems else ''
        return f'{what}: kept {n} messages {span}{lost}{kept}'


def _iso(ns):
    if ns is None:
        return '?'
    return time.strftime('%Y-%m-%dT%H:%M:%S', time.gmtime(ns // 10**9)) + \
        f'.{ns % 10**9 // 10**6:03d}Z'


def _old_metadata(meta_path):
    """Return ``rosbag2_bagfile_information`` of a bounded, regular metadata.yaml, or None."""
    try:
        info = load_yaml(meta_path, MAX_METADATA_BYTES)['rosbag2_bagfile_information']
        return info if isinstance(info, dict) else None
    except (InputFileError, KeyError, TypeError):
        return None         # absent or unusable: a fresh metadata.yaml is written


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


def _locate(bag_dir):
    path = os.path.abspath(os.fspath(bag_dir))
    if not os.path.exists(path):
        raise BagError(f'{path}: no such file or directory')
    if os.path.isdir(path):
        try:
            file_name = find_mcap(path)
        except FileNotFoundError as err:
            raise BagError(str(err)) from None
        path = os.path.join(path, file_name)
    try:
        check_regular(path, MAX_MCAP_BYTES)
    except InputFileError as err:
        raise BagError(f'{err}; left unchanged') from None
    return os.path.split(path)


def recover_bag(bag_dir, keep_original=False):
    """Make a bag complete again; never destroy a message of the original.

    The original file is replaced only when everything it holds was read (killed at a record
    boundary, or only the summary or ``metadata.yaml`` missing or stale). A torn tail (a record
    cut off by the kill) or a damaged summary after the data section is not readable but not
    proven empty either: the file is replaced and the original kept as ``<file>.orig`` (a hard
    link). A file with a corrupt chunk or region in its data section, or whose statistics count
    more messages than could be read, is never replaced: every intact chunk, also those after
    the bad one, is written to a new bag ``<bag>.recovered`` next to it and the original bag is
    left unchanged.

    Parameters
    ----------
    bag_dir : str
        Bag directory (written by :class:`~dob_tools.bag.writer.BagWriter` or rosbag2's MCAP
        storage), or its ``.mcap`` file.
    keep_original : bool, optional
        Keep the original file as ``<file>.mcap.orig`` also when it is replaced losslessly.

    Returns
    -------
    RecoverResult

    Raises
    ------
    dob_tools.bag.reader.BagError
        One line naming the file and the reason (missing, not MCAP, not a regular file, nothing
        salvageable, write or verification failure); the original is then unchanged.

    """
    bag_dir, file_name = _locate(bag_dir)
    mcap_path = os.path.join(bag_dir, file_name)
    meta_path = os.path.join(bag_dir, 'metadata.yaml')
    topic_counts, digest, t0, t1, scan = _scan(mcap_path)
    old = _old_metadata(meta_path)
    if scan.complete and scan.intact and _metadata_matches(old, file_name, topic_counts):
        return RecoverResult(topic_counts, t0, t1, False, True)
    if not topic_counts:
        raise BagError(f'{mcap_path}: no complete channel or chunk to recover'
                       + (f' ({scan.problems()})' if scan.problems() else '')
                       + '; left unchanged')
    problems = scan.problems()
    stats_differ = scan.statistics is not None and \
        scan.statistics.message_count != scan.message_count
    if any(b.in_data for b in scan.bad) or stats_differ:
        return _salvage_beside(bag_dir, file_name, mcap_path, old, scan, topic_counts,
                               digest, t0, t1)
    tmp_dir = os.path.join(bag_dir, f'.recover-{os.getpid()}-{time.monotonic_ns()}')
    original = None
    try:
        _write_copy(tmp_dir, file_name, mcap_path, old, scan.complete and scan.intact,
                    sum(topic_counts.values()), t0, t1, problems)
        _verify(os.path.join(tmp_dir, file_name), topic_counts, digest)
        if keep_original or not scan.intact:
            original = mcap_path + '.orig'
            if os.path.exists(original):
                original = f'{mcap_path}.orig.{time.strftime("%Y%m%d-%H%M%S")}'
            os.link(mcap_path, original)
        os.replace(os.path.join(tmp_dir, file_name), mcap_path)
        os.replace(os.path.join(tmp_dir, 'metadata.yaml'), meta_path)
        _fsync_dir(bag_dir)
    except (OSError, ValueError) as err:
        reason = getattr(err, 'strerror', None) or str(err)
        raise BagError(f'{mcap_path}: recover failed ({reason}); original left unchanged') \
            from None
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    return RecoverResult(topic_counts, t0, t1, True, scan.complete, original, None, problems)


def _salvage_beside(bag_dir, file_name, mcap_path, old, scan, topic_counts, digest, t0, t1):
    """Write every intact message into ``<bag>.recovered``; leave the original untouched."""
    out_dir = bag_dir.rstrip(os.sep) + '.recovered'
    if os.path.lexists(out_dir):
        raise BagError(f'{mcap_path}: corrupt ({scan.problems()}); {out_dir} exists already '
                       '(move it away to salvage again); original left unchanged')
    tmp_dir = f'{out_dir}.tmp-{os.getpid()}-{time.monotonic_ns()}'
    try:
        _write_copy(tmp_dir, file_name, mcap_path, old, False, sum(topic_counts.values()),
                    t0, t1, scan.problems())
        _verify(os.path.join(tmp_dir, file_name), topic_counts, digest)
        os.rename(tmp_dir, out_dir)
        _fsync_dir(os.path.dirname(out_dir))
    except (OSError, ValueError) as err:
        reason = getattr(err, 'strerror', None) or str(err)
        raise BagError(f'{mcap_path}: salvage into {out_dir} failed ({reason}); original '
                       'left unchanged') from None
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    return RecoverResult(topic_counts, t0, t1, True, scan.complete, None, out_dir,
                         scan.problems())


def _write_copy(tmp_dir, file_name, mcap_path, old, whole, n, t0, t1, problems):
    distro = (old or {}).get('ros_distro') or None
    writer = BagWriter(tmp_dir, file_name=file_name, ros_distro=distro)
    try:
        for key, value in ((old or {}).get('custom_data') or {}).items():
            writer.set_custom_data(key, value)
        if not whole:
            writer.set_custom_data(COMPLETE_KEY, 'false')
            writer.set_custom_data(
                RECOVERED_KEY, f'kept {n} messages from {_iso(t0)} to {_iso(t1)}; '
                + (f'not readable: {problems}' if problems else
                   'what followed the last complete chunk is lost'))

        def on_kept(channel, schema, record):
            topic = channel.topic
            if not writer.has_topic(topic):
                qos_text = channel.metadata.get('offered_qos_profiles', '')
                try:
                    qos = parse_yaml(qos_text, 'offered_qos_profiles', 10_000) if qos_text \
                        else []
                except InputFileError:
                    qos = []        # an unreadable QoS text: the topic is kept without it
                writer.add_topic(topic, schema.name, qos if isinstance(qos, list) else [],
                                 type_hash=channel.metadata.get('topic_type_hash', ''),
                                 schema_text=schema.data.decode('utf-8', 'replace'))
            writer.write(topic, record.data, record.log_time, record.publish_time,
                         record.sequence)

        _scan(mcap_path, on_kept)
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
