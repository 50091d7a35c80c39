"""
Write a session file in rosbag2's MCAP form (see stickslip_ros.sessions.format).

SessionWriter drives mcap's Writer as it is, through its public API (chunked, zstd or lz4,
chunk and data CRCs), into a sink without a user-space buffer, so that each completed chunk
is in the OS when the next message is written, and tells how many messages are in completed
chunks (``flushed``): those survive a SIGKILL or a write error; the file holds an exclusive
lock while it is written (see record_path).
"""

import datetime
import json
import os
import re
from typing import Any, Dict, Optional

from mcap.opcode import Opcode
from mcap.writer import CompressionType, LIBRARY_IDENTIFIER, Writer
from stickslip_ros.sessions.cdr import serialize
from stickslip_ros.sessions.format import (DEFAULT_CHUNK_SIZE, FORMAT_VERSION, MESSAGE_ENCODING,
                                           PARAMETERS_RECORD, PROFILE, ROSBAG2_RECORD,
                                           SCHEMA_ENCODING, SESSION_RECORD)
from stickslip_ros.sessions.qos import offered_qos_yaml
from stickslip_ros.sessions.record_path import open_locked
from stickslip_ros.sessions.ros_types import message_definition, type_hash, type_name

_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}


def package_version() -> str:
    """Return the installed stickslip_ros version (package.xml when not installed)."""
    try:
        from importlib.metadata import version
        return version('stickslip_ros')
    except Exception:  # noqa: B902 - PackageNotFoundError and broken metadata alike
        pass
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    try:
        with open(os.path.join(root, 'package.xml'), encoding='utf-8') as f:
            found = re.search(r'<version>([^<]+)</version>', f.read())
        return found.group(1).strip() if found else 'unknown'
    except OSError:
        return 'unknown'


def utc_now_iso() -> str:
    """Return the current UTC time as ISO 8601 text (microseconds, '+00:00')."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat()


def _text(value):
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True)


class _WriteThrough:
    """
    File sink without a user-space buffer: each chunk reaches the OS when it is written.

    So a SIGKILL loses only the chunk still being built (the page cache survives the process).
    ``chunks`` counts the Chunk records handed to the OS whole: mcap's Writer writes each in
    one call, so a write error after it (in the message indexes) still leaves it readable.
    """

    def __init__(self, path, exclusive):
        self._file = open_locked(path, exclusive)
        self._position = 0
        self.chunks = 0

    def write(self, data):
        view = memoryview(data)
        is_chunk = len(view) > 0 and view[0] == Opcode.CHUNK
        while view:
            n = self._file.write(view)
            if n is None:        # non-blocking file; cannot happen for a regular file
                raise BlockingIOError('write would block')
            view = view[n:]
            self._position += n
        self.chunks += is_chunk
        return len(data)

    def tell(self):
        return self._position

    def flush(self):
        pass

    def fileno(self):
        return self._file.fileno()

    def close(self):
        self._file.close()       # releases the lock


class SessionWriter:
    """
    Write one session file in rosbag2's MCAP form.

    ``metadata``: a dict; its entry 'parameters' (a dict of parameter names to values) goes to
    the ``stickslip_ros/parameters`` record as JSON, every other entry to the
    ``stickslip_ros/session`` record as text (non-strings as JSON).  ``package_version``,
    ``start_time`` (UTC ISO) and, from the parameters, ``law``, ``rho`` and ``D_star`` are
    added unless given.  Channels appear on first use or by add_channel().

    ``exclusive=True`` refuses a path that exists (RecordPathError); without it an existing
    file is replaced.  Either way a file another writer holds is refused (record_path).
    """

    def __init__(self, path: os.PathLike, metadata: Optional[Dict[str, Any]] = None,
                 compression: str = 'zstd', chunk_size: int = DEFAULT_CHUNK_SIZE,
                 exclusive: bool = False):
        if compression not in _COMPRESSION:
            raise ValueError(f'compression must be one of {sorted(_COMPRESSION)}, '
                             f'got {compression!r}')
        self.path = os.fspath(path)
        self.compression = compression
        self._channels = {}          # topic -> channel id
        self._schemas = {}           # type name -> schema id
        self._closed = False
        self._flushed = 0            # messages in Chunk records handed to the OS
        self.message_count = 0
        self._stream = _WriteThrough(self.path, exclusive)
        try:
            self._writer = Writer(self._stream, chunk_size=chunk_size,
                                  compression=_COMPRESSION[compression],
                                  enable_crcs=True, enable_data_crcs=True)
            self._writer.start(PROFILE, f'stickslip_ros/{package_version()}; '
                                        f'{LIBRARY_IDENTIFIER}')
            session, parameters = self._session_records(metadata or {})
            self._writer.add_metadata(ROSBAG2_RECORD,
                                      {'ROS_DISTRO': os.environ.get('ROS_DISTRO', 'jazzy')})
            self._writer.add_metadata(SESSION_RECORD, session)
            if parameters is not None:
                self._writer.add_metadata(PARAMETERS_RECORD, parameters)
        except BaseException:
            self._stream.close()
            if exclusive:        # the file is ours and holds no session: leave no stub behind
                os.unlink(self.path)
            raise

    @staticmethod
    def _session_records(metadata):
        metadata = dict(metadata)
        parameters = metadata.pop('parameters', None)
        session = {'format_version': FORMAT_VERSION, 'package_version': package_version(),
                   'start_time': utc_now_iso()}
        if parameters is not None:
            parameters = dict(parameters)
            for key in ('law', 'rho', 'D_star'):
                if key in parameters:
                    session[key] = _text(parameters[key])
            parameters = {str(k): json.dumps(v) for k, v in parameters.items()}
        session.update({str(k): _text(v) for k, v in metadata.items()})
        return session, parameters

    @property
    def bytes_written(self) -> int:
        """Bytes handed to the OS so far (completed chunks and records)."""
        return self._stream.tell()

    @property
    def chunk_count(self) -> int:
        """Chunk records handed to the OS so far."""
        return self._stream.chunks

    @property
    def topics(self) -> list:
        """Topics with a channel, in order of creation."""
        return list(self._channels)

    def add_channel(self, topic: str, msg_type: Any, qos: Any = None) -> int:
        """Create the channel of a topic (idempotent); ``qos``: see offered_qos_yaml()."""
        if topic in self._channels:
            return self._channels[topic]
        name = type_name(msg_type)
        schema_id = self._schemas.get(name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name, SCHEMA_ENCODING, message_definition(name).encode('utf-8'))
            self._schemas[name] = schema_id
        channel_metadata = {'offered_qos_profiles': offered_qos_yaml(qos)}
        hash_string = type_hash(name)
        if hash_string:
            channel_metadata['topic_type_hash'] = hash_string
        channel_id = self._writer.register_channel(topic, MESSAGE_ENCODING, schema_id,
                                                   channel_metadata)
        self._channels[topic] = channel_id
        return channel_id

    def write(self, topic: str, msg: Any, log_time_ns: int, publish_time_ns: int) -> None:
        """Serialize and write one message (its channel is created on first use)."""
        channel_id = self._channels.get(topic)
        if channel_id is None:
            channel_id = self.add_channel(topic, type(msg))
        self._add(channel_id, serialize(msg), log_time_ns, publish_time_ns)

    def write_serialized(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int,
                         msg_type: Any = None) -> None:
        """Write CDR bytes; the channel must exist unless ``msg_type`` is given."""
        channel_id = self._channels.get(topic)
        if channel_id is None:
            if msg_type is None:
                raise KeyError(f'no channel for {topic!r}: call add_channel() or pass msg_type')
            channel_id = self.add_channel(topic, msg_type)
        self._add(channel_id, data, log_time_ns, publish_time_ns)

    def _add(self, channel_id, data, log_time_ns, publish_time_ns):
        before, chunks = self._stream.tell(), self._stream.chunks
        try:
            self._writer.add_message(channel_id, int(log_time_ns), data, int(publish_time_ns))
        except BaseException:
            if self._stream.chunks != chunks:   # its chunk is in the file; an index failed
                self.message_count += 1
                self._flushed = self.message_count
            raise
        self.message_count += 1
        if self._stream.tell() != before:       # the chunk with this message was written
            self._flushed = self.message_count

    def add_metadata(self, name: str, data: Dict[str, Any]) -> None:
        """Write a Metadata record now (outside chunks): dict of str to str."""
        self._writer.add_metadata(name, {str(k): _text(v) for k, v in data.items()})

    @property
    def flushed(self) -> int:
        """Messages in completed chunks: in the file, readable after a SIGKILL or an error."""
        return self._flushed

    @property
    def pending(self) -> int:
        """Messages in the chunk being built, not yet in the file."""
        return self.message_count - self._flushed

    def _end_chunk(self, end):
        chunks = self._stream.chunks
        try:
            end()
        except BaseException:
            if self._stream.chunks != chunks:   # the chunk is in; the index or summary failed
                self._flushed = self.message_count
            raise
        self._flushed = self.message_count

    def flush(self) -> None:
        """End the chunk being built and hand it to the OS (readable after a SIGKILL)."""
        if self.pending:
            self._end_chunk(self._writer.flush)

    def close(self) -> None:
        """Finish the file (last chunk, summary, footer) and release it; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._end_chunk(self._writer.finish)
        finally:
            self._stream.close()

    def abandon(self) -> None:
        """Close the file without a summary (after a write error: it cannot be trusted)."""
        if not self._closed:
            self._closed = True
            try:
                self._stream.close()
            except OSError:
                pass

    def __enter__(self) -> 'SessionWriter':
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()


__all__ = ['package_version', 'SessionWriter', 'utc_now_iso']
