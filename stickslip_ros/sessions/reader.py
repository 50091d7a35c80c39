"""
Read a session file (any rosbag2-form MCAP): channels, metadata, messages, and recovery.

Reading checks every CRC.  Without ``recover``, a file whose summary is missing (the writer
was killed, the file was cut) is refused at open, and so is a damaged one (the data section
CRC, else each chunk), with a one-line SessionError naming the damaged chunk where it is one:
no reader sees a message of a damaged file.  With ``recover=True`` every chunk is checked at open
(found through the summary's chunk index if it survived, else by scanning the file; see
recovery.py); the intact chunks are read, and ``warning`` (also issued as a SessionWarning),
``note`` and ``skipped`` say what was left out and which times it covered.  The records are
read by the mcap library (chunks.py, sections.py); a scan of damaged bytes judges their heads
first (heads.py).
"""

from collections import namedtuple
import json
import os
from typing import Any, Dict, Iterable, Iterator, List, Optional, Union
import warnings

from mcap.records import Message
from stickslip_ros.sessions.cdr import decoder_for
from stickslip_ros.sessions.chunks import ChunkError, read_chunk, records
from stickslip_ros.sessions.format import (FOOTER_SIZE, MAGIC, MESSAGE_ENCODING, one_line,
                                           PARAMETERS_RECORD, PROFILE, RECOVER_HINT,
                                           SCHEMA_ENCODING, SESSION_RECORD, SessionError,
                                           SessionWarning)
from stickslip_ros.sessions.recovery import (check_indexed, scan, skipped_chunks, SkippedChunk,
                                             Span)
from stickslip_ros.sessions.sections import (data_crc_ok, read_footer, read_header,
                                             read_metadata_record, read_summary, SectionError,
                                             summary_crc_ok)

SessionMessage = namedtuple('SessionMessage',
                            'topic schema_name message log_time publish_time')
SessionMessage.__doc__ = """One recorded message: topic, 'pkg/msg/Type', the decoded message
(or its CDR bytes with raw=True), log_time (wall, ns) and publish_time (simulation, ns)."""

ChannelInfo = namedtuple('ChannelInfo', 'id topic schema_name message_encoding metadata count')

NOT_FINALIZED = ('file was not finalized (no summary: the recording was interrupted or the '
                 'file is truncated)')


class SessionReader:
    """
    Read a session file (any rosbag2-form MCAP): channels, metadata, messages.

    ``recover=False``: a file without a summary raises SessionError; so does a damaged one,
    at open (the data section CRC is checked, or each chunk where the file has none).
    ``recover=True``: the intact chunks are read; then
    ``warning`` (one line; issued as a SessionWarning unless ``warn=False``), ``note`` (the same
    without the per-chunk list) and ``skipped`` (a SkippedChunk per chunk left out) say what
    was lost; all three are empty for an intact file.  ``skipped_inside``: those of them with
    an intact chunk after them (lost inside the file, not at the end of an unfinished one).
    """

    def __init__(self, path: os.PathLike, recover: bool = False, *, warn: bool = True):
        self.path = os.fspath(path)
        self.recover = recover
        self.warning: Optional[str] = None
        self.note: Optional[str] = None
        self.skipped: List[SkippedChunk] = []
        self.skipped_inside: List[SkippedChunk] = []
        self._problems: List[str] = []
        try:
            self._f = open(self.path, 'rb')
        except OSError as exc:
            raise SessionError(f'{self.path}: cannot open: {exc.strerror}') from None
        try:
            self._open()
        except SessionError:
            self._f.close()
            raise
        except Exception as exc:  # noqa: B902 - any parse failure is a corrupt file
            self._f.close()
            raise SessionError(f'{self.path}: corrupt MCAP file: {one_line(exc)}') from None
        if self.warning and warn:
            warnings.warn(self.warning, SessionWarning, stacklevel=2)

    # -- opening
    def _fail(self, problem):
        raise SessionError(f'{self.path}: {problem}')

    def _open(self):
        f = self._f
        self.size = os.fstat(f.fileno()).st_size
        if self.size == 0:
            self._fail('empty file, not an MCAP session')
        if f.read(8) != MAGIC:
            self._fail('not an MCAP file (bad magic bytes)')
        header, self._data_start = self._read_header()
        if header is None:          # recover: damaged; its chunks may still be there
            self.profile, self.library = None, None
            self._problems.append('header record damaged (profile not known)')
        else:
            self.profile, self.library = header.profile, header.library
            if header.profile != PROFILE:
                self._fail(f'MCAP profile is {header.profile!r}, not {PROFILE!r}: '
                           'not a ROS 2 session (foreign MCAP file)')
        self._footer = read_footer(f, self.size)
        self.finalized = self._footer is not None
        summary = summary_problem = None
        if self.finalized:
            try:
                summary = self._read_summary()
            except SessionError as exc:
                if not self.recover:
                    raise
                summary_problem = str(exc)[len(self.path) + 2:].split(';')[0]
        if summary is not None:
            self._from_summary(summary)
        elif not self.recover:
            found = scan(f, self.size, self._data_start, check=False)
            chunks = sum(1 for s in found.spans if s.is_chunk and s.problem is None)
            self._fail(f'{NOT_FINALIZED}; {chunks} complete chunk(s) can be read with '
                       'recover=True (CLI: --recover)')
        else:
            self._from_scan(summary_problem)
        for channel in self._channels.values():
            schema = self._schemas.get(channel.schema_id)
            if channel.message_encoding != MESSAGE_ENCODING or schema is None \
                    or schema.encoding not in (SCHEMA_ENCODING, 'ros2idl'):
                self._fail(f'channel {channel.topic!r} is not ROS 2 CDR '
                           f'(message encoding {channel.message_encoding!r}, schema '
                           f'{schema.encoding if schema else None!r}): foreign MCAP file')

    def _read_header(self):
        try:
            header, data_start = read_header(self._f, self.size)
        except SectionError as exc:
            if not self.recover:
                self._fail(f'{exc}; {RECOVER_HINT}')
            return None, 8
        if header is None and (not self.recover or self.size < 8 + 9 + 64):
            self._fail('not an MCAP file (no header record)')
        return header, data_start or 8

    def _read_summary(self):
        footer = self._footer
        summary_start = footer.summary_start
        if summary_start == 0:
            self._fail('MCAP file has no summary section (written without one); '
                       'cannot verify it')
        if not self._data_start <= summary_start <= self.size - 8 - FOOTER_SIZE:
            self._fail(f'footer damaged (summary start {summary_start} is outside the file); '
                       f'{RECOVER_HINT}')
        if not summary_crc_ok(self._f, self.size, footer):
            self._fail(f'summary CRC mismatch: file is corrupt; {RECOVER_HINT}')
        summary = read_summary(self._f)
        if summary is None or summary.statistics is None:
            self._fail('MCAP summary has no statistics record')
        self._summary_start = summary_start
        return summary

    def _from_summary(self, summary):
        self._schemas = dict(summary.schemas)
        self._channels = dict(summary.channels)
        stats = summary.statistics
        self._counts = dict(stats.channel_message_counts)
        self.message_count = stats.message_count
        self.chunk_count = stats.chunk_count
        self.log_time_range = ((stats.message_start_time, stats.message_end_time)
                               if stats.message_count else (None, None))
        self._metadata = self._read_metadata(summary.metadata_indexes)
        indexes = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        self._spans = [Span(i.chunk_start_offset, i.chunk_length,
                            log_time=(i.message_start_time, i.message_end_time),
                            channels=frozenset(i.message_index_offsets) or None)
                       for i in indexes]
        if not indexes:              # an unchunked file (other writers): its top-level records
            self._spans = scan(self._f, self.size, self._data_start, self._summary_start,
                               check=False).spans
        if not self.recover:
            self._check_whole()
            return
        if check_indexed(self._f, [s for s in self._spans if s.is_chunk]):
            self._count_intact()
        elif not self._data_crc_ok():
            self._problems.append('data section CRC mismatch outside the chunks (a metadata '
                                  'or message index record is damaged)')
        self._skip()
        self._compose('file is damaged', 0)

    def _read_metadata(self, indexes):
        metadata = {}
        for index in indexes:
            try:
                record = read_metadata_record(self._f, index.offset, index.length)
            except ChunkError:
                problem = f'metadata record {index.name!r} at offset {index.offset} is damaged'
                if not self.recover:
                    self._fail(f'{problem}; {RECOVER_HINT}')
                self._problems.append(f'{problem}; left out')
                continue
            metadata.setdefault(record.name, dict(record.metadata))
        return metadata

    def _from_scan(self, summary_problem):
        found = scan(self._f, self.size, self._data_start, check=True)
        self._spans = found.spans
        self._schemas, self._channels = found.schemas, found.channels
        self._metadata = found.metadata
        self._problems.extend(found.problems)
        self._count_intact()
        if self.profile is None and not self.chunk_count:
            self._fail('not an MCAP file (no header record, and no chunk found)')
        self._skip()
        if self.finalized:
            lead = f'summary unusable ({summary_problem}); chunks found by scanning the file'
        else:
            lead = NOT_FINALIZED
        self._compose(lead, 0 if found.footer else self.size - found.end, always=True)

    def _skip(self):
        self.skipped = skipped_chunks(self._spans)
        intact = [s.offset for s in self._spans if s.problem is None]
        self.skipped_inside = [s for s in self.skipped if intact and s.offset < intact[-1]]

    def _count_intact(self):
        counts, first, last = {}, None, None
        for span in self._spans:
            if span.problem is not None or span.contents is None:
                continue
            for channel_id, n in span.contents.counts.items():
                counts[channel_id] = counts.get(channel_id, 0) + n
            if span.contents.log_time is not None:
                low, high = span.contents.log_time
                first = low if first is None else min(first, low)
                last = high if last is None else max(last, high)
        orphans = {c: n for c, n in counts.items() if c not in self._channels}
        if orphans:
            self._problems.append(f'{sum(orphans.values())} message(s) on channel id(s) '
                                  f'{sorted(orphans)} left out: their channel record was in '
                                  'a damaged chunk')
        self._counts = {c: n for c, n in counts.items() if c in self._channels}
        self.message_count = sum(self._counts.values())
        self.chunk_count = sum(1 for s in self._spans if s.is_chunk and s.problem is None)
        self.log_time_range = (first, last)

    def _compose(self, lead, tail, always=False):
        if not (always or self.skipped or self._problems):
            return
        note = (f'{self.path}: {lead}: recovered {self.message_count} messages from '
                f'{self.chunk_count} intact chunk(s)')
        chunks = sum(1 for s in self.skipped if s.is_chunk)
        if chunks:
            note += f', skipped {chunks} damaged chunk(s)'
        if len(self.skipped) > chunks:
            note += f', {len(self.skipped) - chunks} unreadable region(s)'
        extras = list(self._problems)
        if tail:
            extras.append(f'{tail} byte(s) at the end ignored')
        self.note = '; '.join([note] + extras)
        self.warning = '; '.join([self.note] + [s.describe() for s in self.skipped])

    # -- contents
    @property
    def metadata(self) -> Dict[str, Dict[str, str]]:
        """Metadata records: name -> dict of str to str (the raw MCAP content)."""
        return {name: dict(values) for name, values in self._metadata.items()}

    @property
    def session(self) -> Dict[str, str]:
        """Return the ``stickslip_ros/session`` record (empty for files of other writers)."""
        return dict(self._metadata.get(SESSION_RECORD, {}))

    @property
    def parameters(self) -> Optional[Dict[str, Any]]:
        """Return the recorded parameters, JSON values decoded; None if the file has none."""
        record = self._metadata.get(PARAMETERS_RECORD)
        if record is None:
            return None
        return {name: json.loads(value) for name, value in record.items()}

    @property
    def channels(self) -> List[ChannelInfo]:
        """Return a ChannelInfo per channel, in channel id order."""
        out = []
        for cid in sorted(self._channels):
            channel = self._channels[cid]
            schema = self._schemas.get(channel.schema_id)
            out.append(ChannelInfo(cid, channel.topic, schema.name if schema else '',
                                   channel.message_encoding, dict(channel.metadata),
                                   self._counts.get(cid, 0)))
        return out

    @property
    def topics(self) -> Dict[str, str]:
        """Topic name -> 'pkg/msg/Type'."""
        return {c.topic: c.schema_name for c in self.channels}

    def schema(self, topic: str) -> Any:
        """Return the Schema record (mcap.records.Schema) of a topic's type."""
        for channel in self._channels.values():
            if channel.topic == topic:
                return self._schemas[channel.schema_id]
        raise KeyError(topic)

    def schema_text(self, topic: str) -> str:
        """Return the ros2msg definition text stored for a topic's type."""
        return self.schema(topic).data.decode('utf-8')

    @property
    def duration_ns(self) -> int:
        """Wall-time span of the messages (last minus first log_time), 0 when empty."""
        first, last = self.log_time_range
        return 0 if first is None else last - first

    def messages(self, topics: Union[None, str, Iterable[str]] = None, raw: bool = False,
                 start_time: Optional[int] = None) -> Iterator[SessionMessage]:
        """
        Yield SessionMessage in file order (the order they were recorded, as rosbag2 plays).

        ``topics``: an iterable of topic names to keep (None: all).  ``raw=True`` yields the CDR
        bytes instead of decoded messages (to republish them as they are).  ``start_time``:
        only messages logged at or after it (ns); the chunks that end before it are not read.
        A corrupt chunk raises SessionError when it is reached (with recover=True it was left
        out at open).
        """
        wanted = None if topics is None else set([topics] if isinstance(topics, str) else topics)
        decoders = {}
        try:
            for schema, channel, data, log_time, publish_time in self._iter_raw(wanted,
                                                                                start_time):
                if start_time is not None and log_time < start_time:
                    continue
                if raw:
                    value = data
                else:
                    decode = decoders.get(channel.id)
                    if decode is None:
                        decode = decoders[channel.id] = decoder_for(schema)
                    value = decode(data)
                yield SessionMessage(channel.topic, schema.name, value, log_time, publish_time)
        except SessionError:
            raise
        except Exception as exc:  # noqa: B902 - CRC, decompression, CDR: all corruption
            raise SessionError(f'{self.path}: corrupt MCAP file: {one_line(exc)}') from None

    def _load(self, span):
        try:
            if span.is_chunk:
                return read_chunk(self._f, span.offset, span.length)[1]
        except ChunkError as exc:
            self._fail(f'chunk at offset {span.offset} is corrupt: {exc}; {RECOVER_HINT}')
        self._f.seek(span.offset)
        return self._f.read(span.length)

    def _iter_raw(self, wanted, start_time=None):
        """Yield (schema, channel, data, log_time, publish_time) in file order, read by mcap."""
        channels, schemas = self._channels, self._schemas
        keep = {cid for cid, c in channels.items() if wanted is None or c.topic in wanted}
        for span in self._spans:
            if span.problem is not None:
                continue
            if span.channels is not None and keep.isdisjoint(span.channels):
                continue
            if (start_time is not None and span.log_time is not None
                    and span.log_time[1] < start_time):
                continue
            try:
                for record in records(self._load(span)):
                    # Schema and Channel records in chunks are repeated in the summary.
                    if type(record) is not Message:
                        continue
                    channel_id = record.channel_id
                    if channel_id in keep:
                        channel = channels[channel_id]
                        yield (schemas[channel.schema_id], channel, record.data,
                               record.log_time, record.publish_time)
                    elif channel_id not in channels and not self.recover:
                        self._fail(f'chunk at offset {span.offset} holds a message on channel '
                                   f'id {channel_id}, which no Channel record defines')
            except ChunkError as exc:
                self._fail(f'chunk at offset {span.offset} is corrupt: {exc}; {RECOVER_HINT}')

    def verify(self) -> int:
        """Check every chunk's CRC (and the data section CRC); return the intact chunks."""
        if self.recover:
            return self.chunk_count     # checked at open; damaged ones are in ``skipped``
        try:
            count = 0
            for span in self._spans:
                if span.is_chunk:
                    self._load(span)
                    count += 1
            if not self._data_crc_ok():
                self._fail(f'data section CRC mismatch: file is corrupt; {RECOVER_HINT}')
            return count
        except SessionError:
            raise
        except Exception as exc:  # noqa: B902
            raise SessionError(f'{self.path}: corrupt MCAP file: {one_line(exc)}') from None

    def _check_whole(self):
        """
        Refuse a damaged finalized file at open, before any of it is read (recover=False).

        The data section CRC covers every byte before the summary; on a mismatch (or in a
        file written without it) each chunk is checked, so that the one line names the
        damaged chunk where it is one.
        """
        crc_ok = self._data_crc_ok(missing=None)
        if crc_ok:
            return
        for span in self._spans:
            if span.is_chunk:
                self._load(span)
        if crc_ok is not None:
            self._fail(f'data section CRC mismatch: file is corrupt; {RECOVER_HINT}')

    def _data_crc_ok(self, missing=True):
        """Return whether the data section CRC holds; ``missing`` for a file without one."""
        return data_crc_ok(self._f, self._summary_start, missing)

    def close(self) -> None:
        """Close the file."""
        self._f.close()

    def __enter__(self) -> 'SessionReader':
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()


__all__ = ['ChannelInfo', 'SessionMessage', 'SessionReader']
