"""
Find what a damaged or unfinished session file still holds, chunk by chunk.

The chunks are found in one of two ways, whichever survived: the summary's chunk index (a
finalized file whose summary CRC holds), else a scan of the file record by record from the
header.  Each chunk is checked (read by mcap, decompressed, CRC); the intact ones are read,
the others reported as SkippedChunk with the time range they covered.  A scan that meets
bytes that are no record (zeros, a damaged record head) searches forward for the next chunk
head whose fields agree, so one damaged chunk costs that chunk, not the rest of the file.
The scan judges record heads by hand before it trusts them (heads.py says why); the records
it trusts are read by mcap.
"""

import dataclasses
import datetime
import mmap
from typing import Any, Dict, List, NamedTuple, Optional, Tuple

from mcap.opcode import Opcode
from mcap.records import Channel, Metadata, Schema
from stickslip_ros.sessions.chunks import (body_agrees, chunk_data, ChunkError, Contents,
                                           contents, parse_chunk, read_body, read_chunk)
from stickslip_ros.sessions.format import NS
from stickslip_ros.sessions.heads import chunk_times, HEAD_BYTES, parse_chunk_head, record_head

_KNOWN = frozenset(int(op) for op in Opcode)
_TOP_LEVEL = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata}


@dataclasses.dataclass
class Span:
    """A run of records to read: one Chunk record, or top-level messages (unchunked files)."""

    offset: int
    length: int
    is_chunk: bool = True
    log_time: Optional[Tuple[int, int]] = None    # from the chunk's head or its index entry
    channels: Optional[frozenset] = None          # channel ids in it, from the chunk index
    problem: Optional[str] = None                 # why it cannot be read; None: intact
    contents: Optional[Contents] = None           # what it holds, once counted


def _utc(ns: int) -> str:
    return datetime.datetime.fromtimestamp(ns / NS, datetime.timezone.utc).isoformat(
        timespec='milliseconds')


class SkippedChunk(NamedTuple):
    """
    A chunk left out, or a region of bytes no chunk could be read from (``is_chunk`` False).

    ``log_time``: the chunk's message_start/end_time from its head or its index entry (for a
    region: bounds from the intact neighbours); ``publish_time``: bounds from the intact
    neighbours.  Times in ns; None where unknown.
    """

    offset: int
    problem: str
    log_time: Optional[Tuple[Optional[int], Optional[int]]]
    publish_time: Tuple[Optional[int], Optional[int]]
    is_chunk: bool = True

    def describe(self) -> str:
        """Return one line: where, why, log_time span (UTC) and publish_time span (s)."""
        log = ('unknown' if self.log_time is None else ' .. '.join(
            '?' if t is None else _utc(t) for t in self.log_time))
        after, before = (('?' if t is None else f'{t / NS:.3f}') for t in self.publish_time)
        return (f'{"chunk" if self.is_chunk else "region"} at offset {self.offset} '
                f'({self.problem}): log_time {log}, publish_time {after} .. {before} s')


@dataclasses.dataclass
class Scan:
    """What a scan of the records found, in file order."""

    spans: List[Span]
    schemas: Dict[int, Any]
    channels: Dict[int, Any]
    metadata: Dict[str, Dict[str, str]]
    problems: List[str]           # damage outside chunks, one line each
    end: int                      # end of the last record read
    footer: bool = False          # the scan reached a Footer record


def _zero_filled(mm, start, stop):
    for block in range(start, stop, 1 << 20):
        if mm[block:min(stop, block + (1 << 20))].strip(b'\0'):
            return False
    return True


def _next_chunk(f, mm, start, stop):
    """Return the offset of the next complete, self-consistent chunk head, or None."""
    position = start
    while True:
        position = mm.find(b'\x06', position, stop)
        if position < 0:
            return None
        f.seek(position)
        head = parse_chunk_head(f.read(HEAD_BYTES), available=stop - position)
        if head is not None and head.complete and head.log_start <= head.log_end:
            return position
        position += 1


class _Scanner:
    """One pass over the records of [start, stop); see scan()."""

    def __init__(self, f, start, stop, check):
        self.f, self.stop, self.check = f, stop, check
        self.result = Scan([], {}, {}, {}, [], start)
        self.run = None           # the Span of top-level messages being extended

    def _end_run(self):
        run, self.run = self.run, None
        if run is not None and self.check:
            self.f.seek(run.offset)
            run.contents = contents(self.f.read(run.length))

    def _chunk(self, position, head, opcode):
        span = Span(position, head.length, log_time=(head.log_start, head.log_end))
        if opcode != Opcode.CHUNK:
            span.problem = f'record opcode damaged ({opcode:#04x} where a chunk is)'
        elif not head.complete:
            span.problem = 'cut off: the file ends inside this chunk'
        elif self.check:
            self.f.seek(position)
            raw = self.f.read(head.length)
            try:
                span.contents = contents(chunk_data(parse_chunk(raw)))
            except ChunkError as exc:
                span.problem = str(exc)
            else:
                for record in span.contents.schemas:
                    self.result.schemas.setdefault(record.id, record)
                for record in span.contents.channels:
                    self.result.channels.setdefault(record.id, record)
        self.result.spans.append(span)

    def _record(self, position, opcode, length):
        if opcode == Opcode.MESSAGE:
            if self.run is None:
                self.run = Span(position, 0, is_chunk=False)
                self.result.spans.append(self.run)
            self.run.length = position + 9 + length - self.run.offset
            return
        self._end_run()
        cls = _TOP_LEVEL.get(opcode)
        if cls is not None:
            self.f.seek(position + 9)
            try:
                record = read_body(self.f.read(length), cls)
            except ChunkError:
                self.result.problems.append(f'{Opcode(opcode).name.lower()} record at offset '
                                            f'{position} is damaged; left out')
                return
            if opcode == Opcode.METADATA:
                self.result.metadata.setdefault(record.name, dict(record.metadata))
            else:
                found = self.result.schemas if opcode == Opcode.SCHEMA else self.result.channels
                found.setdefault(record.id, record)

    def _whole_record(self, position, opcode, length):
        """Whether a record head found by the scan has a body its own fields agree with."""
        if opcode not in _KNOWN or opcode == Opcode.CHUNK or position + 9 + length > self.stop:
            return False
        if opcode == Opcode.MESSAGE:
            return True
        self.f.seek(position + 9)
        return body_agrees(self.f.read(length), opcode)

    def run_scan(self, mm):
        result, position, stop = self.result, self.result.end, self.stop
        while position + 9 <= stop:
            self.f.seek(position)
            head_bytes = self.f.read(HEAD_BYTES)
            opcode, length = record_head(head_bytes)
            head = parse_chunk_head(head_bytes, available=stop - position, any_opcode=True)
            if head is not None:
                self._end_run()
                self._chunk(position, head, opcode)
                if not head.complete:
                    break
                position += head.length
                result.end = position
                continue
            if self._whole_record(position, opcode, length):
                self._record(position, opcode, length)
                position += 9 + length
                result.end = position
                if opcode == Opcode.FOOTER:
                    result.footer = True
                    break
                continue
            # Not a record: zeros, a damaged head (its length would jump into later records),
            # or a record cut off by the end of the file.
            self._end_run()
            if opcode == Opcode.CHUNK and len(head_bytes) >= 25:
                result.spans.append(Span(position, 0, log_time=chunk_times(head_bytes),
                                         problem='chunk record head is damaged'))
            resume = _next_chunk(self.f, mm, position + 1, stop)
            if resume is None:
                break
            if opcode != Opcode.CHUNK:
                what = ('zero-filled' if _zero_filled(mm, position, resume)
                        else 'partly zero-filled' if opcode == 0
                        else f'a damaged {Opcode(opcode).name.lower()} record'
                        if opcode in _KNOWN else 'no record')
                result.spans.append(Span(position, resume - position, is_chunk=False,
                                         problem=f'{resume - position} bytes unreadable '
                                                 f'({what}; no intact chunk head in them)'))
            position = resume
        self._end_run()
        return result


def scan(f: Any, size: int, start: int, stop: Optional[int] = None,
         check: bool = True) -> Scan:
    """
    Walk the records of ``f`` from ``start`` (after the header) to ``stop`` (default: end).

    ``check``: decompress and CRC-check every chunk, count what it holds and collect the
    Schema and Channel records inside; without it, only find the chunks (a quick count).
    """
    stop = size if stop is None else min(stop, size)
    scanner = _Scanner(f, start, stop, check)
    if stop <= start:
        return scanner.result
    with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        return scanner.run_scan(mm)


def check_indexed(f: Any, spans: List[Span]) -> bool:
    """Check each chunk the summary indexes; count the intact ones' contents if any is not."""
    for span in spans:
        try:
            read_chunk(f, span.offset, span.length)
        except ChunkError as exc:
            span.problem = str(exc)
    damaged = any(span.problem for span in spans)
    if damaged:
        for span in spans:
            if span.problem is None:
                span.contents = contents(read_chunk(f, span.offset, span.length)[1])
    return damaged


def _neighbour(spans, indexes, field, end):
    for j in indexes:
        found = spans[j].contents
        if found is not None and getattr(found, field) is not None:
            return getattr(found, field)[end]
    return None


def skipped_chunks(spans: List[Span]) -> List[SkippedChunk]:
    """Describe the damaged spans, with time bounds from their intact neighbours."""
    out = []
    for i, span in enumerate(spans):
        if span.problem is None:
            continue
        before, after = range(i - 1, -1, -1), range(i + 1, len(spans))
        log_time = span.log_time
        if log_time is None and not span.is_chunk:
            log_time = (_neighbour(spans, before, 'log_time', 1),
                        _neighbour(spans, after, 'log_time', 0))
        out.append(SkippedChunk(span.offset, span.problem, log_time,
                                (_neighbour(spans, before, 'publish_time', 1),
                                 _neighbour(spans, after, 'publish_time', 0)),
                                span.is_chunk))
    return out


__all__ = ['check_indexed', 'Scan', 'scan', 'SkippedChunk', 'skipped_chunks', 'Span']
