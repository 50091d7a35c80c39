"""
The parts of a session file around its chunks: header, footer, summary, data section CRC.

Each record is read by mcap (make_reader, StreamReader, mcap.records).  The summary CRC and
the data section CRC are computed here over the bytes they cover, as the MCAP specification
defines them: mcap's SeekingReader checks neither, and its StreamReader checks the data
section only by reading every record of it.
"""

import io
from typing import Any, Optional, Tuple
import zlib

from mcap.exceptions import RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import DataEnd, Footer, Header, Metadata
from mcap.stream_reader import StreamReader
from mcap.summary import Summary
from stickslip_ros.sessions.chunks import ChunkError, read_body
from stickslip_ros.sessions.format import FOOTER_SIZE, MAGIC, one_line

_DATA_END_SIZE = 9 + 4              # opcode, length, data section CRC


class SectionError(ValueError):
    """Why a part of the file around the chunks cannot be read, on one line."""


def read_header(f: Any, size: int) -> Tuple[Optional[Header], int]:
    """
    Return the Header record after the magic and where the records after it start.

    (None, 0) when there is no Header record (another opcode, or a length beyond the file);
    SectionError when there is one and it is damaged.
    """
    f.seek(8)
    if f.read(1) != bytes([Opcode.HEADER]):
        return None, 0
    f.seek(8)
    try:
        header = next(StreamReader(f, skip_magic=True, record_size_limit=size - 17).records)
    except RecordLengthLimitExceeded:
        return None, 0
    except Exception as exc:  # noqa: B902 - EndOfFile, struct.error, UnicodeDecodeError
        raise SectionError(f'header record damaged: {one_line(exc)}') from None
    return header, f.tell()


def read_footer(f: Any, size: int) -> Optional[Footer]:
    """Return the Footer record before the closing magic; None when the file has none."""
    if size < 8 + 9 + FOOTER_SIZE + 8:
        return None
    f.seek(size - 8)
    if f.read(8) != MAGIC:
        return None
    f.seek(size - 8 - FOOTER_SIZE)
    raw = f.read(FOOTER_SIZE)
    if raw[0] != Opcode.FOOTER:
        return None
    # its fields as they stand, whatever its length says: the summary CRC covers them all
    return read_body(raw[9:], Footer)


def summary_crc_ok(f: Any, size: int, footer: Footer) -> bool:
    """Return whether the summary CRC holds (True when the file was written without one)."""
    if not footer.summary_crc:
        return True
    f.seek(footer.summary_start)
    # the summary, then the footer's opcode, length and offsets: all but its CRC
    covered = f.read(size - 8 - 4 - footer.summary_start)
    return zlib.crc32(covered) == footer.summary_crc


def read_summary(f: Any) -> Optional[Summary]:
    """Return the summary section, read by mcap's SeekingReader."""
    f.seek(0)
    return make_reader(f, validate_crcs=True).get_summary()


def data_crc_ok(f: Any, summary_start: int, missing: Optional[bool] = True) -> Optional[bool]:
    """
    Return whether the data section CRC holds; ``missing`` for a file without one.

    The DataEnd record (opcode, length 4, CRC) sits right before the summary; its CRC covers
    every byte before it.
    """
    if summary_start < 8 + _DATA_END_SIZE:
        return missing
    f.seek(summary_start - _DATA_END_SIZE)
    raw = f.read(_DATA_END_SIZE)
    if raw[0] != Opcode.DATA_END:
        return missing
    try:
        stored = read_body(raw[9:], DataEnd).data_section_crc
    except ChunkError:
        return missing
    if stored == 0:
        return missing
    f.seek(0)
    crc, remaining = 0, summary_start - _DATA_END_SIZE
    while remaining:
        block = f.read(min(remaining, 1 << 20))
        if not block:
            return False
        crc = zlib.crc32(block, crc)
        remaining -= len(block)
    return crc == stored


def read_metadata_record(f: Any, offset: int, length: int) -> Metadata:
    """Return the Metadata record a metadata index points at; ChunkError if it is damaged."""
    f.seek(offset)
    raw = f.read(length)
    stream = io.BytesIO(raw)
    try:
        record = next(StreamReader(stream, skip_magic=True, record_size_limit=length).records)
    except Exception as exc:  # noqa: B902 - EndOfFile, struct.error, UnicodeDecodeError
        raise ChunkError(f'metadata record is damaged: {one_line(exc)}') from None
    if type(record) is not Metadata or stream.tell() != len(raw) or len(raw) < length:
        raise ChunkError('not a whole metadata record')
    return record


__all__ = ['data_crc_ok', 'read_footer', 'read_header', 'read_metadata_record',
           'read_summary', 'SectionError', 'summary_crc_ok']
