"""
Record heads read by hand, for the one job no MCAP library does: walking damaged bytes.

A scan of a damaged file (recovery.py) must judge a record head before it trusts it: read
a record's opcode and length without reading the body the length claims, and find the next
Chunk record head inside bytes that are no record at all, by testing any 0x06 byte for a
head whose fields agree with each other.  mcap's StreamReader reads the body a length claims
(the rest of the file, for a damaged length) and stops at the first record it cannot read,
so these few fields are read here; everything else of a record is read by mcap.

A Chunk record is ``opcode 0x06, length, message_start_time, message_end_time,
uncompressed_size, uncompressed_crc, compression (string), records (bytes)``.
"""

import struct
from typing import Any, NamedTuple, Optional, Tuple

from mcap.opcode import Opcode

RECORD_HEAD = struct.Struct('<BQ')                  # opcode, length of the body
_CHUNK_FIXED = struct.Struct('<QQQII')    # start, end, uncompressed size, crc, len(compression)
_U64 = struct.Struct('<Q')
COMPRESSIONS = ('', 'zstd', 'lz4')
HEAD_BYTES = 64                   # enough for any chunk head (53 bytes with 'zstd')


def record_head(buf: Any, offset: int = 0) -> Tuple[int, int]:
    """Return the (opcode, length) of the record head at ``offset`` (9 bytes needed)."""
    return RECORD_HEAD.unpack_from(buf, offset)


class ChunkHead(NamedTuple):
    """The fields of a Chunk record before its records; positions are in the buffer read."""

    offset: int               # of the opcode byte
    length: int               # of the whole record, its 9-byte head included
    log_start: int            # message_start_time (log_time, ns)
    log_end: int
    complete: bool            # the whole record lies in the bytes available


def parse_chunk_head(buf: Any, offset: int = 0, available: Optional[int] = None,
                     any_opcode: bool = False) -> Optional[ChunkHead]:
    """
    Return the head of the Chunk record at ``offset`` of ``buf``, None unless it is one.

    The record's length must equal the sum of its fields' and its compression be one MCAP
    names.  ``available``: bytes of the file from ``offset`` on (default: the rest of
    ``buf``), for ``complete``; ``any_opcode``: accept another opcode byte (a chunk whose
    opcode was damaged).
    """
    size = len(buf)
    if offset + 9 + _CHUNK_FIXED.size > size:
        return None
    opcode, length = RECORD_HEAD.unpack_from(buf, offset)
    if opcode != Opcode.CHUNK and not any_opcode:
        return None
    start, end, _, _, name_length = _CHUNK_FIXED.unpack_from(buf, offset + 9)
    name_start = offset + 9 + _CHUNK_FIXED.size
    if name_length > 4 or name_start + name_length + 8 > size:
        return None
    name = bytes(buf[name_start:name_start + name_length])
    if name.decode('latin-1') not in COMPRESSIONS:
        return None
    data_length, = _U64.unpack_from(buf, name_start + name_length)
    if _CHUNK_FIXED.size + name_length + 8 + data_length != length:
        return None
    available = size - offset if available is None else available
    return ChunkHead(offset, 9 + length, start, end, 9 + length <= available)


def chunk_times(buf: Any) -> Optional[Tuple[int, int]]:
    """Return the (message_start_time, message_end_time) of a damaged chunk head, if ordered."""
    if len(buf) < 9 + 16:
        return None
    start, end = _U64.unpack_from(buf, 9)[0], _U64.unpack_from(buf, 17)[0]
    return (start, end) if start <= end else None


__all__ = ['ChunkHead', 'chunk_times', 'COMPRESSIONS', 'HEAD_BYTES', 'parse_chunk_head',
           'RECORD_HEAD', 'record_head']
