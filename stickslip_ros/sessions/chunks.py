"""
MCAP records read by struct, without mcap's object per record: chunks and what they hold.

A Chunk record is ``opcode 0x06, length, message_start_time, message_end_time,
uncompressed_size, uncompressed_crc, compression (string), records (bytes)``; the CRC covers
the uncompressed records.  parse_chunk_head() accepts a head only when its fields agree with
each other (so a scan can tell a chunk from bytes that only start with 0x06);
chunk_records() decompresses and checks the records; contents() counts what they hold.
"""

import io
import struct
from typing import Any, Dict, List, NamedTuple, Optional, Tuple
import zlib

import lz4.frame
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, ChunkIndex, DataEnd, Footer,
                          Header, MessageIndex, Metadata, MetadataIndex, Schema, Statistics,
                          SummaryOffset)
from stickslip_ros.sessions.format import MESSAGE_BODY, one_line, RECORD_HEAD
import zstandard

_CHUNK_FIXED = struct.Struct('<QQQII')    # start, end, uncompressed size, crc, len(compression)
_U64 = struct.Struct('<Q')
_COMPRESSIONS = (b'', b'zstd', b'lz4')
_RECORD_CLASSES = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata}
# Every record but Message and Chunk, whose fields alone say how long its body is.
_SELF_SIZED = {Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
               Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata, Opcode.ATTACHMENT: Attachment,
               Opcode.MESSAGE_INDEX: MessageIndex, Opcode.CHUNK_INDEX: ChunkIndex,
               Opcode.ATTACHMENT_INDEX: AttachmentIndex, Opcode.METADATA_INDEX: MetadataIndex,
               Opcode.STATISTICS: Statistics, Opcode.SUMMARY_OFFSET: SummaryOffset,
               Opcode.DATA_END: DataEnd}


class ChunkError(ValueError):
    """Why a chunk cannot be read, on one line."""


class ChunkHead(NamedTuple):
    """The fields of a Chunk record before its records; positions are in the buffer read."""

    offset: int               # of the opcode byte
    length: int               # of the whole record, its 9-byte head included
    log_start: int            # message_start_time (log_time, ns)
    log_end: int
    uncompressed_size: int
    crc: int
    compression: str
    data_start: int
    data_length: int
    complete: bool            # the whole record lies in the buffer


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
    start, end, usize, crc, name_length = _CHUNK_FIXED.unpack_from(buf, offset + 9)
    name_start = offset + 9 + _CHUNK_FIXED.size
    if name_length > 4 or name_start + name_length + 8 > size:
        return None
    name = bytes(buf[name_start:name_start + name_length])
    if name not in _COMPRESSIONS:
        return None
    data_length, = _U64.unpack_from(buf, name_start + name_length)
    if _CHUNK_FIXED.size + name_length + 8 + data_length != length:
        return None
    available = size - offset if available is None else available
    return ChunkHead(offset, 9 + length, start, end, usize, crc, name.decode(),
                     name_start + name_length + 8, data_length, 9 + length <= available)


def chunk_records(buf: Any, head: ChunkHead) -> bytes:
    """Return a chunk's records, decompressed, after checking size and CRC; else ChunkError."""
    if not head.complete:
        raise ChunkError('cut off: the file ends inside this chunk')
    raw = buf[head.data_start:head.data_start + head.data_length]
    try:
        if head.compression == 'zstd':
            data = zstandard.decompress(raw, max_output_size=head.uncompressed_size)
        elif head.compression == 'lz4':
            data = lz4.frame.decompress(raw)
        else:
            data = bytes(raw)
    except Exception as exc:  # noqa: B902 - zstd.ZstdError, RuntimeError of lz4
        raise ChunkError(f'{head.compression} decompression failed: {one_line(exc)}') from None
    if len(data) != head.uncompressed_size:
        raise ChunkError(f'decompressed to {len(data)} bytes, expected '
                         f'{head.uncompressed_size}')
    if head.crc and zlib.crc32(data) != head.crc:
        raise ChunkError('CRC mismatch in the chunk records')
    return data


def read_chunk(f: Any, offset: int, length: int) -> Tuple[ChunkHead, bytes]:
    """Read the chunk a chunk index points at (``offset``, ``length``) and check it."""
    f.seek(offset)
    raw = f.read(length)
    if len(raw) < length:
        raise ChunkError('cut off: the file ends inside this chunk')
    head = parse_chunk_head(raw)
    if head is None:
        opcode = raw[0] if raw else None
        if opcode != Opcode.CHUNK:
            raise ChunkError(f'no chunk record at this offset (opcode {opcode:#04x})'
                             if opcode is not None else 'no chunk record at this offset')
        raise ChunkError('chunk record head is damaged (its lengths disagree)')
    if head.length != length:
        raise ChunkError(f'chunk record is {head.length} bytes, its index says {length}')
    return head, chunk_records(raw, head)


def read_record(data: Any, opcode: int, body: int, end: int) -> Any:
    """Parse a Schema, Channel or Metadata record body with mcap's classes; else ChunkError."""
    try:
        return _RECORD_CLASSES[opcode].read(ReadDataStream(io.BytesIO(data[body:end])))
    except Exception as exc:  # noqa: B902 - struct.error, UnicodeDecodeError, EndOfFile
        name = _RECORD_CLASSES[opcode].__name__
        raise ChunkError(f'{name} record at byte {body - 9} is damaged: '
                         f'{one_line(exc)}') from None


def body_agrees(body: bytes, opcode: int) -> bool:
    """
    Return whether a record body is exactly as long as its own fields say (True for Message).

    A damaged length in a record head would make a scan jump into the middle of later
    records; the fields of the body (string, array and map lengths) tell such a head apart.
    The fields of MCAP version 0 are fixed, so bytes left over are damage here.
    """
    cls = _SELF_SIZED.get(opcode)
    if cls is None:
        return True
    stream = ReadDataStream(io.BytesIO(body))
    try:
        cls.read(stream)
    except Exception:  # noqa: B902 - struct.error, UnicodeDecodeError, EndOfFile, ValueError
        return False
    return stream.count == len(body)


class Contents(NamedTuple):
    """What a run of records holds: messages per channel, time bounds, schemas, channels."""

    counts: Dict[int, int]
    log_time: Optional[Tuple[int, int]]
    publish_time: Optional[Tuple[int, int]]
    schemas: List[Any]
    channels: List[Any]


def contents(data: bytes) -> Contents:
    """Count the messages of a chunk's records and collect its Schema and Channel records."""
    counts, schemas, channels = {}, [], []
    log_min = log_max = pub_min = pub_max = None
    position, end = 0, len(data)
    while position < end:
        if position + 9 > end:
            raise ChunkError(f'record at byte {position} of the chunk is cut off')
        opcode, length = RECORD_HEAD.unpack_from(data, position)
        body = position + 9
        position = body + length
        if position > end:
            raise ChunkError(f'record at byte {body - 9} overruns the chunk')
        if opcode == Opcode.MESSAGE:
            channel_id, _, log_time, publish_time = MESSAGE_BODY.unpack_from(data, body)
            counts[channel_id] = counts.get(channel_id, 0) + 1
            if log_min is None:
                log_min = log_max = log_time
                pub_min = pub_max = publish_time
            else:
                log_min, log_max = min(log_min, log_time), max(log_max, log_time)
                pub_min, pub_max = min(pub_min, publish_time), max(pub_max, publish_time)
        elif opcode == Opcode.SCHEMA:
            schemas.append(read_record(data, opcode, body, position))
        elif opcode == Opcode.CHANNEL:
            channels.append(read_record(data, opcode, body, position))
    return Contents(counts, None if log_min is None else (log_min, log_max),
                    None if pub_min is None else (pub_min, pub_max), schemas, channels)


__all__ = ['body_agrees', 'ChunkError', 'ChunkHead', 'chunk_records', 'Contents', 'contents',
           'parse_chunk_head', 'read_chunk', 'read_record']
