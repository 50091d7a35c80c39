"""
Chunks of a session file and the records in them, read with mcap's StreamReader and records.

read_chunk() reads the Chunk record an index points at with mcap's StreamReader
(``emit_chunks``); chunk_data() decompresses its records and checks their size and CRC;
records() reads them with a StreamReader over those bytes; contents() counts what they hold.
The decompression is here rather than mcap's: its chunk reader (``breakup_chunk``, not in
its ``__all__``) checks no size, and a damaged chunk must be a ChunkError saying what is wrong
so that recovery can leave out that chunk alone.
"""

import io
from typing import Any, Dict, Iterator, List, NamedTuple, Optional, Tuple, Type
import zlib

import lz4.frame
from mcap.data_stream import ReadDataStream
from mcap.exceptions import RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd,
                          Footer, Header, McapRecord, Message, MessageIndex, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.stream_reader import StreamReader
from stickslip_ros.sessions.format import one_line
from stickslip_ros.sessions.heads import COMPRESSIONS
import zstandard

# Every record but Message and Chunk, whose fields alone say how long its body is.
SELF_SIZED = {Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
              Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata, Opcode.ATTACHMENT: Attachment,
              Opcode.MESSAGE_INDEX: MessageIndex, Opcode.CHUNK_INDEX: ChunkIndex,
              Opcode.ATTACHMENT_INDEX: AttachmentIndex, Opcode.METADATA_INDEX: MetadataIndex,
              Opcode.STATISTICS: Statistics, Opcode.SUMMARY_OFFSET: SummaryOffset,
              Opcode.DATA_END: DataEnd}


class ChunkError(ValueError):
    """Why a chunk (or a record) cannot be read, on one line."""


def read_body(body: bytes, cls: Type[McapRecord]) -> Any:
    """
    Return the record of class ``cls`` whose body is ``body``, read by mcap; else ChunkError.

    The body must be exactly as long as its own fields say: the fields of MCAP version 0 are
    fixed, so bytes left over are damage here.
    """
    stream = ReadDataStream(io.BytesIO(body))
    try:
        record = cls.read(stream)
    except Exception as exc:  # noqa: B902 - struct.error, UnicodeDecodeError, EndOfFile
        raise ChunkError(f'{cls.__name__} record is damaged: {one_line(exc)}') from None
    if stream.count != len(body):
        raise ChunkError(f'{cls.__name__} record is damaged: its fields take {stream.count} '
                         f'of its {len(body)} bytes')
    return record


def body_agrees(body: bytes, opcode: int) -> bool:
    """
    Return whether a record body is exactly as long as its own fields say (True for Message).

    A damaged length in a record head would make a scan jump into the middle of later
    records; the fields of the body (string, array and map lengths) tell such a head apart.
    """
    cls = SELF_SIZED.get(opcode)
    if cls is None:
        return True
    try:
        read_body(body, cls)
    except ChunkError:
        return False
    return True


def parse_chunk(raw: bytes) -> Chunk:
    """Return the Chunk record that ``raw`` is, whole, read by mcap; else ChunkError."""
    if not raw or raw[0] != Opcode.CHUNK:
        raise ChunkError(f'no chunk record at this offset (opcode {raw[0]:#04x})'
                         if raw else 'no chunk record at this offset')
    stream = io.BytesIO(raw)
    try:
        chunk = next(StreamReader(stream, skip_magic=True, emit_chunks=True,
                                  record_size_limit=len(raw) - 9).records)
    except RecordLengthLimitExceeded:
        raise ChunkError(f'chunk record head is damaged (its length is beyond the {len(raw)} '
                         'bytes of its index)') from None
    except Exception as exc:  # noqa: B902 - struct.error, UnicodeDecodeError, EndOfFile
        raise ChunkError(f'chunk record head is damaged: {one_line(exc)}') from None
    if stream.tell() != len(raw):
        raise ChunkError('chunk record head is damaged (its lengths disagree)')
    if chunk.compression not in COMPRESSIONS:
        raise ChunkError(f'chunk record head is damaged (compression {chunk.compression!r} '
                         'is none MCAP names)')
    return chunk


def chunk_data(chunk: Chunk) -> bytes:
    """Return a chunk's records, decompressed, after checking size and CRC; else ChunkError."""
    try:
        if chunk.compression == 'zstd':
            data = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == 'lz4':
            data = lz4.frame.decompress(chunk.data)
        else:
            data = chunk.data
    except Exception as exc:  # noqa: B902 - zstd.ZstdError, RuntimeError of lz4
        raise ChunkError(f'{chunk.compression} decompression failed: {one_line(exc)}') from None
    if len(data) != chunk.uncompressed_size:
        raise ChunkError(f'decompressed to {len(data)} bytes, expected '
                         f'{chunk.uncompressed_size}')
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ChunkError('CRC mismatch in the chunk records')
    return data


def read_chunk(f: Any, offset: int, length: int) -> Tuple[Chunk, bytes]:
    """Read the chunk an index points at (``offset``, ``length``): the record, its records."""
    f.seek(offset)
    raw = f.read(length)
    if len(raw) < length:
        raise ChunkError('cut off: the file ends inside this chunk')
    chunk = parse_chunk(raw)
    return chunk, chunk_data(chunk)


def records(data: bytes) -> Iterator[McapRecord]:
    """
    Yield the records of ``data`` (a chunk's records, or top-level ones), read by mcap.

    A record that is cut off or overruns ``data`` raises ChunkError with its position.
    """
    stream = io.BytesIO(data)
    end, tell = len(data), stream.tell
    reader = StreamReader(stream, skip_magic=True, record_size_limit=end).records
    start = 0
    try:
        while start < end:
            yield next(reader)
            start = tell()
    except StopIteration:           # a Footer record: nothing is read after it
        return
    except Exception as exc:  # noqa: B902 - EndOfFile, struct.error, UnicodeDecodeError
        raise ChunkError(f'record at byte {start} is damaged or cut off: '
                         f'{one_line(exc)}') from None


class Contents(NamedTuple):
    """What a run of records holds: messages per channel, time bounds, schemas, channels."""

    counts: Dict[int, int]
    log_time: Optional[Tuple[int, int]]
    publish_time: Optional[Tuple[int, int]]
    schemas: List[Schema]
    channels: List[Channel]


def contents(data: bytes) -> Contents:
    """Count the messages of a run of records and collect its Schema and Channel records."""
    counts, schemas, channels = {}, [], []
    log_times, publish_times = [], []
    for record in records(data):
        kind = type(record)
        if kind is Message:
            counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            log_times.append(record.log_time)
            publish_times.append(record.publish_time)
        elif kind is Schema:
            schemas.append(record)
        elif kind is Channel:
            channels.append(record)
    if not log_times:
        return Contents(counts, None, None, schemas, channels)
    return Contents(counts, (min(log_times), max(log_times)),
                    (min(publish_times), max(publish_times)), schemas, channels)


__all__ = ['body_agrees', 'chunk_data', 'ChunkError', 'Contents', 'contents', 'parse_chunk',
           'read_body', 'read_chunk', 'records', 'SELF_SIZED']
