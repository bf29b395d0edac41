# dob_tools/bag/scan.py - walk an MCAP file record by record, every chunk CRC-checked (ROS-free).
"""Read every intact record of an MCAP file, however it was cut off or damaged.

:func:`scan_mcap` walks the file's records in order (``mcap``'s record classes and
``breakup_chunk`` parse them; the chunk CRC is checked). Unlike ``mcap``'s ``StreamReader`` it
does not stop at the first problem:

- a chunk whose CRC or compressed data is wrong is skipped by its length and listed in
  :attr:`ScanResult.bad` with the messages its message indexes say it held;
- a record header that makes no sense (unknown opcode, length past the end of the file, a body
  that does not parse) starts a search for the next chunk that parses and passes its CRC; the
  bytes in between are listed as bad;
- bytes after the last complete record that hold no further valid chunk are a torn tail
  (:attr:`ScanResult.torn_at`), what a killed writer leaves.

:attr:`ScanResult.intact` says whether the file holds nothing that was not read: no bad region,
no torn tail, and a message count equal to the file's own statistics where it has them. ``dob_bag
info`` reports a file that is not intact; ``dob_bag recover`` replaces a file only when its
result is proven to hold every message of the original.
"""

from io import BytesIO
import mmap
import os

from dob_common.files import check_regular, InputFileError
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd,
                          Footer, Header, Message, MessageIndex, Metadata, MetadataIndex,
                          Schema, Statistics, SummaryOffset)
from mcap.stream_reader import breakup_chunk

from dob_tools.bag.errors import BagError, MAX_MCAP_BYTES

__all__ = ['MAGIC', 'BadRegion', 'ScanResult', 'check_integrity', 'file_damage', 'scan_mcap']

MAGIC = b'\x89MCAP0\r\n'
_CLASSES = {Opcode.ATTACHMENT: Attachment, Opcode.ATTACHMENT_INDEX: AttachmentIndex,
            Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk, Opcode.CHUNK_INDEX: ChunkIndex,
            Opcode.DATA_END: DataEnd, Opcode.FOOTER: Footer, Opcode.HEADER: Header,
            Opcode.MESSAGE_INDEX: MessageIndex, Opcode.METADATA: Metadata,
            Opcode.METADATA_INDEX: MetadataIndex, Opcode.SCHEMA: Schema,
            Opcode.STATISTICS: Statistics, Opcode.SUMMARY_OFFSET: SummaryOffset}


class BadRegion:
    """Bytes of the file that could not be read: offset, length, reason, messages lost."""

    __slots__ = ('offset', 'length', 'reason', 'messages', 'in_data')

    def __init__(self, offset, length, reason, messages=None, in_data=True):
        self.offset = offset
        self.length = length
        self.reason = reason
        self.messages = messages      # messages the chunk held (its message indexes), or None
        self.in_data = in_data        # False: after the data section's end (summary, index)

    def describe(self):
        """Return ``'bytes A..B (reason, N messages)'``."""
        held = '' if self.messages is None else f', {self.messages} messages'
        return f'bytes {self.offset}..{self.offset + self.length} ({self.reason}{held})'


class ScanResult:
    """What :func:`scan_mcap` read.

    Attributes
    ----------
    schemas, channels : dict
        ``{id: record}`` (first of each id, file order).
    message_count : int
        Messages read from intact chunks (or outside chunks).
    bad : list of BadRegion
        Unreadable regions, in file order.
    torn_at : int or None
        Offset of a torn tail (writer killed), None if the file ends with a complete record.
    complete : bool
        True if the footer and the closing magic were read.
    statistics : mcap.records.Statistics or None
        The file's own statistics record, if it has a readable one.
    data_end : bool
        True if the data section's end record was reached.

    """

    def __init__(self):
        self.schemas, self.channels = {}, {}
        self.message_count = 0
        self.bad = []
        self.torn_at = None
        self.complete = False
        self.statistics = None
        self.data_end = False

    @property
    def intact(self):
        """Return True if nothing of the file went unread and its statistics agree."""
        if self.bad or self.torn_at is not None:
            return False
        return self.statistics is None or self.statistics.message_count == self.message_count

    def problems(self, limit=3):
        """Return one phrase listing what was not read (``''`` if intact)."""
        parts = [b.describe() for b in self.bad[:limit]]
        if len(self.bad) > limit:
            parts.append(f'{len(self.bad) - limit} more bad region(s)')
        if self.torn_at is not None:
            parts.append(f'torn record at byte {self.torn_at} (writer killed?)')
        stats = self.statistics
        if stats is not None and stats.message_count != self.message_count:
            parts.append(f'its statistics count {stats.message_count} messages, '
                         f'{self.message_count} readable')
        return '; '.join(parts)


def _parse(opcode, body):
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    return _CLASSES[opcode].read(stream)


def _chunk_at(mm, pos, size):
    """Return (records, end) of a chunk record at ``pos`` that parses and passes its CRC."""
    length = int.from_bytes(mm[pos + 1:pos + 9], 'little')
    end = pos + 9 + length
    if end > size or length < 40:
        return None
    comp_len = int.from_bytes(mm[pos + 37:pos + 41], 'little')
    if comp_len > 8 or bytes(mm[pos + 41:pos + 41 + comp_len]) not in (b'', b'zstd', b'lz4'):
        return None
    data_len = int.from_bytes(mm[pos + 41 + comp_len:pos + 49 + comp_len], 'little')
    if 40 + comp_len + data_len != length:
        return None
    try:
        return breakup_chunk(_parse(Opcode.CHUNK, mm[pos + 9:end]), validate_crc=True), end
    except Exception:       # noqa: B902 - anything mcap raises: not a chunk here
        return None


def _resync(mm, start, size):
    """Return (offset, records, end) of the next valid chunk from ``start``, or None."""
    pos = mm.find(b'\x06', start)
    while pos != -1 and pos + 9 <= size:
        found = _chunk_at(mm, pos, size)
        if found is not None:
            return (pos,) + found
        pos = mm.find(b'\x06', pos + 1)
    return None


def _reason(err):
    text = str(err).splitlines()[0] if str(err) else ''
    return f'{type(err).__name__}: {text}' if text else type(err).__name__


def scan_mcap(path, on_message=None):
    """Read every intact record of an MCAP file; hand each message to ``on_message``.

    Parameters
    ----------
    path : str
        An MCAP file (complete, cut off or damaged).
    on_message : callable, optional
        Called as ``on_message(message, result)`` with each ``mcap.records.Message`` in file
        order (``result.channels`` and ``result.schemas`` hold what was read so far).

    Returns
    -------
    ScanResult

    Raises
    ------
    BagError
        The file cannot be opened or does not start with the MCAP magic.

    """
    result = ScanResult()
    try:
        with open(path, 'rb') as f:
            size = os.fstat(f.fileno()).st_size
            if size < len(MAGIC) or f.read(len(MAGIC)) != MAGIC:
                raise BagError(f'{path}: not an MCAP file (bad magic)')
            mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as err:
        raise BagError(f'{path}: cannot read ({err.strerror or err})') from None
    try:
        _walk(mm, size, result, on_message)
    finally:
        mm.close()
    return result


def _walk(mm, size, result, on_message):
    pos, last_bad = len(MAGIC), None
    while pos < size:
        opcode = mm[pos]
        length = int.from_bytes(mm[pos + 1:pos + 9], 'little') if pos + 9 <= size else None
        end = None if length is None else pos + 9 + length
        record, records, why = None, None, None
        if length is None or end > size:
            why = 'record runs past the end of the file'
        elif opcode not in _CLASSES and opcode != Opcode.MESSAGE:
            why = f'unknown record opcode {opcode:#04x}'
        else:
            try:
                record = _parse(opcode, mm[pos + 9:end])
            except Exception as err:     # noqa: B902 - anything mcap raises: unreadable
                why = _reason(err)
        if why is None and opcode == Opcode.CHUNK:
            try:
                records = breakup_chunk(record, validate_crc=True)
            except Exception as err:     # noqa: B902 - CRC, decompression, torn inner record
                result.bad.append(BadRegion(pos, end - pos, f'chunk {_reason(err)}', 0,
                                            not result.data_end))
                last_bad, pos = result.bad[-1], end
                continue
        if why is not None:
            found = _resync(mm, pos + 1, size)
            if found is None:
                if length is None or end > size:
                    result.torn_at = pos
                else:
                    result.bad.append(BadRegion(pos, size - pos, why, None, not result.data_end))
                return
            nxt, records, end = found
            result.bad.append(BadRegion(pos, nxt - pos, why, None, not result.data_end))
            last_bad, record = None, None
        if isinstance(record, MessageIndex):
            if last_bad is not None and last_bad.messages is not None:
                last_bad.messages += len(record.records)
        else:
            last_bad = None
        for rec in (records if records is not None else [record]):
            _take(rec, result, on_message)
        pos = end
        if isinstance(record, Footer):
            result.complete = bytes(mm[pos:pos + len(MAGIC)]) == MAGIC
            if not result.complete:
                result.torn_at = pos
            return


def _take(rec, result, on_message):
    if isinstance(rec, Schema):
        result.schemas.setdefault(rec.id, rec)
    elif isinstance(rec, Channel):
        result.channels.setdefault(rec.id, rec)
    elif isinstance(rec, Message):
        result.message_count += 1
        if on_message is not None:
            on_message(rec, result)
    elif isinstance(rec, Statistics):
        result.statistics = rec
    elif isinstance(rec, DataEnd):
        result.data_end = True


def check_integrity(bag):
    """Return what the MCAP files of an open bag hold that cannot be read (``''`` if none).

    Every record is read and every chunk's CRC checked (:func:`file_damage`); SQLite 3 storage
    is not checked (``''``).
    """
    if bag.storage != 'mcap':
        return ''
    return '; '.join(filter(None, (file_damage(path) for path in bag.files)))


def file_damage(path):
    """Return what one MCAP file holds that cannot be read (``''`` if nothing).

    Raises
    ------
    BagError
        Not a regular file, too large, unreadable, not MCAP.

    """
    try:
        check_regular(path, MAX_MCAP_BYTES)
    except InputFileError as err:
        raise BagError(str(err)) from None
    scan = scan_mcap(path)
    if scan.intact and scan.complete:
        return ''
    return f'{path}: {scan.problems() or "no footer (writer killed?)"}'
