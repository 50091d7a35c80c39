"""
A chunk read through the summary's chunk index: each kind of damage gives its own one line.

The chunk's fields are located from the MCAP specification's layout of a Chunk record
(opcode, length, message_start_time, message_end_time, uncompressed_size, uncompressed_crc,
compression, records) and mcap's own reader of the intact file (chunk index, message index),
never from this package's reader.
"""

import io

from mcap.records import MessageIndex
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer as PlainMcapWriter
import pytest
from session_files import assert_one_line, chunk_indexes, T0, write_session
from std_msgs.msg import Float64
from stickslip_ros.sessions import (load_session, serialize, SessionError, SessionReader,
                                    SessionWarning)

HINT = 'the intact chunks can be read with recover=True (CLI: --recover)'
SIZE_FIELD = 9 + 8 + 8             # uncompressed_size: after the record head and two times
COMPRESSION_NAME = 9 + 8 + 8 + 8 + 4 + 4     # the compression string's first byte


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    """Return (bytes, chunk index) of a finalized zstd session of several chunks."""
    path = tmp_path_factory.mktemp('chunks') / 'source.mcap'
    write_session(str(path), n=60, chunk_size=6 * 1024)
    chunks = chunk_indexes(path)
    assert len(chunks) >= 3 and chunks[1].compression == 'zstd'
    return path.read_bytes(), chunks


def damaged_file(path, data: bytes, at: int, new: bytes):
    """Write ``data`` to ``path`` with ``new`` over its bytes from ``at``; return the path."""
    damaged = bytearray(data)
    damaged[at:at + len(new)] = new
    path.write_bytes(bytes(damaged))
    return path


def load_error(path) -> str:
    """Return the one line load_session refuses ``path`` with."""
    with pytest.raises(SessionError) as error:
        load_session(path)
    return assert_one_line(error, path)


def test_a_damaged_uncompressed_size_names_both_sizes(tmp_path, session):
    data, chunks = session
    chunk = chunks[1]
    path = damaged_file(tmp_path / 'size.mcap', data, chunk.chunk_start_offset + SIZE_FIELD,
                        (chunk.uncompressed_size + 1).to_bytes(8, 'little'))
    assert load_error(path) == (
        f'{path}: chunk at offset {chunk.chunk_start_offset} is corrupt: decompressed to '
        f'{chunk.uncompressed_size} bytes, expected {chunk.uncompressed_size + 1}; {HINT}')
    with pytest.warns(SessionWarning):
        reader = SessionReader(path, recover=True)
    with reader:
        assert [s.offset for s in reader.skipped] == [chunk.chunk_start_offset]


def test_an_unknown_compression_is_a_damaged_chunk_head(tmp_path, session):
    data, chunks = session
    chunk = chunks[1]
    path = damaged_file(tmp_path / 'name.mcap', data,
                        chunk.chunk_start_offset + COMPRESSION_NAME, b'x')     # 'xstd'
    assert load_error(path) == (
        f'{path}: chunk at offset {chunk.chunk_start_offset} is corrupt: chunk record head is '
        f"damaged (compression 'xstd' is none MCAP names); {HINT}")


def test_a_record_that_overruns_its_chunk_is_named_by_its_position(tmp_path):
    """A file without CRCs (another writer's), so only the records themselves can tell."""
    buffer = io.BytesIO()
    writer = PlainMcapWriter(buffer, chunk_size=1024, compression=CompressionType.NONE,
                             enable_crcs=False)
    writer.start('ros2', 'test')
    schema = writer.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data\n')
    channel = writer.register_channel('/x', 'cdr', schema)
    for i in range(100):
        writer.add_message(channel, T0 + i, serialize(Float64(data=float(i))), i)
    writer.finish()
    data = buffer.getvalue()
    path = tmp_path / 'plain.mcap'
    path.write_bytes(data)
    chunk = chunk_indexes(path)[0]
    indexes = []
    for record in StreamReader(io.BytesIO(data)).records:
        if isinstance(record, MessageIndex):
            indexes.append(record)
    last = max(offset for _, offset in indexes[0].records)    # in the chunk's records
    head = 9 + 8 + 8 + 8 + 4 + 4 + 0 + 8                      # compression '' (none)
    at = chunk.chunk_start_offset + head + last + 1           # the message's length, low byte
    damaged_file(path, data, at, bytes([data[at] + 64]))
    text = load_error(path)
    assert text.startswith(f'{path}: chunk at offset {chunk.chunk_start_offset} is corrupt: '
                           f'record at byte {last} is damaged or cut off')
    assert text.endswith(HINT)
