# dob_tools/bag/reader.py - open any rosbag2-compatible bag with a library (ROS-free).
"""Open a rosbag2 bag (MCAP or SQLite 3 storage) or a bare ``.mcap`` file, written by anyone.

MCAP storage is read with the ``mcap`` library (summary, statistics, channels' QoS metadata,
messages in log-time order); SQLite 3 storage with ``rosbags``. ``rosbags``' bag-directory
reader is not used for MCAP because it yields no message, silently, for a topic whose QoS in
``metadata.yaml`` differs from the channel's (a bag edited or written by another tool would look
empty). :meth:`Bag.columns` gives a topic's fields as numpy columns: each storage file read by
``rosbags`` on its own (nothing matched against ``metadata.yaml``) and decoded with ``rosbags``
(:mod:`dob_tools.bag.columns`).

Every problem with the input (missing path, not a bag, torn or corrupt file) is a
:class:`BagError` whose text is one line naming the file and the reason.
"""

import os

from dob_common.files import check_regular, InputFileError, load_yaml, parse_yaml

from dob_tools.bag.errors import BagError, MAX_MCAP_BYTES, MAX_METADATA_BYTES
from dob_tools.bag.scan import check_integrity, file_damage

__all__ = ['Bag', 'BagError', 'MAX_MCAP_BYTES', 'MAX_METADATA_BYTES', 'check_integrity',
           'file_damage', 'open_bag', 'TopicInfo']


class TopicInfo:
    """One topic of a bag: name, type, message count, offered QoS (list of v9 dicts).

    ``definition`` is the type's schema as the bag holds it: ``(encoding, text)``, e.g.
    ``('ros2msg', 'std_msgs/Header header ...')`` (``('', '')`` if it holds none).
    """

    __slots__ = ('name', 'type', 'count', 'qos', 'serialization_format', 'definition')

    def __init__(self, name, type_name, count, qos, serialization_format='cdr',
                 definition=('', '')):
        self.name = name
        self.type = type_name
        self.count = int(count)
        self.qos = list(qos or [])
        self.serialization_format = serialization_format
        self.definition = definition

    def __repr__(self):
        """Return ``TopicInfo(name, type, count)``."""
        return f'TopicInfo({self.name!r}, {self.type!r}, {self.count})'


def _parse_qos(text):
    """Return the QoS list of an ``offered_qos_profiles`` value (YAML text or list)."""
    if isinstance(text, list):
        return text
    if not text:
        return []
    try:
        value = parse_yaml(str(text), 'offered_qos_profiles', max_nodes=10_000)
    except InputFileError:
        return []           # unreadable or oversized QoS text: shown as unknown ('-')
    return value if isinstance(value, list) else []


def _load_metadata(path):
    """Return ``rosbag2_bagfile_information`` of ``<dir>/metadata.yaml``, or None if absent."""
    meta_path = os.path.join(path, 'metadata.yaml')
    if not os.path.lexists(meta_path):
        return None
    try:
        doc = load_yaml(meta_path, MAX_METADATA_BYTES)
    except InputFileError as err:
        raise BagError(f'not a rosbag2 metadata.yaml: {err}') from None
    try:
        info = doc['rosbag2_bagfile_information']
        if not isinstance(info, dict):
            raise TypeError('not a mapping')
        return info
    except (KeyError, TypeError) as err:
        raise BagError(f'{meta_path}: not a rosbag2 metadata.yaml '
                       f'({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ""})'
                       ) from None


def _storage_files(path, info):
    """Return the absolute storage files of ``relative_file_paths``, each inside the bag."""
    rel = info.get('relative_file_paths') or []
    if not isinstance(rel, list) or not all(isinstance(r, str) for r in rel):
        raise BagError(f'{os.path.join(path, "metadata.yaml")}: relative_file_paths is not a '
                       'list of file names')
    root = os.path.realpath(path)
    files = []
    for r in rel:
        full = os.path.realpath(os.path.join(path, r))
        if os.path.isabs(r) or os.path.commonpath([root, full]) != root or full == root:
            raise BagError(f'{os.path.join(path, "metadata.yaml")}: relative_file_paths entry '
                           f'{r!r} leaves the bag directory; refused')
        files.append(full)
    missing = [f for f in files if not os.path.lexists(f)]
    if not files or missing:
        raise BagError(f'{path}: storage file missing: {missing[0] if missing else "(none)"}')
    for f in files:
        _regular(f)
    return files


def _regular(path):
    try:
        check_regular(path, MAX_MCAP_BYTES)
    except InputFileError as err:
        raise BagError(str(err)) from None


class Bag:
    """An open bag; see :func:`open_bag`.

    Attributes
    ----------
    path : str
        What was opened (directory or ``.mcap`` file).
    storage : str
        ``'mcap'`` or ``'sqlite3'``.
    files : list of str
        Absolute paths of the storage files.
    topics : dict
        ``{name: TopicInfo}`` in file order.
    start_ns, end_ns : int
        Log time of the first and last message (0 if empty).
    custom_data : dict
        ``custom_data`` of the bag's metadata (``{}`` if none).
    ros_distro : str
        As recorded (``''`` if unknown).

    """

    def __init__(self, path, storage, files, topics, start_ns, end_ns, custom_data,
                 ros_distro, metadata=None):
        self.path = path
        self.storage = storage
        self.files = files
        self.topics = topics
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.custom_data = dict(custom_data or {})
        self.ros_distro = ros_distro or ''
        self.metadata = metadata

    @property
    def message_count(self):
        """Return the number of messages of every topic."""
        return sum(t.count for t in self.topics.values())

    @property
    def duration_ns(self):
        """Return ``end_ns - start_ns``."""
        return max(0, self.end_ns - self.start_ns)

    @property
    def size_bytes(self):
        """Return the total size of the storage files."""
        return sum(os.path.getsize(f) for f in self.files)

    def messages(self, topics=None):
        """Yield ``(topic, log_time_ns, publish_time_ns, data)`` in log-time order.

        Parameters
        ----------
        topics : iterable of str, optional
            Only these topics (default all).

        Raises
        ------
        BagError
            If a file turns out to be corrupt while reading.

        """
        wanted = None if topics is None else set(topics)
        if self.storage == 'sqlite3':
            yield from self._sqlite_messages(wanted)
            return
        from mcap.exceptions import McapError
        from mcap.reader import make_reader
        for path in self.files:
            try:
                with open(path, 'rb') as f:
                    reader = make_reader(f, validate_crcs=True)
                    for _, channel, message in reader.iter_messages(
                            topics=None if wanted is None else sorted(wanted),
                            log_time_order=True):
                        yield channel.topic, message.log_time, message.publish_time, \
                            message.data
            except (McapError, OSError, ValueError, EOFError) as err:
                raise BagError(f'{path}: cannot read messages ({type(err).__name__}: '
                               f'{_first_line(err)})') from None

    def columns(self, topic, fields):
        """Return the fields of every message of ``topic``, one numpy array each (log-time order).

        Decoded with ``rosbags`` and the bag's own schema (:mod:`dob_tools.bag.columns`).

        Parameters
        ----------
        topic : str
            A topic of the bag.
        fields : iterable of str
            Dotted field paths, e.g. ``['header.stamp', 'joints.name', 'joints.position']``
            (ControllerState) or ``['header.stamp', 'name', 'position']`` (JointState).

        Returns
        -------
        dict
            ``field -> ndarray`` with one row per message: ``(n,)`` for a value, ``(n, k)``
            through a sequence; a ``Time`` stamp as int64 ns, strings as ``str`` objects.

        Raises
        ------
        BagError
            No message on ``topic``, a field the type does not have, bytes that do not decode,
            or a damaged bag (one line; messages are counted against the bag's statistics and
            every chunk read is CRC-checked).

        """
        from dob_tools.bag.columns import decode_columns, FieldError, typestore
        info = self.topics.get(topic)
        try:
            raws = self._raw(topic) if info else []
            if not raws:
                raise BagError(f'{self.path}: no message on {topic}')
            if self.storage == 'mcap' and info.count and len(raws) != info.count:
                raise BagError(f'{self.path}: {len(raws)} of the {info.count} messages on '
                               f'{topic} read')
            store = typestore(info.type, *info.definition)
            return decode_columns(store, info.type, raws, fields)
        except FieldError as err:
            raise BagError(f'{self.path}: {topic} ({info.type}): {err}') from None
        except (BagError, *_decode_errors()) as err:
            damage = check_integrity(self)
            if damage:
                raise BagError(f'{self.path}: damaged bag: {damage} (dob_bag recover salvages '
                               'it)') from None
            if isinstance(err, BagError):
                raise
            raise BagError(f'{self.path}: cannot decode {topic} ({type(err).__name__}: '
                           f'{_first_line(err)})') from None

    def _raw(self, topic):
        """Return the serialised messages of ``topic`` in log-time order, read with rosbags.

        rosbags' reader of one storage file checks every chunk's CRC and reads one topic about
        twice as fast as ``mcap``'s; a file is opened by itself, so the channels' QoS is not
        matched against ``metadata.yaml`` (see the module's note).
        """
        from rosbags.rosbag2 import Reader, ReaderError
        raws = []
        for source in self.files if self.storage == 'mcap' else [self.path]:
            try:
                with Reader(source) as reader:
                    conns = [c for c in reader.connections if c.topic == topic]
                    raws += [bytes(raw) for _, _, raw in reader.messages(connections=conns)]
            except (ReaderError, OSError, ValueError, EOFError) as err:
                raise BagError(f'{source}: cannot read messages ({type(err).__name__}: '
                               f'{_first_line(err)})') from None
        return raws

    def _sqlite_messages(self, wanted):
        from rosbags.rosbag2 import Reader
        with Reader(self.path) as reader:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            for conn, stamp, raw in reader.messages(connections=conns):
                yield conn.topic, stamp, stamp, bytes(raw)


def _decode_errors():
    """Return what decoding messages raises on bytes that are not what they claim."""
    import struct

    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError
    return (SerdeError, TypesysError, struct.error, EOFError, IndexError, KeyError,
            UnicodeDecodeError, ValueError, AttributeError, TypeError)


def _first_line(err):
    text = str(err)
    return text.splitlines()[0] if text else type(err).__name__


def _read_mcap_summary(path):
    """Return (topics, start, end, custom_data, ros_distro) of one complete MCAP file."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    try:
        with open(path, 'rb') as f:
            magic = f.read(8)
            if magic[:5] != b'\x89MCAP':
                raise BagError(f'{path}: not an MCAP file (bad magic)')
            f.seek(-8, os.SEEK_END)
            if f.read(8) != b'\x89MCAP0\r\n':
                raise BagError(f'{path}: incomplete MCAP file (no footer: writer killed or '
                               f'disk full?) - run: dob_bag recover '
                               f'{os.path.dirname(path) or "."}')
            f.seek(0)
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise BagError(f'{path}: incomplete MCAP file (no summary; writer killed?) - '
                               f'run: dob_bag recover {os.path.dirname(path) or "."}')
            stats = summary.statistics
            counts = dict(stats.channel_message_counts) if stats else {}
            topics = {}
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                info = topics.get(ch.topic)
                if info is None:
                    topics[ch.topic] = TopicInfo(
                        ch.topic, schema.name if schema else '', counts.get(cid, 0),
                        _parse_qos(ch.metadata.get('offered_qos_profiles', '')),
                        ch.message_encoding,
                        (schema.encoding, schema.data.decode('utf-8', 'replace')) if schema
                        else ('', ''))
                else:
                    info.count += counts.get(cid, 0)
            start = stats.message_start_time if stats and stats.message_count else 0
            end = stats.message_end_time if stats and stats.message_count else 0
            custom, distro = {}, ''
            try:
                for record in reader.iter_metadata():
                    if record.name == 'rosbag2':
                        distro = record.metadata.get('ROS_DISTRO', '')
                        meta = parse_yaml(record.metadata.get('serialized_metadata', ''),
                                          f'{path}: rosbag2 metadata record')
                        if isinstance(meta, dict) and isinstance(meta.get('custom_data'), dict):
                            custom = meta['custom_data']
            except (McapError, ValueError):
                pass        # no usable metadata record: the bag has no custom_data
            return topics, start, end, custom, distro
    except BagError:
        raise
    except FileNotFoundError:
        raise BagError(f'{path}: no such file') from None
    except (McapError, OSError, ValueError, EOFError, KeyError) as err:
        raise BagError(f'{path}: corrupt MCAP file ({type(err).__name__}: '
                       f'{_first_line(err)})') from None


def _only_mcap(path):
    """Return ``[name]`` of the one ``.mcap`` file of a directory (BagError otherwise)."""
    found = sorted(n for n in os.listdir(path) if n.endswith('.mcap'))
    if len(found) != 1:
        raise BagError(f'{path}: not a bag (no metadata.yaml file list and {len(found)} .mcap '
                       'files)')
    return found


def open_bag(path):
    """Open a bag directory or a bare ``.mcap`` file (reads the summary, not the messages).

    Parameters
    ----------
    path : str
        A rosbag2 bag directory (``metadata.yaml`` + storage files; a directory without
        ``metadata.yaml`` but with exactly one ``.mcap`` file is accepted too) or an ``.mcap``
        file.

    Returns
    -------
    Bag

    Raises
    ------
    BagError
        One line naming the file and the reason: missing, not a bag, incomplete (no summary:
        run ``dob_bag recover``), corrupt, unsupported storage.

    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise BagError(f'{path}: no such file or directory')
    if not os.path.isdir(path):
        _regular(path)
        topics, start, end, custom, distro = _read_mcap_summary(path)
        return Bag(path, 'mcap', [os.path.abspath(path)], topics, start, end, custom, distro)
    info = _load_metadata(path)
    if info is None:
        file_path = os.path.join(path, _only_mcap(path)[0])
        _regular(file_path)
        topics, start, end, custom, distro = _read_mcap_summary(file_path)
        return Bag(path, 'mcap', [os.path.abspath(file_path)], topics, start, end, custom,
                   distro)
    storage = str(info.get('storage_identifier', ''))
    if 'relative_file_paths' not in info and storage == 'mcap':
        info = {**info, 'relative_file_paths': _only_mcap(path)}     # a minimal metadata.yaml
    files = _storage_files(path, info)
    custom = info.get('custom_data') or {}
    if not isinstance(custom, dict):
        raise BagError(f'{os.path.join(path, "metadata.yaml")}: custom_data is not a mapping')
    distro = info.get('ros_distro', '')
    if storage == 'mcap':
        topics, start, end = {}, None, None
        for f in files:
            t_f, s_f, e_f, _, d_f = _read_mcap_summary(f)
            for name, t in t_f.items():
                if name in topics:
                    topics[name].count += t.count
                else:
                    topics[name] = t
            if t_f and any(t.count for t in t_f.values()):
                start = s_f if start is None else min(start, s_f)
                end = e_f if end is None else max(end, e_f)
            distro = distro or d_f
        return Bag(path, 'mcap', files, topics, start or 0, end or 0, custom, distro, info)
    if storage == 'sqlite3':
        from rosbags.rosbag2 import Reader
        from rosbags.rosbag2.errors import ReaderError
        from rosbags.rosbag2.metadata import dump_qos_v9
        try:
            with Reader(path) as reader:
                topics = {}
                for c in reader.connections:
                    topics[c.topic] = TopicInfo(
                        c.topic, c.msgtype, c.msgcount,
                        dump_qos_v9(list(c.ext.offered_qos_profiles)),
                        c.ext.serialization_format,
                        ('ros2idl' if c.msgdef.format.name == 'IDL' else 'ros2msg',
                         c.msgdef.data))
                start, end = (reader.start_time, reader.end_time) if reader.message_count \
                    else (0, 0)
        except (ReaderError, OSError, ValueError) as err:
            raise BagError(f'{path}: cannot read sqlite3 bag ({_first_line(err)})') from None
        return Bag(path, 'sqlite3', files, topics, start, end, custom, distro, info)
    raise BagError(f'{path}: unsupported storage {storage!r} (mcap and sqlite3 are)')
