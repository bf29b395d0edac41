# dob_tools/bag/columns.py - decode one topic's CDR messages into numpy columns (rosbags, ROS-free)
"""Fields of many serialised messages of one type as numpy columns, decoded by ``rosbags``.

:func:`decode_columns` is what :meth:`dob_tools.bag.reader.Bag.columns` runs. Messages are
decoded with ``rosbags`` (the types from the bag's own schema). Decoding 50 000 controller
states one by one takes ~2 s, so messages that share a layout are read at once:

- the first message of a layout is decoded, and ``rosbags`` serialises it back (it must give
  the same bytes). Each number in it is then changed in its lowest bit and serialised again:
  the one byte that changes is where that number lies (:func:`_layout`);
- every other message of the same length whose bytes equal the first one's everywhere except
  at those numbers (string lengths and text, sequence counts, padding) has the same layout, so
  each wanted number is one numpy gather over all of them;
- a message that matches no layout starts a new one (a profile swap changes a string); after
  :data:`MAX_LAYOUTS` of them, or when a layout cannot be located, the rest is decoded one by
  one. Either way the values are those of ``rosbags``' own decoder.

Field paths are dotted names; a path through a sequence of messages gives one value per
element (``joints.position``: ``(n, joints)``), a ``builtin_interfaces`` ``Time`` or
``Duration`` gives int64 nanoseconds, a string a column of ``str`` objects.
"""

import numpy as np

__all__ = ['FieldError', 'MAX_LAYOUTS', 'by_name', 'decode_columns', 'typestore']

MAX_LAYOUTS = 32            # layouts located per call; messages beyond them: one by one
MAX_PROBES = 4096           # numbers located per layout; a larger message: one by one
_STAMPS = ('builtin_interfaces/msg/Time', 'builtin_interfaces/msg/Duration')
_BYTES = {'byte': 'u1', 'char': 'u1', 'octet': 'u1'}


class FieldError(ValueError):
    """A wanted field that the type does not have (or that is a message, not a value)."""


def typestore(msgtype, encoding, text):
    """Return a ``rosbags`` typestore with the types of a bag's ``ros2msg``/``ros2idl`` schema."""
    from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores
    if not text.strip():
        return get_typestore(Stores.ROS2_JAZZY)         # no schema in the bag: Jazzy's types
    store = get_typestore(Stores.EMPTY)
    if encoding == 'ros2idl':
        sep = '=' * 80 + '\n'
        for part in text.split(sep)[1:] if text.startswith(sep + 'IDL: ') else [text]:
            store.register(get_types_from_idl(part.split('\n', 1)[1] if part.startswith(
                'IDL: ') else part))
    else:
        store.register(get_types_from_msg(text, msgtype))
    return store


def _dtype(typ):
    return np.dtype(_BYTES.get(typ, typ)).newbyteorder('<')


def _evaluate(store, obj, typename, parts, key, leaf):
    """Return field ``parts`` of ``obj``: numbers through ``leaf(key, value, typ)``, nested."""
    from rosbags.interfaces import Nodetype
    if not parts:
        if typename in _STAMPS:
            return (leaf(key + ('sec',), obj.sec, 'int32').astype(np.int64) * 10**9
                    + leaf(key + ('nanosec',), obj.nanosec, 'uint32'))
        raise FieldError(f'is a {typename} message, not a value')
    fields = dict(store.get_msgdef(typename).fields)
    name, rest = parts[0], parts[1:]
    if name not in fields:
        raise FieldError(f'{typename} has no field {name!r}')
    kind, detail = fields[name]
    value = getattr(obj, name)
    key = key + (name,)
    if kind == Nodetype.NAME:
        return _evaluate(store, value, detail, rest, key, leaf)
    if kind == Nodetype.BASE:
        sub = (kind, detail)
    else:
        sub = detail[0]
        if sub[0] == Nodetype.NAME:
            return [_evaluate(store, v, sub[1], rest, key + (k,), leaf)
                    for k, v in enumerate(value)]
    if rest:
        raise FieldError(f'{name!r} of {typename} has no fields')
    typ = sub[1][0]
    if kind == Nodetype.BASE:
        return value if typ == 'string' else leaf(key, value, typ)
    return list(value) if typ == 'string' else [leaf(key + (k,), v, typ)
                                                for k, v in enumerate(value)]


def _numbers(store, obj, typename, key=()):
    """Yield ``(key, holder, attribute or index, typ)`` of every number in ``obj``."""
    from rosbags.interfaces import Nodetype
    for name, (kind, detail) in store.get_msgdef(typename).fields:
        value = getattr(obj, name)
        if kind == Nodetype.NAME:
            yield from _numbers(store, value, detail, key + (name,))
        elif kind == Nodetype.BASE:
            if detail[0] != 'string':
                yield key + (name,), obj, name, detail[0]
        elif detail[0][0] == Nodetype.NAME:
            for k, v in enumerate(value):
                yield from _numbers(store, v, detail[0][1], key + (name, k))
        elif detail[0][1][0] != 'string':
            if isinstance(value, np.ndarray) and not value.flags.writeable:
                value = value.copy()            # a view of the message's bytes: probe a copy
                setattr(obj, name, value)
            for k in range(len(value)):
                yield key + (name, k), value, k, detail[0][1][0]


def _flip(holder, where, typ):
    """Flip the lowest bit of a number in place (one byte of its little-endian form)."""
    get = holder.__getitem__ if isinstance(where, int) else lambda w: getattr(holder, w)
    put = holder.__setitem__ if isinstance(where, int) else lambda w, v: setattr(holder, w, v)
    value = get(where)
    if typ == 'bool':
        put(where, not value)
        return
    dt = _dtype(typ)
    bits = np.array([value], dtype=dt).view(f'<u{dt.itemsize}') ^ 1
    put(where, type(value)(bits.view(dt)[0]))


def _written(store, msgtype, msg):
    """Return which bytes of ``msg``'s CDR the serialiser writes (not alignment padding)."""
    msgdef = store.get_msgdef(msgtype)
    size = 4 + msgdef.getsize_cdr(0, msg, store)
    out = []
    for fill in (0x00, 0xFF):
        buf = bytearray([fill]) * size
        msgdef.serialize_cdr_le(memoryview(buf)[4:], 0, msg, store)
        out.append(np.frombuffer(bytes(buf), dtype=np.uint8))
    written = out[0] == out[1]
    written[:2], written[2:4] = True, False     # encapsulation kind; its options are not read
    return written


def _layout(store, msgtype, raw):
    """Return ``(message, {key: (offset, dtype)}, structure mask)`` of ``raw``, or None.

    The mask holds what the serialiser writes except the numbers: string lengths and text,
    sequence counts. None when ``rosbags`` serialises the message back to other bytes (padding
    aside), or a number cannot be located by one changed byte.
    """
    msg = store.deserialize_cdr(raw, msgtype)
    ref = np.frombuffer(bytes(store.serialize_cdr(msg, msgtype)), dtype=np.uint8)
    mask = np.zeros(len(raw), dtype=bool)       # up to 3 bytes of trailing padding: not read
    mask[:ref.size] = _written(store, msgtype, msg)
    if ref.size > len(raw) or np.any(np.frombuffer(raw, np.uint8)[mask] != ref[mask[:ref.size]]):
        return None
    where = {}
    for n, (key, holder, at, typ) in enumerate(_numbers(store, msg, msgtype)):
        if n >= MAX_PROBES:
            return None
        _flip(holder, at, typ)
        probe = np.frombuffer(bytes(store.serialize_cdr(msg, msgtype)), dtype=np.uint8)
        _flip(holder, at, typ)
        changed = np.flatnonzero(probe != ref) if probe.size == ref.size else ()
        dt = _dtype(typ)
        if len(changed) != 1 or not mask[changed[0]:changed[0] + dt.itemsize].all():
            return None
        where[key] = (int(changed[0]), dt)
        mask[changed[0]:changed[0] + dt.itemsize] = False
    return msg, where, mask


def _stack(value, m):
    """Return a nested value of ``m`` messages as an array ``(m, ...)``."""
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, list):
        if not value:
            return np.empty((m, 0))
        return np.stack([_stack(v, m) for v in value], axis=1)
    return np.full(m, value, dtype=object)          # a string: the same in all m


def _gathered(buf, where):
    def leaf(key, value, typ):
        off, dt = where[key]
        col = np.ascontiguousarray(buf[:, off:off + dt.itemsize]).view(dt).ravel()
        return col.astype(bool) if typ == 'bool' else col.astype(dt.newbyteorder('='))
    return leaf


def _one(key, value, typ):
    return np.asarray([value], dtype=bool if typ == 'bool' else _dtype(typ).newbyteorder('='))


def _groups(store, msgtype, raws, fields):
    """Yield ``(indices, {field: (m, ...) array})`` covering every message once."""
    lengths = np.fromiter(map(len, raws), dtype=np.int64, count=len(raws))
    layouts = 0
    for length in dict.fromkeys(lengths.tolist()):
        rest = np.flatnonzero(lengths == length)
        buf = np.frombuffer(b''.join(raws[i] for i in rest), dtype=np.uint8).reshape(
            rest.size, length)
        while rest.size:
            got = _layout(store, msgtype, raws[rest[0]]) if layouts < MAX_LAYOUTS else None
            if got is None:
                break
            layouts += 1
            msg, where, mask = got
            same = np.all(buf[:, mask] == buf[0, mask], axis=1)
            leaf = _gathered(buf[same], where)
            yield rest[same], {f: _stack(_evaluate(store, msg, msgtype, f.split('.'), (), leaf),
                                         int(same.sum())) for f in fields}
            rest, buf = rest[~same], buf[~same]
        for i in rest:
            msg = store.deserialize_cdr(raws[i], msgtype)
            yield np.array([i]), {f: _stack(_evaluate(store, msg, msgtype, f.split('.'), (),
                                                      _one), 1) for f in fields}


def _pad(parts, field):
    """Concatenate ``(m, k)`` parts whose ``k`` differs: floats padded with NaN, str with ''."""
    shapes = {p.shape[1:] for p in parts}
    if len(shapes) == 1:
        return np.concatenate(parts)
    kinds = {p.dtype.kind for p in parts if p.size}
    if any(len(s) != 1 for s in shapes) or not (kinds <= {'f'} or kinds == {'O'}):
        raise FieldError(f'{field}: its length differs between messages, and only floats '
                         '(with NaN) and strings (with "") can be padded')
    out = np.full((sum(len(p) for p in parts), max(s[0] for s in shapes)),
                  '' if kinds == {'O'} else np.nan, dtype=object if kinds == {'O'} else float)
    row = 0
    for p in parts:
        out[row:row + len(p), :p.shape[1]] = p
        row += len(p)
    return out


def decode_columns(store, msgtype, raws, fields):
    """Return ``{field: array}``, one row per message of ``raws`` in their order.

    Parameters
    ----------
    store : rosbags.typesys.store.Typestore
        Knows ``msgtype`` and its dependencies (:func:`typestore`).
    msgtype : str
        ``pkg/msg/Type``.
    raws : list of bytes
        Serialised messages (CDR with its 4-byte header).
    fields : iterable of str
        Dotted paths, e.g. ``header.stamp``, ``joints.name``, ``joints.position``.

    Returns
    -------
    dict
        ``(n,)`` for a value, ``(n, k)`` through a sequence (a length that differs between
        messages: floats padded with NaN, strings with ``''``).

    Raises
    ------
    FieldError
        A field the type does not have; rosbags' errors for bytes that do not decode.

    """
    fields = list(fields)
    index, parts = [], {f: [] for f in fields}
    for idx, cols in _groups(store, msgtype, list(raws), fields):
        index.append(idx)
        for f in fields:
            parts[f].append(cols[f])
    if not index:
        return {f: np.empty(0) for f in fields}
    order = np.argsort(np.concatenate(index), kind='stable')
    return {f: _pad(parts[f], f)[order] for f in fields}


def by_name(names, values, wanted):
    """Return ``values`` ``(n, k)`` rearranged to the names ``wanted``: ``(n, len(wanted))``.

    ``names`` is the ``(n, k)`` name column of the same sequence (e.g. ``joints.name`` for
    ``joints.position``). Returns ``(array, present)``; where a message lacks a name the value
    is NaN and ``present`` False.
    """
    rows = np.arange(names.shape[0])
    out = np.full((names.shape[0], len(wanted)), np.nan)
    present = np.zeros(out.shape, dtype=bool)
    for j, name in enumerate(wanted):
        match = names == name
        present[:, j] = match.any(axis=1)
        if match.shape[1]:
            out[:, j] = np.where(present[:, j], values[rows, match.argmax(axis=1)], np.nan)
    return out, present
