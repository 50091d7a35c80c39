"""SessionReader: round trips, the file as other tools read it, errors that name the problem."""

import random

from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.serialization import deserialize_message
from session_files import (assert_one_line, chunk_indexes, PARAMETERS, write_foreign,
                           write_session, written_session)
from std_msgs.msg import String
from stickslip_ros.sessions import (info, load_session, SessionError, SessionReader,
                                    SessionWarning, type_name)


@pytest.fixture(scope='module')
def session_file(tmp_path_factory):
    return written_session(tmp_path_factory)


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_round_trip_every_message_equal(tmp_path, compression):
    path = str(tmp_path / 's.mcap')
    written = write_session(path, n=120, compression=compression)
    with SessionReader(path) as reader:
        assert reader.finalized
        read = list(reader.messages())
    assert len(read) == len(written)
    for got, (topic, msg, log_ns, pub_ns) in zip(read, written):
        assert got.topic == topic
        assert got.schema_name == type_name(msg)
        assert type(got.message) is type(msg)
        assert got.message == msg
        assert (got.log_time, got.publish_time) == (log_ns, pub_ns)


def test_topic_selection_and_raw_bytes(session_file):
    path, written = session_file
    with SessionReader(path) as reader:
        raw = list(reader.messages(topics=['/rig/phase'], raw=True))
    expected = [m for t, m, _, _ in written if t == '/rig/phase']
    assert [deserialize_message(r.message, String) for r in raw] == expected


def test_mcap_reader_with_crc_validation_and_mcap_ros2_decoder(session_file):
    path, written = session_file
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
        summary = reader.get_summary()
    assert len(decoded) == len(written)
    for d, (topic, msg, log_ns, pub_ns) in zip(decoded, written):
        assert d.channel.topic == topic
        assert d.channel.message_encoding == 'cdr'
        assert d.schema.encoding == 'ros2msg'
        assert d.schema.name == type_name(msg)
        assert (d.message.log_time, d.message.publish_time) == (log_ns, pub_ns)
        if topic == '/rig/contact_force':
            assert d.decoded_message.data == msg.data
        elif topic == '/rig/joint_states':
            assert list(d.decoded_message.position) == list(msg.position)
            assert d.decoded_message.header.frame_id == 'rig'
        elif topic == '/rig/contact_wrench':
            assert d.decoded_message.wrench.force.x == msg.wrench.force.x
        elif topic == '/diagnostics':
            assert d.decoded_message.status[0].values[0].value == msg.status[0].values[0].value
    assert summary.statistics.message_count == len(written)
    assert summary.statistics.chunk_count > 1
    # The linear reader validates the chunk CRCs and the data section CRC as well.
    with open(path, 'rb') as f:
        assert sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages(
            log_time_order=False)) == len(written)


def test_random_binary_is_not_mcap(tmp_path):
    path = tmp_path / 'noise.mcap'
    path.write_bytes(random.Random(1).randbytes(5000))
    with pytest.raises(SessionError) as error:
        load_session(path)
    assert 'not an MCAP file' in assert_one_line(error, path)


def test_empty_and_missing_files(tmp_path):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    with pytest.raises(SessionError) as error:
        SessionReader(empty)
    assert 'empty' in assert_one_line(error, empty)
    with pytest.raises(SessionError) as error:
        info(tmp_path / 'missing.mcap')
    assert 'cannot open' in assert_one_line(error, tmp_path / 'missing.mcap')


def test_json_profile_mcap_is_foreign(tmp_path):
    path = tmp_path / 'json.mcap'
    write_foreign(path, profile='')
    with pytest.raises(SessionError) as error:
        load_session(path)
    text = assert_one_line(error, path)
    assert 'profile' in text and 'foreign' in text


def test_ros2_profile_with_json_channel_is_foreign(tmp_path):
    path = tmp_path / 'mixed.mcap'
    write_foreign(path, profile='ros2', messages=0)
    with pytest.raises(SessionError) as error:
        SessionReader(path)
    assert "'/points'" in assert_one_line(error, path)


def test_truncated_file_is_refused_then_recovered(tmp_path, session_file):
    source, written = session_file
    data = open(source, 'rb').read()
    path = tmp_path / 'cut.mcap'
    path.write_bytes(data[:len(data) * 2 // 3])
    with pytest.raises(SessionError) as error:
        load_session(path)
    text = assert_one_line(error, path)
    assert 'not finalized' in text and 'recover=True' in text
    with pytest.warns(SessionWarning, match='not finalized'):
        reader = SessionReader(path, recover=True)
    with reader:
        got = list(reader.messages())
        assert not reader.finalized and 'not finalized' in reader.warning
        assert reader.parameters == PARAMETERS.as_dict()
    # A prefix of the session, cut at a chunk boundary: nothing invented, nothing reordered.
    assert 0 < len(got) < len(written)
    for g, (topic, msg, log_ns, pub_ns) in zip(got, written):
        assert (g.topic, g.message, g.log_time, g.publish_time) == (topic, msg, log_ns, pub_ns)


def test_file_cut_inside_the_header_is_an_error_even_with_recover(tmp_path, session_file):
    source, _ = session_file
    path = tmp_path / 'stub.mcap'
    path.write_bytes(open(source, 'rb').read()[:20])
    with pytest.raises(SessionError) as error:
        SessionReader(path, recover=True)
    assert 'header' in assert_one_line(error, path)


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_flipped_bytes_in_a_chunk_are_detected(tmp_path, compression):
    path = tmp_path / f'flip_{compression}.mcap'
    write_session(str(path), n=60, compression=compression)
    chunk = chunk_indexes(path)[0]
    data = bytearray(path.read_bytes())
    # Chunk record: opcode, length, start/end time, size, crc, compression string, data.
    middle = chunk.chunk_start_offset + chunk.chunk_length - chunk.compressed_size // 2
    for k in range(4):
        data[middle + k] ^= 0x5A
    path.write_bytes(bytes(data))
    with pytest.raises(SessionError) as error:
        load_session(path)
    text = assert_one_line(error, path)
    assert 'corrupt' in text
    if compression == 'none':
        assert 'crc' in text.lower()
    with pytest.raises(SessionError):
        info(path)


def test_flipped_byte_in_the_summary_is_detected(tmp_path, session_file):
    source, _ = session_file
    data = bytearray(open(source, 'rb').read())
    data[-60] ^= 0xFF            # inside the summary section, before the footer
    path = tmp_path / 'summary.mcap'
    path.write_bytes(bytes(data))
    with pytest.raises(SessionError) as error:
        SessionReader(path)
    assert 'CRC' in assert_one_line(error, path)
