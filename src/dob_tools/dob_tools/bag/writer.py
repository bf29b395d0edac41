# dob_tools/bag/writer.py - rosbag2-compatible MCAP bag writer (ROS-free).
"""Write a rosbag2 bag directory with one MCAP file and a ``metadata.yaml`` (version 9).

Layout (as rosbag2 Jazzy writes it with ``-s mcap``)::

    <bag>/metadata.yaml
    <bag>/<bag>_0.mcap      profile 'ros2', chunked (zstd), message + chunk indexes, statistics

One ``ros2msg`` schema per type (:func:`dob_tools.bag.schema.message_definition`), one ``cdr``
channel per topic whose metadata holds ``offered_qos_profiles`` (YAML text of the QoS list) and
``topic_type_hash``; ``metadata.yaml`` lists the same QoS dicts, so readers that compare the two
(rosbags) see the same profiles.

Library use: the MCAP file is written by the ``mcap`` Writer (records, chunking, compression,
indexes, statistics, summary, CRCs). Hand-written here, because no pinned library offers it
separately: ``metadata.yaml`` (``rosbags.rosbag2.Writer`` builds it only inside its own
``close()`` and owns the MCAP file too, keeping every chunk's index in memory until then, so it
cannot flush a crash-recoverable file periodically) and the QoS dicts of :func:`qos_dict` (the
v9 form rosbags' ``parse_qos`` reads back; tested). ``mcap_ros2.writer.Writer`` writes no
channel metadata (no QoS), so rosbag2 and rosbags would not see the topics' QoS.

Durability: :meth:`BagWriter.flush` ends the current chunk, writes it and its message indexes to
the file and flushes the file object to the OS, then rewrites ``metadata.yaml``. After a SIGKILL
the file has no summary and no footer: every message written before the last flush is in complete
chunks, and :func:`dob_tools.bag.recover.recover_bag` rewrites the file into a complete bag.
"""

import os
import time

from mcap.writer import CompressionType, Writer
import yaml

from dob_tools.bag.schema import message_definition

__all__ = ['BagWriter', 'DURATION_INFINITE_NS', 'METADATA_VERSION', 'qos_dict']

METADATA_VERSION = 9
DURATION_INFINITE_NS = 2**63 - 1      # RMW_DURATION_INFINITE
_LIBRARY = 'dob_tools.bag'
_open_file = open       # every file this module writes is opened here (fault-injection seam)


def _duration(ns):
    return {'sec': int(ns) // 10**9, 'nsec': int(ns) % 10**9}


def qos_dict(history='keep_last', depth=0, reliability='reliable', durability='volatile',
             deadline_ns=DURATION_INFINITE_NS, lifespan_ns=DURATION_INFINITE_NS,
             liveliness='automatic', liveliness_lease_duration_ns=DURATION_INFINITE_NS,
             avoid_ros_namespace_conventions=False):
    """Return one QoS profile as rosbag2 (metadata version 9) serialises it.

    Parameters
    ----------
    history, reliability, durability, liveliness : str
        Policy names in lower case (``'keep_last'``, ``'best_effort'``, ``'transient_local'``,
        ``'automatic'``, ``'unknown'``, ...).
    depth : int >= 0
        History depth (0 as discovered from a publisher).
    deadline_ns, lifespan_ns, liveliness_lease_duration_ns : int >= 0
        Durations [ns]; ``DURATION_INFINITE_NS`` for infinite.
    avoid_ros_namespace_conventions : bool
        As in ``rmw_qos_profile_t``.

    Returns
    -------
    dict
        Keys history, depth, reliability, durability, deadline, lifespan, liveliness,
        liveliness_lease_duration, avoid_ros_namespace_conventions; durations as
        ``{'sec': int, 'nsec': int}``.

    Examples
    --------
    >>> qos_dict()['deadline']
    {'sec': 9223372036, 'nsec': 854775807}

    """
    return {
        'history': str(history).lower(),
        'depth': int(depth),
        'reliability': str(reliability).lower(),
        'durability': str(durability).lower(),
        'deadline': _duration(deadline_ns),
        'lifespan': _duration(lifespan_ns),
        'liveliness': str(liveliness).lower(),
        'liveliness_lease_duration': _duration(liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


# libyaml's emitter where PyYAML has it: the same text, 4-5x less CPU than the Python emitter
# (metadata.yaml is rewritten on every flush, in the recorder's writer thread)
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def _dump(data):
    return yaml.dump(data, Dumper=_DUMPER, sort_keys=False, default_flow_style=False)


class _Topic:
    __slots__ = ('name', 'type', 'qos', 'type_hash', 'channel_id', 'count')

    def __init__(self, name, type_name, qos, type_hash, channel_id):
        self.name = name
        self.type = type_name
        self.qos = qos
        self.type_hash = type_hash
        self.channel_id = channel_id
        self.count = 0


class BagWriter:
    """A rosbag2 bag directory being written: ``<bag>/<bag>_0.mcap`` and ``metadata.yaml``.

    Parameters
    ----------
    bag_dir : str
        Bag directory; created if missing. Refused if it already holds ``metadata.yaml`` or the
        MCAP file (as rosbag2 refuses to overwrite a bag).
    chunk_size : int > 0, optional
        Uncompressed size [bytes] at which a chunk is ended between flushes (mcap default 1 MiB).
    compression : {'zstd', 'lz4', 'none'}, optional
        Chunk compression (``metadata.yaml`` compression stays empty: that is rosbag2's file or
        message compression, not MCAP chunk compression).
    prefixes : list of str, optional
        Install prefixes for ``.msg`` look-up; default ``AMENT_PREFIX_PATH``.
    ros_distro : str, optional
        Written to ``metadata.yaml``; default ``$ROS_DISTRO`` or ``'jazzy'``.
    fsync : bool, optional
        Also ``os.fsync`` on every flush (survives power loss, not only a killed process).
    file_name : str, optional
        Name of the MCAP file inside the bag; default ``<bag>_0.mcap``.

    Notes
    -----
    ``metadata.yaml`` is written when the bag is opened (no topics), on every :meth:`flush`
    (counts of what is in the file) and on :meth:`close`, each time atomically (write + rename),
    with the ``custom_data`` set by :meth:`set_custom_data`. Not thread-safe: call it from one
    thread. An ``OSError`` while writing (disk full, I/O error) propagates; the file then holds
    every chunk of the last successful :meth:`flush`, and :meth:`abort` closes it without a
    summary, for :func:`dob_tools.bag.recover.recover_bag`.

    """

    def __init__(self, bag_dir, chunk_size=1024 * 1024, compression='zstd', prefixes=None,
                 ros_distro=None, fsync=False, file_name=None):
        self.bag_dir = os.path.abspath(bag_dir)
        self.name = os.path.basename(self.bag_dir.rstrip(os.sep))
        self.file_name = file_name or f'{self.name}_0.mcap'
        self.mcap_path = os.path.join(self.bag_dir, self.file_name)
        self.metadata_path = os.path.join(self.bag_dir, 'metadata.yaml')
        for path in (self.mcap_path, self.metadata_path):
            if os.path.exists(path):
                raise FileExistsError(f'{path} exists: refusing to overwrite a bag')
        os.makedirs(self.bag_dir, exist_ok=True)
        self.ros_distro = ros_distro or os.environ.get('ROS_DISTRO') or 'jazzy'
        self._prefixes = prefixes
        self._fsync = fsync
        self._topics = {}
        self._schema_ids = {}
        self._start_ns = None
        self._end_ns = None
        self._count = 0
        self._closed = False
        self._custom_data = {}
        compressions = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                        'none': CompressionType.NONE}
        self._file = _open_file(self.mcap_path, 'wb')
        self._mcap = Writer(self._file, chunk_size=chunk_size,
                            compression=compressions[compression])
        self._mcap.start(profile='ros2', library=_LIBRARY)
        self._file.flush()
        self.write_metadata()

    # -- topics and messages -------------------------------------------------------------
    @property
    def topics(self):
        """Return ``{topic: type}`` of the topics added so far."""
        return {t.name: t.type for t in self._topics.values()}

    @property
    def message_count(self):
        """Return the number of messages written (or buffered) so far."""
        return self._count

    def topic_counts(self):
        """Return ``{topic: messages written}``."""
        return {t.name: t.count for t in self._topics.values()}

    def has_topic(self, name):
        """Return True if ``name`` was added."""
        return name in self._topics

    def add_topic(self, name, type_name, qos_profiles, type_hash='', schema_text=None):
        """Register a topic: a schema for its type (once per type) and a channel.

        Parameters
        ----------
        name : str
            Fully qualified topic name (``/joint_states``).
        type_name : str
            ``'pkg/msg/Type'``.
        qos_profiles : list of dict
            The publishers' offered QoS, each from :func:`qos_dict`.
        type_hash : str, optional
            ``RIHS01_...`` type description hash (``topic_type_hash`` / ``type_description_hash``).
        schema_text : str, optional
            ``ros2msg`` text; default built from the ament index.

        Raises
        ------
        ValueError
            If the topic was already added (with any type).
        dob_tools.bag.schema.MessageNotFoundError
            If the type's ``.msg`` (or a dependency's) is not installed.

        """
        if name in self._topics:
            raise ValueError(f'topic {name} already added ({self._topics[name].type})')
        self._check_open()
        qos = [dict(q) for q in qos_profiles]
        schema_id = self._schema_ids.get(type_name)
        if schema_id is None:
            if schema_text is None:
                schema_text = message_definition(type_name, self._prefixes)
            schema_id = self._mcap.register_schema(
                name=type_name, encoding='ros2msg', data=schema_text.encode('utf-8'))
            self._schema_ids[type_name] = schema_id
        metadata = {'offered_qos_profiles': _dump(qos).strip() if qos else ''}
        if type_hash:
            metadata['topic_type_hash'] = type_hash
        channel_id = self._mcap.register_channel(
            topic=name, message_encoding='cdr', schema_id=schema_id, metadata=metadata)
        self._topics[name] = _Topic(name, type_name, qos, type_hash, channel_id)

    def write(self, topic, data, log_time_ns, publish_time_ns=None, sequence=0):
        """Append one serialized message.

        Parameters
        ----------
        topic : str
            A topic given to :meth:`add_topic`.
        data : bytes
            The CDR bytes exactly as received.
        log_time_ns : int
            Receive time [ns since the epoch]; orders playback.
        publish_time_ns : int, optional
            Send time [ns]; default ``log_time_ns``.
        sequence : int, optional
            Publisher sequence number, 0 if unknown.

        """
        self._check_open()
        entry = self._topics[topic]
        log_time_ns = int(log_time_ns)
        self._mcap.add_message(
            channel_id=entry.channel_id, log_time=log_time_ns, data=bytes(data),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=int(sequence) & 0xFFFFFFFF)
        entry.count += 1
        self._count += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns,
                                                                        log_time_ns)
        self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)

    def set_custom_data(self, key, value):
        """Set one ``custom_data`` entry of ``metadata.yaml`` (rosbag2: string to string).

        Written with the next :meth:`flush` or :meth:`close` (also into the MCAP ``rosbag2``
        metadata record at close).
        """
        self._custom_data[str(key)] = str(value)

    @property
    def custom_data(self):
        """Return a copy of the ``custom_data`` entries."""
        return dict(self._custom_data)

    def flush(self):
        """End the current chunk, hand everything to the OS and rewrite ``metadata.yaml``.

        After it returns, a killed process (SIGKILL) leaves every message written so far in
        complete chunks of the file (``fsync=True`` also covers power loss).
        """
        self._check_open()
        self._mcap.flush()
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self.write_metadata()

    def close(self):
        """Write the summary (schemas, channels, statistics, indexes), the footer and metadata.

        Safe to call more than once.
        """
        if self._closed:
            return
        self._mcap.flush()
        self._mcap.add_metadata('rosbag2', {
            'ROS_DISTRO': self.ros_distro,
            'serialized_metadata': _dump(self.metadata()['rosbag2_bagfile_information']),
        })
        self._mcap.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self._closed = True
        self.write_metadata()

    def abort(self):
        """Close the file without a summary (after a write error): recoverable, not readable.

        Never raises; what the last :meth:`flush` wrote stays in the file.
        """
        if self._closed:
            return
        self._closed = True
        try:
            self._file.close()
        except OSError:
            pass

    @property
    def closed(self):
        """Return True once :meth:`close` ran."""
        return self._closed

    def __enter__(self):
        """Return self."""
        return self

    def __exit__(self, *exc):
        """Close the bag."""
        self.close()
        return False

    def _check_open(self):
        if self._closed:
            raise ValueError(f'bag {self.bag_dir} is closed')

    # -- metadata.yaml -------------------------------------------------------------------
    def metadata(self):
        """Return the ``metadata.yaml`` content (version 9) for what was written so far."""
        start = self._start_ns or 0
        duration = (self._end_ns - self._start_ns) if self._count else 0
        topics = [{
            'topic_metadata': {
                'name': t.name,
                'type': t.type,
                'serialization_format': 'cdr',
                'offered_qos_profiles': [dict(q) for q in t.qos],
                'type_description_hash': t.type_hash,
            },
            'message_count': t.count,
        } for t in self._topics.values()]
        return {'rosbag2_bagfile_information': {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self._count,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.file_name],
            'files': [{
                'path': self.file_name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': self._count,
            }],
            'custom_data': dict(self._custom_data) or None,
            'ros_distro': self.ros_distro,
        }}

    def write_metadata(self):
        """Write ``metadata.yaml`` atomically (temporary file, then rename)."""
        tmp = f'{self.metadata_path}.tmp.{os.getpid()}.{time.monotonic_ns()}'
        try:
            with _open_file(tmp, 'w', encoding='utf-8') as f:
                f.write(_dump(self.metadata()))
            os.replace(tmp, self.metadata_path)
        except BaseException:
            if os.path.exists(tmp):
                os.remove(tmp)      # the previous metadata.yaml stays as it was
            raise
