# dob_tools/identify/bags.py - identification runs to and from MCAP bags (~/controller_state)
"""Read an identification run from a bag, write a simulated run as one (no rclpy for reading).

The controller's ``~/controller_state`` (``dob_msgs/ControllerState``) carries per joint the
measured link angle, motor angle and rates, the total torque and the identification
excitation (``JointControlState.excitation``), i.e. all the estimator needs.
"""

import struct

import numpy as np

from dob_tools.analysis import CONTROLLER_STATE_TOPIC, find_mcap
from dob_tools.identify.columns import decode_columns, Irregular
from dob_tools.identify.harness import Recording

__all__ = ['read_recording', 'write_recording', 'excited_joint']

_FIELDS = ('position', 'velocity', 'motor_position', 'motor_velocity', 'total_torque',
           'excitation')


def _types_of(msgdef, msgtype):
    """Return rosbags type definitions of a ``ros2msg`` schema with its dependencies.

    The schema is the main definition followed by ``====...`` / ``MSG: pkg/Type`` sections
    (the MCAP ``ros2msg`` encoding), each parsed by :func:`rosbags.typesys.get_types_from_msg`.
    """
    from rosbags.typesys import get_types_from_msg
    types, name, lines = {}, msgtype, []
    for line in msgdef.splitlines() + ['=' * 80]:
        if line.startswith('=' * 10):
            if lines:
                types.update(get_types_from_msg('\n'.join(lines), name))
            lines, name = [], None
        elif name is None and line.startswith('MSG: '):
            name = line[5:].strip()
            if '/msg/' not in name:
                name = name.replace('/', '/msg/', 1)
        else:
            lines.append(line)
    return types


def _chunk_messages(data, channel_id):
    """Return the payloads of ``channel_id``'s Message records in one decompressed chunk.

    MCAP record: opcode (1 byte), length (uint64), body; a Message body is channel id
    (uint16), sequence (uint32), log and publish time (uint64 each), data. When every record
    of the chunk is a Message of one length (a recording of one topic), all are cut out at
    once as rows of a byte array; otherwise the records are walked one by one.
    """
    a = np.frombuffer(data, dtype=np.uint8)
    if a.size >= 9:
        rec_len = 9 + int(a[1:9].view('<u8')[0])
        if a[0] == 0x05 and rec_len > 31 and a.size % rec_len == 0:
            rows = a.reshape(-1, rec_len)
            if np.all(rows[:, 0] == 0x05) and np.all(rows[:, 1:9] == rows[0, 1:9]):
                cid = np.ascontiguousarray(rows[:, 9:11]).view('<u2').ravel()
                return [r.tobytes() for r in rows[cid == channel_id, 31:]]
    out, pos, n = [], 0, len(data)
    while pos + 9 <= n:
        op = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        if op == 0x05 and struct.unpack_from('<H', data, pos + 9)[0] == channel_id:
            out.append(bytes(data[pos + 31:pos + 9 + length]))
        pos += 9 + length
    return out


def _raw_messages_mcap(path, topic):
    """Return ``(schema name, schema text, [raw CDR])`` of ``topic`` with the mcap library.

    The summary (channels, schemas, chunk indexes) from :func:`mcap.reader.make_reader`, then
    each chunk that holds the topic's channel read alone (:class:`mcap.stream_reader.
    StreamReader` at its offset; the per-message indexes are not parsed) and decompressed by
    :func:`mcap.stream_reader.get_chunk_data_stream`; the Message records of the topic are
    cut out of the chunk by :func:`_chunk_messages`. ``None`` without a summary naming the
    topic's channel and schema, or with messages outside chunks.
    """
    from mcap.reader import make_reader
    from mcap.records import Chunk
    from mcap.stream_reader import get_chunk_data_stream, StreamReader
    with open(path, 'rb') as fh:
        summary = make_reader(fh).get_summary()
        if summary is None or not summary.chunk_indexes:
            return None
        chan = [c for c in summary.channels.values() if c.topic == topic]
        if not chan or chan[0].schema_id not in summary.schemas:
            return None
        cid, schema = chan[0].id, summary.schemas[chan[0].schema_id]
        stats = summary.statistics
        raws = []
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if cid not in ci.message_index_offsets:
                continue
            fh.seek(ci.chunk_start_offset)
            rec = next(iter(StreamReader(fh, skip_magic=True, emit_chunks=True).records))
            if not isinstance(rec, Chunk):
                return None
            stream, size = get_chunk_data_stream(rec)
            raws += _chunk_messages(stream.read(size), cid)
    if stats is None or len(raws) != stats.channel_message_counts.get(cid, -1):
        return None          # no statistics, or messages outside chunks: rosbags reads them
    return schema.name, schema.data.decode('utf-8'), raws


def _raw_messages(bag_dir, topic):
    """Return ``(store, msgtype, [raw CDR bytes])`` of ``topic``.

    ``store`` is a rosbags typestore with the bag's own schema registered; ``None`` (and no
    messages) when the bag has no such topic. Read with the mcap library
    (:func:`_raw_messages_mcap`, ~3x faster than rosbags' reader for one topic); rosbags'
    reader when the file's summary does not name the topic.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import get_typestore, Stores
    got = _raw_messages_mcap(find_mcap(bag_dir), topic)
    store = get_typestore(Stores.ROS2_JAZZY)
    if got is not None:
        msgtype, text, raws = got
        store.register(_types_of(text, msgtype))
        return store, msgtype, raws
    with Reader(bag_dir) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            return None, None, []
        store.register(_types_of(conns[0].msgdef.data, conns[0].msgtype))
        return store, conns[0].msgtype, [raw for _, _, raw in
                                         reader.messages(connections=conns)]


def _rows_one_by_one(bag_dir, topic, store, msgtype, raws):
    """Decode message by message (any layout): ``(names, stamps, rows)``."""
    stamps, rows, names = [], [], None
    for raw in raws:
        msg = store.deserialize_cdr(raw, msgtype)
        if names is None:
            names = [j.name for j in msg.joints]
            if msg.joints and not hasattr(msg.joints[0], 'excitation'):
                raise ValueError(f'{bag_dir}: {topic} has no excitation field (recorded by a '
                                 'controller without identification support)')
        by_name = {j.name: j for j in msg.joints}
        if any(n not in by_name for n in names):
            raise ValueError(f'{bag_dir}: a {topic} message lacks joints of {names}')
        stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        rows.append([[float(getattr(by_name[n], f)) for f in _FIELDS] for n in names])
    return names, np.asarray(stamps), np.asarray(rows, dtype=float).reshape(
        len(rows), len(names or []), len(_FIELDS))


def _rows_as_columns(bag_dir, topic, store, msgtype, raws):
    """Decode all messages at once (:mod:`.columns`); :class:`Irregular` when it cannot."""
    first = store.deserialize_cdr(raws[0], msgtype)
    n = len(first.joints)
    if n and not hasattr(first.joints[0], 'excitation'):
        raise ValueError(f'{bag_dir}: {topic} has no excitation field (recorded by a '
                         'controller without identification support)')
    wanted = ['header.stamp.sec', 'header.stamp.nanosec', 'joints'] + \
        [f'joints.{i}.{f}' for i in range(n) for f in ('name',) + _FIELDS]
    cols = decode_columns(raws, store, msgtype, wanted)
    names = [cols[f'joints.{i}.name'] for i in range(n)]
    stamps = cols['header.stamp.sec'].astype(float) + 1e-9 * cols['header.stamp.nanosec']
    rows = np.stack([np.stack([cols[f'joints.{i}.{f}'] for f in _FIELDS], axis=-1)
                     for i in range(n)], axis=1) if n else np.zeros((len(raws), 0, 6))
    return names, stamps, rows


def read_recording(bag_dir, topic=CONTROLLER_STATE_TOPIC):
    """Return the :class:`Recording` of one bag (stamps from the message headers).

    The raw messages are read with :mod:`rosbags` and decoded all at once as columns
    (:mod:`.columns`, the types from the bag's own schema); a topic whose layout varies
    between messages (e.g. the joint list changes) is decoded message by message with the
    rosbags CDR decoder instead - same result, about 30x slower.

    Raises
    ------
    ValueError
        No message on ``topic``, messages without the ``excitation`` field (a controller
        older than the identification support), or joints missing from a message.
    """
    _check_bag(bag_dir)
    try:
        store, msgtype, raws = _raw_messages(bag_dir, topic)
        if not raws:
            raise ValueError(f'{bag_dir}: no message on {topic}')
        try:
            names, stamps, data = _rows_as_columns(bag_dir, topic, store, msgtype, raws)
        except Irregular:
            names, stamps, data = _rows_one_by_one(bag_dir, topic, store, msgtype, raws)
    except _decode_errors() as err:
        text = str(err).splitlines()[0] if str(err) else ''
        raise ValueError(f'{bag_dir}: cannot decode {topic} ({type(err).__name__}'
                         + (f': {text}' if text else '') + ')') from None
    order = np.argsort(stamps, kind='stable')
    data = data[order]
    t = stamps[order]
    return Recording(tuple(names), t - t[0], *(data[:, :, k].copy() for k in range(6)),
                     meta={'bag': str(bag_dir)})


def _check_bag(bag_dir):
    """Refuse, in one line, a bag that is missing, not a bag, confined badly or damaged."""
    from dob_tools.bag.reader import BagError, check_integrity, open_bag
    try:
        find_mcap(bag_dir)       # FileNotFoundError (one line) for a folder without a bag
        damage = check_integrity(open_bag(bag_dir))
    except BagError as err:
        raise ValueError(str(err)) from None
    if damage:
        raise ValueError(f'{bag_dir}: damaged bag: {damage} (dob_bag recover salvages it)')


def _decode_errors():
    """Return what decoding a bag's messages raises on bytes that are not what they claim."""
    from mcap.exceptions import McapError
    from rosbags.rosbag2 import ReaderError
    from rosbags.typesys import TypesysError
    return (McapError, ReaderError, TypesysError, struct.error, EOFError, IndexError,
            KeyError, UnicodeDecodeError, AttributeError, TypeError)


def excited_joint(rec):
    """Return the index of the one joint whose excitation is not zero (ValueError otherwise)."""
    active = [i for i in range(len(rec.names)) if np.any(rec.excitation[:, i] != 0.0)]
    if len(active) != 1:
        raise ValueError(f"{rec.meta.get('bag', 'run')}: exactly one joint must be excited, "
                         f'found {[rec.names[i] for i in active] or "none"}')
    return active[0]


def write_recording(rec, bag_dir, topic=CONTROLLER_STATE_TOPIC, t0_ns=10**9):
    """Write ``rec`` as a rosbag2 MCAP bag of ``ControllerState`` (needs the built dob_msgs)."""
    from dob_msgs.msg import ControllerState, JointControlState
    from rclpy.serialization import serialize_message

    from dob_tools.bag.writer import BagWriter, qos_dict
    writer = BagWriter(bag_dir)
    writer.add_topic(topic, 'dob_msgs/msg/ControllerState', [qos_dict(depth=10)])
    msg = ControllerState()
    msg.joints = [JointControlState(name=n) for n in rec.names]
    for k in range(rec.t.size):
        ns = t0_ns + int(round(rec.t[k] * 1e9))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        msg.state_stamp = msg.header.stamp
        for i, e in enumerate(msg.joints):
            e.position = float(rec.position[k, i])
            e.velocity = float(rec.velocity[k, i])
            e.motor_position = float(rec.motor_position[k, i])
            e.motor_velocity = float(rec.motor_velocity[k, i])
            e.total_torque = float(rec.total_torque[k, i])
            e.excitation = float(rec.excitation[k, i])
        writer.write(topic, serialize_message(msg), ns)
    writer.close()
    return str(bag_dir)
