"""
Sessions as MCAP files in the form rosbag2 writes them (no ROS graph needed).

A session file is what ``ros2 bag record -s mcap`` would have written for the same topics:
profile ``ros2``; one Schema per message type with encoding ``ros2msg`` and the full message
definition text (the type's .msg file, then each dependency after a line of 80 '=' and
``MSG: pkg/Type``); Channels with message encoding ``cdr`` and the metadata keys
``offered_qos_profiles`` (YAML, Jazzy form) and ``topic_type_hash`` (RIHS01); chunked and
compressed with zstd or lz4, chunk CRCs on.  Two fields carry this package's meaning:

* ``log_time``: wall time (ns since the Unix epoch) of publication or receipt, as rosbag2;
* ``publish_time``: simulation time (ns) of the rig when the message was made.

Session metadata goes into MCAP Metadata records written right after the header, so that a
file cut off by SIGKILL still carries it: ``stickslip_ros/session`` (package version, UTC start
time, friction law, free-form text), ``stickslip_ros/parameters`` (every parameter, values as
JSON) and ``rosbag2`` (ROS_DISTRO, as rosbag2 writes it).

Reading validates every CRC.  A file whose summary is missing (the writer was killed) is
refused unless ``recover=True``; then every completed chunk is read with the linear
(non-seeking) reader and a SessionWarning says the file was not finalized.
"""

from collections import namedtuple
import datetime
import errno
import functools
import importlib
import io
from itertools import chain
import json
import operator
import os
import re
import struct
import sys
import warnings
import zlib

import lz4.frame
from mcap._chunk_builder import ChunkBuilder
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import get_chunk_data_stream, StreamReader
from mcap.writer import CompressionType, LIBRARY_IDENTIFIER, Writer
import numpy as np
import zstandard

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
SESSION_RECORD = 'stickslip_ros/session'
PARAMETERS_RECORD = 'stickslip_ros/parameters'
ROSBAG2_RECORD = 'rosbag2'
FORMAT_VERSION = '1'
DEFAULT_CHUNK_SIZE = 256 * 1024     # ~0.4 s of the node's 1 kHz topic set, uncompressed

_MAGIC = b'\x89MCAP0\r\n'
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
_CDR_LE = b'\x00\x01\x00\x00'       # encapsulation header: plain CDR, little endian
_FLOAT64 = struct.Struct('<4sd')
_NS = 1_000_000_000
# rmw's RMW_DURATION_INFINITE as rosbag2 stores it (sec, nsec).
_INFINITE = (9223372036, 854775807)


class SessionError(Exception):
    """A session file that cannot be read: the message is one line naming the problem."""


class SessionWarning(UserWarning):
    """A session file that was read only in part (not finalized)."""


# --------------------------------------------------------------------------------------------
# Types, definitions, QoS: what rosbag2 stores per topic.

def type_name(msg_type):
    """Return 'pkg/msg/Type' for a message class, instance or name ('pkg/Type' is accepted)."""
    if isinstance(msg_type, str):
        parts = msg_type.split('/')
        if len(parts) == 2:
            return f'{parts[0]}/msg/{parts[1]}'
        if len(parts) == 3:
            return msg_type
        raise ValueError(f'not a ROS message type name: {msg_type!r}')
    cls = msg_type if isinstance(msg_type, type) else type(msg_type)
    module = cls.__module__.split('.')
    if len(module) < 2 or not hasattr(cls, 'get_fields_and_field_types'):
        raise TypeError(f'not a ROS 2 message type: {cls!r}')
    return f'{module[0]}/{module[1]}/{cls.__name__}'


@functools.lru_cache(maxsize=None)
def message_class(name):
    """Import the Python class of 'pkg/msg/Type'; None when the package is not installed."""
    pkg, ns, cls = type_name(name).split('/')
    try:
        return getattr(importlib.import_module(f'{pkg}.{ns}'), cls)
    except (ImportError, AttributeError):
        return None


def _share_directory(package):
    try:
        from ament_index_python.packages import get_package_share_directory
        return get_package_share_directory(package)
    except Exception:  # noqa: B902 - PackageNotFoundError, or no ament index in the env
        # The ROS wheels install share/ into the interpreter prefix; look there too.
        candidate = os.path.join(sys.prefix, 'share', package)
        if os.path.isdir(candidate):
            return candidate
        raise LookupError(f'package {package!r} not found (is AMENT_PREFIX_PATH set?)')


# rosbag2_cpp's LocalMessageDefinitionSource: field types are the first word of a line,
# with an optional array suffix; types without a package are in the including package.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))
_DELIMITER = '=' * 80 + '\n'


def _msg_path(name):
    pkg, ns, cls = type_name(name).split('/')
    return pkg, os.path.join(_share_directory(pkg), ns, cls)


@functools.lru_cache(maxsize=None)
def _msg_text(name):
    pkg, path = _msg_path(name)
    try:
        with open(path + '.msg', encoding='utf-8') as f:
            return pkg, f.read()
    except OSError:
        raise LookupError(f'no .msg definition for {name} at {path}.msg') from None


def _dependencies(text, package):
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        dep = match.group(1)
        if dep in _PRIMITIVES:
            continue
        deps.add(dep if '/' in dep else f'{package}/{dep}')
    return sorted(deps)      # rosbag2 keeps them in a std::set: byte order


@functools.lru_cache(maxsize=None)
def message_definition(msg_type):
    """
    Return the full ros2msg definition text of a type, byte for byte as rosbag2 builds it.

    The type's .msg text, then depth first, each dependency not seen before: a newline, 80 '=',
    ``MSG: pkg/Type`` and that type's text (rosbag2_cpp LocalMessageDefinitionSource).
    """
    return _with_dependencies(*_msg_text(type_name(msg_type)), msg_type)


def _with_dependencies(package, text, what):
    """Return ``text`` (of ``package``) with its dependencies appended as rosbag2 does."""
    seen = set()

    def append(package, text, depth):
        if depth <= 0:
            raise LookupError(f'recursion too deep resolving {what}')
        result = text
        for dep in _dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                dep_package, dep_text = _msg_text(dep)
                result += ('\n' + _DELIMITER + f'MSG: {dep}\n'
                           + append(dep_package, dep_text, depth - 1))
        return result

    return append(package, text, 50)


@functools.lru_cache(maxsize=None)
def service_definitions(srv_type):
    """
    Return a service's type name and the ros2msg texts of its request and response.

    ('pkg/srv/Type', request text, response text): the two halves of the type's .srv file,
    each with its dependencies appended as :func:`message_definition` appends them (the
    schemas a Foxglove client encodes a call with).
    """
    package = srv_type.__module__.split('.')[0]
    name = f'{package}/srv/{srv_type.__name__}'
    path = os.path.join(_share_directory(package), 'srv', srv_type.__name__ + '.srv')
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except OSError:
        raise LookupError(f'no .srv definition for {name} at {path}') from None
    request, response = re.split(r'^---[ \t]*$\n?', text, maxsplit=1, flags=re.MULTILINE)
    return (name, _with_dependencies(package, request, name),
            _with_dependencies(package, response, name))


@functools.lru_cache(maxsize=None)
def type_hash(msg_type):
    """Return the RIHS01 type hash rosidl generated for the type, or None if unknown."""
    name = type_name(msg_type)
    try:
        _, path = _msg_path(name)
        with open(path + '.json', encoding='utf-8') as f:
            description = json.load(f)
    except (OSError, LookupError, ValueError):
        return None
    for entry in description.get('type_hashes', ()):
        if entry.get('type_name') == name:
            return entry.get('hash_string')
    return None


def _policy_name(value, default):
    key = getattr(value, 'short_key', value)
    if key in (None, 'system_default'):
        return default       # what the middleware (Fast DDS) reports for the default
    return str(key)


def _duration(value):
    if value is None:
        return _INFINITE
    ns = value.nanoseconds if hasattr(value, 'nanoseconds') else int(value)
    if ns <= 0:              # unspecified: the graph reports infinite
        return _INFINITE
    return divmod(ns, _NS)


def offered_qos_yaml(qos=None):
    """
    Return the ``offered_qos_profiles`` text rosbag2 (Jazzy) stores for one publisher.

    rosbag2 records the offer as the ROS graph reports it: history 'unknown' and depth 0
    (DDS discovery does not carry them), unspecified durations as infinite; policy names are
    strings since metadata version 9 (Jazzy).  ``qos`` is an rclpy QoSProfile (or any object
    with its attribute names), None for the default publisher profile (reliable, volatile),
    or a ready YAML string that is passed through.
    """
    if isinstance(qos, str):
        return qos
    lines = ['- history: unknown', '  depth: 0',
             f"  reliability: {_policy_name(getattr(qos, 'reliability', None), 'reliable')}",
             f"  durability: {_policy_name(getattr(qos, 'durability', None), 'volatile')}"]
    for key in ('deadline', 'lifespan'):
        sec, nsec = _duration(getattr(qos, key, None))
        lines += [f'  {key}:', f'    sec: {sec}', f'    nsec: {nsec}']
    lines.append(f"  liveliness: {_policy_name(getattr(qos, 'liveliness', None), 'automatic')}")
    sec, nsec = _duration(getattr(qos, 'liveliness_lease_duration', None))
    lines += ['  liveliness_lease_duration:', f'    sec: {sec}', f'    nsec: {nsec}']
    avoid = bool(getattr(qos, 'avoid_ros_namespace_conventions', False))
    lines.append(f'  avoid_ros_namespace_conventions: {str(avoid).lower()}')
    return '\n'.join(lines)      # yaml-cpp's Dump: no newline at the end


def parse_offered_qos(text):
    """
    Return the first offered profile of an ``offered_qos_profiles`` text as a dict.

    Keys as rosbag2 writes them (history, depth, reliability, durability, deadline, ...);
    policy values as strings (older bags' integers are passed through); None when empty.
    For replay: recreate a publisher with the recorded reliability and durability.
    """
    import yaml
    profiles = yaml.safe_load(text) if text else None
    if not profiles:
        return None
    return dict(profiles[0])


# --------------------------------------------------------------------------------------------
# CDR

def serialize(msg):
    """Serialize a message to CDR; std_msgs/Float64 (7 of the node's 10 topics) by struct."""
    if type(msg).__name__ == 'Float64' and type(msg).__module__.startswith('std_msgs.'):
        return _FLOAT64.pack(_CDR_LE, msg.data)
    return _rclpy_serialize(msg)


def _rclpy_serialize(msg):
    from rclpy.serialization import serialize_message  # C (rmw typesupport); no rclpy.init
    return serialize_message(msg)


def _decoder_for(schema):
    """Return a bytes -> message function for a schema: the installed class, else dynamic."""
    cls = message_class(schema.name) if schema.name.count('/') in (1, 2) else None
    if cls is not None:
        from rclpy.serialization import deserialize_message
        if schema.name == 'std_msgs/msg/Float64':
            def decode_float64(data):
                if len(data) == 12 and data[:4] == _CDR_LE:
                    return cls(data=_FLOAT64.unpack(data)[1])
                return deserialize_message(data, cls)
            return decode_float64
        return functools.partial(_deserialize, cls=cls, deserialize=deserialize_message)
    from mcap_ros2.decoder import DecoderFactory
    decoder = DecoderFactory().decoder_for(MESSAGE_ENCODING, schema)
    if decoder is None:
        raise SessionError(f'cannot decode schema {schema.name!r} ({schema.encoding})')
    return decoder


def _deserialize(data, cls, deserialize):
    return deserialize(data, cls)


# --------------------------------------------------------------------------------------------
# Writing

def package_version():
    """Return the installed stickslip_ros version (package.xml when not installed)."""
    try:
        from importlib.metadata import version
        return version('stickslip_ros')
    except Exception:  # noqa: B902 - PackageNotFoundError and broken metadata alike
        pass
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        with open(os.path.join(here, 'package.xml'), encoding='utf-8') as f:
            found = re.search(r'<version>([^<]+)</version>', f.read())
        return found.group(1).strip() if found else 'unknown'
    except OSError:
        return 'unknown'


def utc_now_iso():
    """Return the current UTC time as ISO 8601 text (microseconds, '+00:00')."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat()


def _text(value):
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True)


class _WriteThrough:
    """
    File sink without a user-space buffer: each chunk reaches the OS when it is written.

    So a SIGKILL loses only the chunk still being built (the page cache survives the process).
    """

    def __init__(self, path):
        self._file = open(path, 'wb', buffering=0)
        self._position = 0

    def write(self, data):
        view = memoryview(data)
        while view:
            n = self._file.write(view)
            if n is None:        # non-blocking file; cannot happen for a regular file
                raise OSError(errno.EAGAIN, 'write would block')
            view = view[n:]
            self._position += n
        return len(data)

    def tell(self):
        return self._position

    def flush(self):
        pass

    def fileno(self):
        return self._file.fileno()

    def close(self):
        self._file.close()


_MESSAGE_HEAD = struct.Struct('<BQHIQQ')     # opcode, length, channel, sequence, log, publish
_RECORD_HEAD = struct.Struct('<BQ')
_MESSAGE_BODY = struct.Struct('<HIQQ')


def _chunk_data(chunk):
    """Return a chunk's records, decompressed, after checking their CRC."""
    if chunk.compression == 'zstd':
        data = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == 'lz4':
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == '':
        data = chunk.data
    else:
        raise SessionError(f'unsupported chunk compression {chunk.compression!r}')
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f'chunk decompressed to {len(data)} bytes, '
                         f'expected {chunk.uncompressed_size}')
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError('crc validation failed in Chunk')
    return data


class _PackedMessageIndex(MessageIndex):
    """A MessageIndex written with one struct.pack: the bytes of mcap's, 10x less Python."""

    def write(self, stream):
        n = len(self.records)
        stream.write(struct.pack(f'<BQHI{2 * n}Q', Opcode.MESSAGE_INDEX, 6 + 16 * n,
                                 self.channel_id, 16 * n, *chain.from_iterable(self.records)))


class _PackedChunkBuilder(ChunkBuilder):
    """
    mcap's ChunkBuilder, writing each Message record with one struct.pack.

    Same bytes as the stock builder (test_mcap_io checks it); the stock one spends ~5 us of
    Python per message and ~10 ms per 256 KiB chunk on its index, all of it holding the GIL
    that the node's tick needs.
    """

    def add_message(self, message):
        log_time = message.log_time
        if self.num_messages == 0 or log_time < self.message_start_time:
            self.message_start_time = log_time
        if log_time > self.message_end_time:
            self.message_end_time = log_time
        index = self.message_indices.get(message.channel_id)
        if index is None:
            index = self.message_indices[message.channel_id] = _PackedMessageIndex(
                channel_id=message.channel_id, records=[])
        buffer = self.record_writer._buffer
        index.records.append((log_time, buffer.tell()))
        self.num_messages += 1
        data = message.data
        buffer.write(_MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + len(data), message.channel_id,
                                        message.sequence, log_time, message.publish_time))
        buffer.write(data)


def _pack_chunks(writer):
    """Give an mcap Writer the packed chunk builder (left as it is if mcap's layout changed)."""
    current = getattr(writer, '_Writer__chunk_builder', None)
    if type(current) is ChunkBuilder and hasattr(current.record_writer, '_buffer'):
        writer._Writer__chunk_builder = _PackedChunkBuilder()
    return writer


class SessionWriter:
    """
    Write one session file in rosbag2's MCAP form.

    ``metadata``: a dict; its entry 'parameters' (a dict of parameter names to values) goes to
    the ``stickslip_ros/parameters`` record as JSON, every other entry to the
    ``stickslip_ros/session`` record as text (non-strings as JSON).  ``package_version``,
    ``start_time`` (UTC ISO) and, from the parameters, ``law``, ``rho`` and ``D_star`` are
    added unless given.  Channels appear on first use or by add_channel().
    """

    def __init__(self, path, metadata=None, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE):
        if compression not in _COMPRESSION:
            raise ValueError(f'compression must be one of {sorted(_COMPRESSION)}, '
                             f'got {compression!r}')
        self.path = os.fspath(path)
        self.compression = compression
        self._channels = {}          # topic -> channel id
        self._schemas = {}           # type name -> schema id
        self._closed = False
        self._unflushed = 0          # messages in the chunk being built
        self.message_count = 0
        self._stream = _WriteThrough(self.path)
        try:
            self._writer = Writer(self._stream, chunk_size=chunk_size,
                                  compression=_COMPRESSION[compression],
                                  enable_crcs=True, enable_data_crcs=True)
            _pack_chunks(self._writer)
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
    def bytes_written(self):
        """Bytes handed to the OS so far (completed chunks and records)."""
        return self._stream.tell()

    @property
    def topics(self):
        """Topics with a channel, in order of creation."""
        return list(self._channels)

    def add_channel(self, topic, msg_type, qos=None):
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

    def write(self, topic, msg, log_time_ns, publish_time_ns):
        """Serialize and write one message (its channel is created on first use)."""
        channel_id = self._channels.get(topic)
        if channel_id is None:
            channel_id = self.add_channel(topic, type(msg))
        self._add(channel_id, serialize(msg), log_time_ns, publish_time_ns)

    def write_serialized(self, topic, data, log_time_ns, publish_time_ns, msg_type=None):
        """Write CDR bytes; the channel must exist unless ``msg_type`` is given."""
        channel_id = self._channels.get(topic)
        if channel_id is None:
            if msg_type is None:
                raise KeyError(f'no channel for {topic!r}: call add_channel() or pass msg_type')
            channel_id = self.add_channel(topic, msg_type)
        self._add(channel_id, data, log_time_ns, publish_time_ns)

    def _add(self, channel_id, data, log_time_ns, publish_time_ns):
        before = self._stream.tell()
        self._writer.add_message(channel_id, int(log_time_ns), data, int(publish_time_ns))
        self.message_count += 1
        self._unflushed = 0 if self._stream.tell() != before else self._unflushed + 1

    def add_metadata(self, name, data):
        """Write a Metadata record now (outside chunks): dict of str to str."""
        self._writer.add_metadata(name, {str(k): _text(v) for k, v in data.items()})

    @property
    def pending(self):
        """Messages in the chunk being built, not yet in the file."""
        return self._unflushed

    def flush(self):
        """End the chunk being built and hand it to the OS (readable after a SIGKILL)."""
        if self._unflushed:
            self._writer.flush()
            self._unflushed = 0

    def close(self):
        """Finish the file (last chunk, summary, footer) and release it; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._stream.close()

    def abandon(self):
        """Close the file without a summary (after a write error: it cannot be trusted)."""
        if not self._closed:
            self._closed = True
            try:
                self._stream.close()
            except OSError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()


# --------------------------------------------------------------------------------------------
# Reading

SessionMessage = namedtuple('SessionMessage',
                            'topic schema_name message log_time publish_time')
SessionMessage.__doc__ = """One recorded message: topic, 'pkg/msg/Type', the decoded message
(or its CDR bytes with raw=True), log_time (wall, ns) and publish_time (simulation, ns)."""

ChannelInfo = namedtuple('ChannelInfo', 'id topic schema_name message_encoding metadata count')


class _Until(io.RawIOBase):
    """A read-only view of a file that ends at ``end`` (the last complete record)."""

    def __init__(self, f, end):
        self._f = f
        self._end = end

    def readable(self):
        return True

    def readinto(self, buffer):
        n = min(len(buffer), self._end - self._f.tell())
        if n <= 0:
            return 0
        data = self._f.read(n)
        buffer[:len(data)] = data
        return len(data)


def _one_line(exc):
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) < 300 else text[:297] + '...'


class SessionReader:
    """
    Read a session file (any rosbag2-form MCAP): channels, metadata, messages.

    A file without a summary (not finalized: the writer was killed, or the file was cut) raises
    SessionError unless ``recover=True``; then its completed chunks are read and ``warning``
    (also issued as a SessionWarning) says what was lost.
    """

    def __init__(self, path, recover=False):
        self.path = os.fspath(path)
        self.recover = recover
        self.warning = None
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
            raise SessionError(f'{self.path}: corrupt MCAP file: {_one_line(exc)}') from None

    # -- opening
    def _fail(self, problem):
        raise SessionError(f'{self.path}: {problem}')

    def _open(self):
        f = self._f
        self.size = os.fstat(f.fileno()).st_size
        if self.size == 0:
            self._fail('empty file, not an MCAP session')
        if f.read(8) != _MAGIC:
            self._fail('not an MCAP file (bad magic bytes)')
        opcode, length = struct.unpack('<BQ', f.read(9).ljust(9, b'\xff'))
        if opcode != Opcode.HEADER or 17 + length > self.size:
            self._fail('not an MCAP file (no header record)')
        header = Header.read(ReadDataStream(io.BytesIO(f.read(length))))
        self.profile, self.library = header.profile, header.library
        if header.profile != PROFILE:
            self._fail(f'MCAP profile is {header.profile!r}, not {PROFILE!r}: '
                       'not a ROS 2 session (foreign MCAP file)')
        self.finalized = self._has_footer()
        if self.finalized:
            self._open_summary()
        else:
            self._open_linear()
        for channel in self._channels.values():
            schema = self._schemas.get(channel.schema_id)
            if channel.message_encoding != MESSAGE_ENCODING or schema is None \
                    or schema.encoding not in (SCHEMA_ENCODING, 'ros2idl'):
                self._fail(f'channel {channel.topic!r} is not ROS 2 CDR '
                           f'(message encoding {channel.message_encoding!r}, schema '
                           f'{schema.encoding if schema else None!r}): foreign MCAP file')

    def _has_footer(self):
        if self.size < 8 + 9 + _FOOTER_SIZE + 8:
            return False
        self._f.seek(self.size - 8)
        if self._f.read(8) != _MAGIC:
            return False
        self._f.seek(self.size - 8 - _FOOTER_SIZE)
        return self._f.read(1)[0] == Opcode.FOOTER

    def _open_summary(self):
        f = self._f
        f.seek(self.size - 8 - _FOOTER_SIZE)
        raw_footer = f.read(_FOOTER_SIZE)
        summary_start, summary_offset_start, summary_crc = struct.unpack_from('<QQI',
                                                                              raw_footer, 9)
        if summary_start == 0:
            self._fail('MCAP file has no summary section (written without one); '
                       'cannot verify it')
        if summary_crc:
            f.seek(summary_start)
            crc = zlib.crc32(f.read(self.size - 8 - _FOOTER_SIZE - summary_start))
            crc = zlib.crc32(raw_footer[:-4], crc)
            if crc != summary_crc:
                self._fail('summary CRC mismatch: file is corrupt')
        f.seek(0)
        self._reader = SeekingReader(f, validate_crcs=True)
        summary = self._reader.get_summary()
        if summary is None or summary.statistics is None:
            self._fail('MCAP summary has no statistics record')
        self._summary = summary
        self._schemas = dict(summary.schemas)
        self._channels = dict(summary.channels)
        stats = summary.statistics
        self._counts = dict(stats.channel_message_counts)
        self.message_count = stats.message_count
        self.chunk_count = stats.chunk_count
        self.log_time_range = ((stats.message_start_time, stats.message_end_time)
                               if stats.message_count else (None, None))
        self._metadata = {}
        for record in self._reader.iter_metadata():
            self._metadata.setdefault(record.name, dict(record.metadata))

    def _scan_records(self):
        """Hop over record headers; return (end of the last complete record, chunks, tail)."""
        f, position, chunks = self._f, 8, 0
        while position + 9 <= self.size:
            f.seek(position)
            opcode, length = struct.unpack('<BQ', f.read(9))
            if opcode == 0 or opcode > 0x7F or position + 9 + length > self.size:
                break            # cut inside this record (or zero-filled tail)
            if opcode == Opcode.CHUNK:
                chunks += 1
            position += 9 + length
            if opcode == Opcode.FOOTER:
                break
        return position, chunks, self.size - position

    def _open_linear(self):
        end, chunks, tail = self._scan_records()
        problem = ('file was not finalized (no summary: the recording was interrupted or '
                   'the file is truncated)')
        if not self.recover:
            self._fail(f'{problem}; {chunks} complete chunk(s) can be read with recover=True '
                       '(CLI: --recover)')
        self._end = end
        self._schemas, self._channels, self._counts, self._metadata = {}, {}, {}, {}
        self.message_count, self.chunk_count = 0, chunks
        first = last = None
        for record in self._linear_records():
            if isinstance(record, Message):
                self.message_count += 1
                self._counts[record.channel_id] = self._counts.get(record.channel_id, 0) + 1
                first = record.log_time if first is None else min(first, record.log_time)
                last = record.log_time if last is None else max(last, record.log_time)
            elif isinstance(record, Schema):
                self._schemas[record.id] = record
            elif isinstance(record, Channel):
                self._channels[record.id] = record
            elif isinstance(record, Metadata):
                self._metadata.setdefault(record.name, dict(record.metadata))
        self.log_time_range = (first, last)
        self.warning = (f'{self.path}: {problem}: recovered {self.message_count} messages from '
                        f'{chunks} complete chunk(s); {tail} byte(s) at the end ignored')
        warnings.warn(self.warning, SessionWarning, stacklevel=3)

    def _linear_records(self, emit_chunks=False):
        """Yield the records up to the last complete one (mcap's non-seeking stream reader)."""
        self._f.seek(0)
        stream = StreamReader(io.BufferedReader(_Until(self._f, self._end)),
                              validate_crcs=True, emit_chunks=emit_chunks)
        records = stream.records
        while True:
            try:
                record = next(records)
            except (StopIteration, EndOfFile):
                return       # EndOfFile: the clean end of the complete records
            yield record

    # -- contents
    @property
    def metadata(self):
        """Metadata records: name -> dict of str to str (the raw MCAP content)."""
        return {name: dict(values) for name, values in self._metadata.items()}

    @property
    def session(self):
        """Return the ``stickslip_ros/session`` record (empty for files of other writers)."""
        return dict(self._metadata.get(SESSION_RECORD, {}))

    @property
    def parameters(self):
        """Return the recorded parameters, JSON values decoded; None if the file has none."""
        record = self._metadata.get(PARAMETERS_RECORD)
        if record is None:
            return None
        return {name: json.loads(value) for name, value in record.items()}

    @property
    def channels(self):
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
    def topics(self):
        """Topic name -> 'pkg/msg/Type'."""
        return {c.topic: c.schema_name for c in self.channels}

    def schema_text(self, topic):
        """Return the ros2msg definition text stored for a topic's type."""
        for channel in self._channels.values():
            if channel.topic == topic:
                return self._schemas[channel.schema_id].data.decode('utf-8')
        raise KeyError(topic)

    @property
    def duration_ns(self):
        """Wall-time span of the messages (last minus first log_time), 0 when empty."""
        first, last = self.log_time_range
        return 0 if first is None else last - first

    def messages(self, topics=None, raw=False, start_time=None):
        """
        Yield SessionMessage in file order (the order they were recorded, as rosbag2 plays).

        ``topics``: an iterable of topic names to keep (None: all).  ``raw=True`` yields the CDR
        bytes instead of decoded messages (to republish them as they are).  ``start_time``:
        only messages logged at or after it (ns); the chunks that end before it are not read.
        A corrupt chunk raises SessionError when it is reached.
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
                        decode = decoders[channel.id] = _decoder_for(schema)
                    value = decode(data)
                yield SessionMessage(channel.topic, schema.name, value, log_time, publish_time)
        except SessionError:
            raise
        except Exception as exc:  # noqa: B902 - CRC, decompression, CDR: all corruption
            raise SessionError(f'{self.path}: corrupt MCAP file: {_one_line(exc)}') from None

    def _iter_raw(self, wanted, start_time=None):
        """Yield (schema, channel, data, log_time, publish_time) in file order."""
        if self.finalized and self._summary.chunk_indexes:
            yield from self._iter_chunks(wanted, start_time)
            return
        if self.finalized:           # an unchunked file (other writers): mcap's reader
            self._f.seek(0)
            for schema, channel, m in SeekingReader(self._f, validate_crcs=True).iter_messages(
                    topics=wanted, log_time_order=False):
                yield schema, channel, m.data, m.log_time, m.publish_time
            return
        schemas, channels = {}, {}
        for record in self._linear_records():
            if isinstance(record, Message):
                channel = channels[record.channel_id]
                if wanted is None or channel.topic in wanted:
                    yield (schemas[channel.schema_id], channel, record.data, record.log_time,
                           record.publish_time)
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record

    def _iter_chunks(self, wanted, start_time=None):
        """
        Read the indexed chunks in file order: decompress, check the CRC, unpack records.

        The same checks as mcap's SeekingReader(validate_crcs=True), with the records of a
        chunk unpacked by struct instead of a Python object each (5x faster replay).
        """
        channels, schemas = self._channels, self._schemas
        keep = {cid for cid, c in channels.items() if wanted is None or c.topic in wanted}
        f = self._f
        for index in sorted(self._summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if index.message_index_offsets and keep.isdisjoint(index.message_index_offsets):
                continue
            if start_time is not None and index.message_end_time < start_time:
                continue
            f.seek(index.chunk_start_offset + 9)
            data = _chunk_data(Chunk.read(ReadDataStream(f)))
            position, end = 0, len(data)
            while position < end:
                opcode, length = _RECORD_HEAD.unpack_from(data, position)
                body = position + 9
                position = body + length
                if position > end:
                    raise SessionError(f'{self.path}: corrupt chunk at offset '
                                       f'{index.chunk_start_offset}: record overruns it')
                if opcode == Opcode.MESSAGE:
                    channel_id, _, log_time, publish_time = _MESSAGE_BODY.unpack_from(data, body)
                    if channel_id in keep:
                        channel = channels[channel_id]
                        yield (schemas[channel.schema_id], channel, data[body + 22:position],
                               log_time, publish_time)
                # Schema and Channel records in chunks are repeated in the summary.

    def verify(self):
        """Decompress every chunk and check its CRC (and the data section CRC); return count."""
        try:
            if not self.finalized:
                return sum(1 for r in self._linear_records(emit_chunks=True)
                           if isinstance(r, Chunk) and get_chunk_data_stream(r, True))
            for index in self._summary.chunk_indexes:
                self._f.seek(index.chunk_start_offset + 9)
                get_chunk_data_stream(Chunk.read(ReadDataStream(self._f)), validate_crc=True)
            self._verify_data_crc()
            return len(self._summary.chunk_indexes)
        except SessionError:
            raise
        except Exception as exc:  # noqa: B902
            raise SessionError(f'{self.path}: corrupt MCAP file: {_one_line(exc)}') from None

    def _verify_data_crc(self):
        f = self._f
        f.seek(self.size - 8 - _FOOTER_SIZE)
        summary_start = struct.unpack_from('<Q', f.read(_FOOTER_SIZE), 9)[0]
        # DataEnd (opcode, length 4, crc) sits right before the summary.
        f.seek(summary_start - 13)
        opcode, length, stored = struct.unpack('<BQI', f.read(13))
        if opcode != Opcode.DATA_END or length != 4 or stored == 0:
            return
        f.seek(0)
        crc, remaining = 0, summary_start - 13
        while remaining:
            block = f.read(min(remaining, 1 << 20))
            crc = zlib.crc32(block, crc)
            remaining -= len(block)
        if crc != stored:
            self._fail('data section CRC mismatch: file is corrupt')

    def close(self):
        """Close the file."""
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()


# --------------------------------------------------------------------------------------------
# Offline access: numpy arrays per topic

class TopicData:
    """
    One topic of a loaded session: times and flattened fields as numpy arrays.

    ``log_time`` (wall, ns, int64), ``publish_time`` (simulation, ns, int64) and ``fields``:
    dotted field paths as ``ros2 topic echo --field`` names them ('data', 'wrench.force.x');
    a std_msgs/Header becomes 'stamp' (int64 ns) and 'frame_id' (list); Time and Duration
    values int64 ns; numbers float64 / int64 / bool arrays; strings lists; JointState also
    gives 'position.<joint>' etc. per joint (NaN where a message lacks the joint).
    """

    def __init__(self, topic, schema_name, log_time, publish_time, fields):
        self.topic = topic
        self.schema_name = schema_name
        self.log_time = log_time
        self.publish_time = publish_time
        self.fields = fields

    def __len__(self):
        return len(self.log_time)

    def __getitem__(self, key):
        return self.fields[key]

    def __contains__(self, key):
        return key in self.fields

    def keys(self):
        """Field names."""
        return self.fields.keys()

    def __repr__(self):
        return (f'TopicData({self.topic!r}, {self.schema_name!r}, {len(self)} messages, '
                f'fields={sorted(self.fields)})')


class Session:
    """A loaded session: ``topics`` (name -> TopicData), ``metadata``, ``parameters``."""

    def __init__(self, path, metadata, parameters, topics, finalized, warning):
        self.path = path
        self.metadata = metadata
        self.parameters = parameters
        self.topics = topics
        self.finalized = finalized
        self.warning = warning

    @property
    def session(self):
        """Return the ``stickslip_ros/session`` record."""
        return self.metadata.get(SESSION_RECORD, {})

    def __getitem__(self, topic):
        return self.topics[topic]

    def __contains__(self, topic):
        return topic in self.topics

    def __repr__(self):
        return f'Session({self.path!r}, topics={sorted(self.topics)})'


def _is_time(value):
    name = type(value).__name__
    return name in ('Time', 'Duration') and hasattr(value, 'sec') and hasattr(value, 'nanosec')


def _is_message(value):
    # rclpy message classes, or mcap_ros2's dynamic ones (SimpleNamespace with __slots__)
    return hasattr(value, 'get_fields_and_field_types') or (
        hasattr(type(value), '_full_text') and hasattr(type(value), '__slots__'))


def _slots(msg):
    if hasattr(msg, 'get_fields_and_field_types'):
        return list(msg.get_fields_and_field_types())
    return list(type(msg).__slots__)


def _plan(msg, key_prefix='', path_prefix=''):
    """List the leaves of a message type once: (key, 'time' or 'value', attribute path)."""
    leaves = []
    for name in _slots(msg):
        value = getattr(msg, name)
        key, path = key_prefix + name, path_prefix + name
        if _is_time(value):
            leaves.append((key, 'time', path))
        elif type(value).__name__ == 'Header' and hasattr(value, 'frame_id'):
            leaves.append((key_prefix + 'stamp', 'time', path + '.stamp'))
            leaves.append((key_prefix + 'frame_id', 'value', path + '.frame_id'))
        elif _is_message(value):
            leaves.extend(_plan(value, key + '.', path + '.'))
        else:
            leaves.append((key, 'value', path))
    return leaves


def _column(values):
    first = values[0]
    if isinstance(first, bool):
        return np.array(values, dtype=bool)
    if isinstance(first, int):
        return np.array(values, dtype=np.int64)
    if isinstance(first, float):
        return np.array(values, dtype=np.float64)
    if isinstance(first, np.ndarray) and all(v.shape == first.shape for v in values):
        return np.stack(values)
    if hasattr(first, 'tolist'):             # array.array (rclpy sequences), numpy arrays
        return [v.tolist() for v in values]
    if isinstance(first, (list, tuple)):
        return [list(v) for v in values]
    return list(values)


def _flatten(schema_name, messages):
    fields = {}
    if not messages:
        return fields
    for key, kind, path in _plan(messages[0]):
        values = list(map(operator.attrgetter(path), messages))
        if kind == 'time':
            fields[key] = (np.array([v.sec for v in values], dtype=np.int64) * _NS
                           + np.array([v.nanosec for v in values], dtype=np.int64))
        else:
            fields[key] = _column(values)
    if schema_name == 'sensor_msgs/msg/JointState':
        _per_joint(messages, fields)
    return fields


def _per_joint(messages, fields):
    joints = []
    for msg in messages:
        for name in msg.name:
            if name not in joints:
                joints.append(name)
    n, k = len(messages), len(joints)
    same_names = all(list(msg.name) == joints for msg in messages)
    for quantity in ('position', 'velocity', 'effort'):
        arrays = [getattr(msg, quantity) for msg in messages]
        if same_names and all(len(a) == k for a in arrays) and hasattr(arrays[0], 'tobytes'):
            # The usual case: one row per message, all of the same joints.
            table = np.frombuffer(b''.join(a.tobytes() for a in arrays),
                                  dtype=np.float64).reshape(n, k).copy()
        else:
            table = np.full((n, k), np.nan)
            for i, msg in enumerate(messages):
                for name, value in zip(msg.name, getattr(msg, quantity)):
                    table[i, joints.index(name)] = value
        fields[quantity] = table
        for j, name in enumerate(joints):
            fields[f'{quantity}.{name}'] = table[:, j]
    fields['name'] = joints


def load_session(path, topics=None, recover=False):
    """Load a session into numpy arrays per topic (see TopicData); metadata and parameters."""
    with SessionReader(path, recover=recover) as reader:
        raw = {}
        for m in reader.messages(topics=topics, raw=True):
            entry = raw.get(m.topic)
            if entry is None:
                entry = raw[m.topic] = (m.schema_name, [], [], [])
            entry[1].append(m.log_time)
            entry[2].append(m.publish_time)
            entry[3].append(m.message)
        schemas = {c.topic: c for c in reader.channels}
        out = {}
        try:
            for topic, (schema_name, log_times, publish_times, datas) in raw.items():
                fields = _fast_float64(schema_name, datas)
                if fields is None:
                    decode = _decoder_for(reader._schemas[reader._channels[
                        schemas[topic].id].schema_id])
                    fields = _flatten(schema_name, [decode(d) for d in datas])
                out[topic] = TopicData(topic, schema_name, np.array(log_times, dtype=np.int64),
                                       np.array(publish_times, dtype=np.int64), fields)
        except SessionError:
            raise
        except Exception as exc:  # noqa: B902 - undecodable CDR is a corrupt file
            raise SessionError(f'{reader.path}: corrupt message data: {_one_line(exc)}') from None
        for channel in reader.channels:            # topics with a channel but no messages
            if channel.topic not in out and (topics is None or channel.topic in topics):
                empty = np.zeros(0, dtype=np.int64)
                out[channel.topic] = TopicData(channel.topic, channel.schema_name, empty,
                                               empty.copy(), {})
        return Session(reader.path, reader.metadata, reader.parameters, out,
                       reader.finalized, reader.warning)


def _fast_float64(schema_name, datas):
    """All std_msgs/Float64 payloads at once with numpy (they are 12 bytes of plain CDR)."""
    if schema_name != 'std_msgs/msg/Float64':
        return None
    if not all(len(d) == 12 and d[:4] == _CDR_LE for d in datas):
        return None
    joined = b''.join(datas)
    values = np.frombuffer(joined, dtype=np.dtype([('h', 'V4'), ('data', '<f8')]))
    return {'data': values['data'].copy()}


def info(path, recover=False):
    """Return a text summary: topics, types, counts, duration, law, parameters, integrity."""
    with SessionReader(path, recover=recover) as reader:
        chunks = reader.verify()
        lines = [_row('file', reader.path), _row('size', f'{reader.size} bytes'),
                 _row('state', f'{"finalized" if reader.finalized else "NOT FINALIZED"} '
                               f'(profile {reader.profile}, {chunks} chunks, CRCs ok)')]
        if reader.warning:
            lines.append(_row('warning', reader.warning))
        session = reader.session
        first, last = reader.log_time_range
        if first is not None:
            start = datetime.datetime.fromtimestamp(first / _NS, datetime.timezone.utc)
            lines.append(_row('first message', f'{start.isoformat()} (log_time, wall clock)'))
        lines.append(_row('duration', f'{reader.duration_ns / _NS:.3f} s (log_time, wall clock)'))
        sim = _publish_time_span(reader)
        if sim is not None:
            lines.append(_row('simulation', f'{sim[0] / _NS:.6f} .. {sim[1] / _NS:.6f} s '
                                            '(publish_time)'))
        lines.append(_row('messages', reader.message_count))
        for key in ('package_version', 'start_time', 'law', 'rho', 'D_star'):
            if key in session:
                lines.append(_row(key, session[key]))
        others = {k: v for k, v in session.items()
                  if k not in ('package_version', 'start_time', 'law', 'rho', 'D_star',
                               'format_version')}
        for key in sorted(others):
            lines.append(_row(key, others[key]))
        channels = reader.channels
        lines.append(_row('topics', len(channels)))
        width = max([len(c.topic) for c in channels] + [5])
        for c in channels:
            lines.append(f'  {c.topic:<{width}}  {c.count:>9}  {c.schema_name}')
        parameters = reader.parameters
        if parameters:
            lines.append('parameters:')
            for name in sorted(parameters):
                lines.append(f'  {name} = {parameters[name]!r}')
        return '\n'.join(lines)


def _row(key, value):
    return f'{key + ":":<17}{value}'


def _publish_time_span(reader):
    if not reader.message_count:
        return None
    first = last = None
    for m in reader.messages(raw=True):
        first = m.publish_time if first is None else min(first, m.publish_time)
        last = m.publish_time if last is None else max(last, m.publish_time)
    return first, last


__all__ = [
    'ChannelInfo', 'DEFAULT_CHUNK_SIZE', 'MESSAGE_ENCODING', 'PARAMETERS_RECORD', 'PROFILE',
    'SCHEMA_ENCODING', 'SESSION_RECORD', 'Session', 'SessionError', 'SessionMessage',
    'SessionReader', 'SessionWarning', 'SessionWriter', 'TopicData', 'info', 'load_session',
    'message_class', 'message_definition', 'offered_qos_yaml', 'package_version',
    'parse_offered_qos', 'serialize',
    'type_hash', 'type_name', 'utc_now_iso',
]
