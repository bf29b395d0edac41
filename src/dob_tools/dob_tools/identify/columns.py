# dob_tools/identify/columns.py - decode many CDR messages of one type at once into columns
r"""Columnar decoding of serialised ROS 2 messages (CDR, little endian), all at once (no rclpy).

A bag of the identification runs holds ~50 000 ``ControllerState`` messages per run; decoding
them one by one (``rosbags`` ``deserialize_cdr``, ~50 us each) took 80 % of the time from bags
to spec. The messages of one topic share their layout except for the lengths of strings and
sequences, so here every field is read for *all* messages in one numpy gather: the raw
messages form one ``(N, L)`` byte array, a walk over the type's field definitions (the
``rosbags`` typestore built from the bag's own schema) keeps one byte offset per message, and a
primitive field becomes one column (``np.take_along_axis`` of its bytes, viewed as its dtype).
CDR rules used: 4-byte encapsulation header (``00 01``: little endian), primitives aligned to
their size relative to the end of that header, strings as ``uint32`` length (with the NUL) and
bytes, sequences as ``uint32`` count and elements.

What cannot be decoded as columns - big-endian data, a sequence of messages whose length
differs between messages before a wanted field, a truncated message - raises
:class:`Irregular`, and the caller decodes message by message instead (same result, slower).
"""

import numpy as np

__all__ = ['Irregular', 'decode_columns']

_SIZES = {'bool': 1, 'byte': 1, 'octet': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2,
          'uint16': 2, 'int32': 4, 'uint32': 4, 'float32': 4, 'int64': 8, 'uint64': 8,
          'float64': 8}
_DTYPES = {'bool': np.uint8, 'byte': np.uint8, 'octet': np.uint8, 'char': np.uint8,
           'int8': np.int8, 'uint8': np.uint8, 'int16': '<i2', 'uint16': '<u2',
           'int32': '<i4', 'uint32': '<u4', 'float32': '<f4', 'int64': '<i8', 'uint64': '<u8',
           'float64': '<f8'}
# rosbags Nodetype values (rosbags.interfaces.Nodetype): BASE, NAME, ARRAY, SEQUENCE
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4


class Irregular(ValueError):
    """The messages cannot be decoded as columns (decode them one by one instead)."""


class _Walk:
    """Per-message offsets over a ``(N, L)`` byte array and the columns collected so far."""

    def __init__(self, buf, lengths, wanted):
        self.buf, self.lengths = buf, lengths
        self.off = np.full(buf.shape[0], 4, dtype=np.int64)
        self.wanted = set(wanted)
        self.out = {}

    def _align(self, size):
        if size > 1:
            self.off = 4 + ((self.off - 4 + size - 1) // size) * size

    def _take(self, size):
        if np.any(self.off + size > self.lengths):
            raise Irregular('a message ends before its fields do (truncated)')
        o = int(self.off[0])
        if np.all(self.off == o):       # the usual case: the same layout in every message
            self.off = self.off + size
            return self.buf[:, o:o + size]
        idx = self.off[:, None] + np.arange(size)
        self.off = self.off + size
        return np.take_along_axis(self.buf, idx, axis=1)

    def primitive(self, path, typ):
        size = _SIZES[typ]
        self._align(size)
        if path in self.wanted:
            col = np.ascontiguousarray(self._take(size)).view(_DTYPES[typ]).ravel()
            self.out[path] = col.astype(bool) if typ == 'bool' else col
        else:
            if np.any(self.off + size > self.lengths):
                raise Irregular('a message ends before its fields do (truncated)')
            self.off = self.off + size

    def string(self, path):
        n = self.uint32()
        if path in self.wanted:
            if np.any(n != n[0]):
                raise Irregular(f'{path}: differs between messages')
            raw = self._take(int(n[0]))
            if np.any(raw != raw[0]):
                raise Irregular(f'{path}: differs between messages')
            self.out[path] = bytes(raw[0]).rstrip(b'\0').decode('utf-8')
        else:
            self.off = self.off + n
            if np.any(self.off > self.lengths):
                raise Irregular('a message ends before its fields do (truncated)')

    def uint32(self):
        self._align(4)
        return np.ascontiguousarray(self._take(4)).view('<u4').ravel().astype(np.int64)

    def done(self):
        return self.wanted <= set(self.out)


def _walk_fields(w, store, msgtype, prefix):
    for name, (kind, detail) in store.fielddefs[msgtype][1]:
        if w.done():
            return
        path = f'{prefix}{name}'
        if kind == _BASE:
            typ = detail[0]
            if typ == 'string':
                w.string(path)
            else:
                w.primitive(path, typ)
        elif kind == _NAME:
            _walk_fields(w, store, detail, path + '.')
        elif kind in (_ARRAY, _SEQUENCE):
            sub, count = detail
            if kind == _SEQUENCE:
                n = w.uint32()
                if np.any(n != n[0]):
                    raise Irregular(f'{path}: sequence length differs between messages')
                count = int(n[0])
                if path in w.wanted:
                    w.out[path] = count
            for k in range(count):
                item = f'{path}.{k}'
                if sub[0] == _NAME:
                    _walk_fields(w, store, sub[1], item + '.')
                elif sub[1][0] == 'string':
                    w.string(item)
                else:
                    w.primitive(item, sub[1][0])
        else:       # pragma: no cover - rosbags has no other node types for message fields
            raise Irregular(f'{path}: unsupported field kind {kind}')


def decode_columns(raws, store, msgtype, wanted):
    """Decode the fields ``wanted`` of every message in ``raws`` at once.

    Parameters
    ----------
    raws : sequence of bytes
        Serialised messages (CDR with its 4-byte header), all of type ``msgtype``.
    store : rosbags.typesys.store.Typestore
        Typestore that knows ``msgtype`` and its dependencies (e.g. from the bag's schema).
    msgtype : str
        ``pkg/msg/Type``.
    wanted : iterable of str
        Dotted field paths; elements of a sequence or array by index, e.g.
        ``'header.stamp.sec'``, ``'joints'`` (the sequence length), ``'joints.0.name'``,
        ``'joints.1.position'``.

    Returns
    -------
    dict
        Path -> column (``ndarray``, one value per message) for primitives, ``str`` for
        strings (equal in every message), ``int`` for a sequence length.

    Raises
    ------
    Irregular
        Big-endian data, a wanted string that differs between messages, a sequence whose
        length differs before all wanted fields are read, a truncated message, a wanted
        path that the type does not have.

    """
    if len(raws) == 0:
        raise Irregular('no messages')
    lengths = np.fromiter((len(r) for r in raws), dtype=np.int64, count=len(raws))
    if np.all(lengths == lengths[0]):
        buf = np.frombuffer(b''.join(raws), dtype=np.uint8).reshape(len(raws), lengths[0])
    else:
        buf = np.zeros((len(raws), int(lengths.max())), dtype=np.uint8)
        for k, r in enumerate(raws):
            buf[k, :len(r)] = np.frombuffer(r, dtype=np.uint8)
    if buf.shape[1] < 4 or np.any(buf[:, 1] != 1) or np.any(buf[:, 0] != 0):
        raise Irregular('not little-endian plain CDR')
    w = _Walk(buf, lengths, wanted)
    _walk_fields(w, store, msgtype, '')
    missing = w.wanted - set(w.out)
    if missing:
        raise Irregular(f'fields not in {msgtype}: {sorted(missing)}')
    return w.out
