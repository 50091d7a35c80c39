"""Session files: rosbag2's MCAP form, round trips, and errors that name the problem."""

import json
import math
import os
import random

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3, WrenchStamped
from hypothesis import given, settings, strategies as st
from mcap.reader import make_reader, NonSeekingReader
from mcap.writer import Writer as PlainMcapWriter
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, String
from stickslip_ros.core import Parameters
from stickslip_ros.sessions import (info, load_session, mcap_io, message_definition,
                                    offered_qos_yaml, serialize, service_definitions,
                                    SessionError, SessionReader, SessionWarning, SessionWriter)
import yaml

T0 = 1_765_000_000_000_000_000      # a wall-clock epoch in ns


def share(package):
    return mcap_io._share_directory(package)


def msg_file(name):
    pkg, _, cls = name.split('/')
    with open(os.path.join(share(pkg), 'msg', cls + '.msg'), encoding='utf-8') as f:
        return f.read()


def stamp(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def sample_messages(i, rng):
    """One message of each type the package records, with values varying by i."""
    js = JointState(name=['drive', 'mass'], position=[rng.uniform(-5, 5), rng.uniform(-5, 5)],
                    velocity=[rng.gauss(0, 1), rng.gauss(0, 1)], effort=[0.0, rng.random()])
    js.header.stamp = stamp(i * 1_000_000)
    js.header.frame_id = 'rig'
    ws = WrenchStamped()
    ws.header.stamp = stamp(i * 1_000_000)
    ws.wrench.force = Vector3(x=rng.gauss(0, 1), y=0.0, z=-1.0)
    ws.wrench.torque = Vector3(x=0.0, y=rng.random(), z=0.0)
    diag = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.WARN if i % 3 else DiagnosticStatus.OK, name='rig: integrator',
        message=f'tick {i}', hardware_id='virtual',
        values=[KeyValue(key='ticks', value=str(i)), KeyValue(key='law', value='II')])])
    diag.header.stamp = stamp(i)
    return [
        ('/rig/contact_force', Float64(data=rng.uniform(-2, 2))),
        ('/rig/joint_states', js),
        ('/rig/contact_wrench', ws),
        ('/rig/phase', String(data=rng.choice(['stick', 'slip_forward', 'slip_backward']))),
        ('/clock', Clock(clock=stamp(i * 1_000_000))),
        ('/rig/drive_cmd', Vector3(x=rng.random(), y=float(i), z=-0.5)),
        ('/rig/stop', Empty()),
        ('/diagnostics', diag),
    ]


def write_session(path, n=300, compression='zstd', chunk_size=8 * 1024, parameters=None):
    """Write n rounds of every message type; return the list of (topic, msg, log, pub)."""
    rng = random.Random(7)
    written = []
    params = (parameters if parameters is not None
              else Parameters.paper(law='IV').replace(u=0.1).as_dict())
    with SessionWriter(path, {'parameters': params, 'source': 'test'},
                       compression=compression, chunk_size=chunk_size) as writer:
        for i in range(n):
            for topic, msg in sample_messages(i, rng):
                log_ns, pub_ns = T0 + i * 1_000_000 + rng.randrange(1000), i * 250_000
                writer.write(topic, msg, log_ns, pub_ns)
                written.append((topic, msg, log_ns, pub_ns))
    return written


@pytest.fixture(scope='module')
def session_file(tmp_path_factory):
    path = str(tmp_path_factory.mktemp('sessions') / 'session.mcap')
    return path, write_session(path)


# -- round trip --------------------------------------------------------------------------------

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
        assert got.schema_name == mcap_io.type_name(msg)
        assert type(got.message) is type(msg)
        assert got.message == msg
        assert (got.log_time, got.publish_time) == (log_ns, pub_ns)


def test_topic_selection_and_raw_bytes(session_file):
    path, written = session_file
    with SessionReader(path) as reader:
        raw = list(reader.messages(topics=['/rig/phase'], raw=True))
    expected = [m for t, m, _, _ in written if t == '/rig/phase']
    assert [deserialize_message(r.message, String) for r in raw] == expected


def test_messages_from_a_start_time_skip_the_chunks_before_it(session_file, monkeypatch):
    path, written = session_file
    start = written[len(written) // 2][2]
    chunks = []
    chunk_data = mcap_io._chunk_data
    monkeypatch.setattr(mcap_io, '_chunk_data', lambda c: chunks.append(c) or chunk_data(c))
    with SessionReader(path) as reader:
        got = [(m.topic, m.log_time) for m in reader.messages(start_time=start)]
        every_chunk = reader.chunk_count
    assert got == [(t, log) for t, _, log, _ in written if log >= start]
    assert 0 < len(chunks) < 0.6 * every_chunk


# -- the file as other tools see it --------------------------------------------------------------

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
        assert d.schema.name == mcap_io.type_name(msg)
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


def test_metadata_records_carry_parameters_law_version_start_time(session_file):
    path, _ = session_file
    with open(path, 'rb') as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    params = Parameters.paper(law='IV').replace(u=0.1)
    stored = records['stickslip_ros/parameters']
    assert set(stored) == set(params.as_dict())
    assert Parameters.from_dict({k: json.loads(v) for k, v in stored.items()}) == params
    session = records['stickslip_ros/session']
    assert session['law'] == 'IV'
    assert json.loads(session['rho']) == params.rho
    assert json.loads(session['D_star']) == params.D_star
    assert session['package_version'] == mcap_io.package_version() != 'unknown'
    import datetime
    start = datetime.datetime.fromisoformat(session['start_time'])
    assert start.utcoffset() == datetime.timedelta(0)
    assert session['source'] == 'test'
    assert records['rosbag2'] == {'ROS_DISTRO': os.environ.get('ROS_DISTRO', 'jazzy')}


def test_channel_metadata_qos_and_type_hash(session_file):
    path, _ = session_file
    with open(path, 'rb') as f:
        channels = make_reader(f).get_summary().channels.values()
    schema_of = {}
    with SessionReader(path) as reader:
        schema_of = reader.topics
    for channel in channels:
        profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert profiles[0]['reliability'] == 'reliable'
        assert profiles[0]['durability'] == 'volatile'
        name = schema_of[channel.topic]
        pkg, _, cls = name.split('/')
        with open(os.path.join(share(pkg), 'msg', cls + '.json'), encoding='utf-8') as f:
            hashes = {h['type_name']: h['hash_string'] for h in json.load(f)['type_hashes']}
        assert channel.metadata['topic_type_hash'] == hashes[name]
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')


def test_offered_qos_yaml_has_rosbag2_jazzy_form():
    text = offered_qos_yaml()
    assert not text.endswith('\n')
    (profile,) = yaml.safe_load(text)
    assert list(profile) == ['history', 'depth', 'reliability', 'durability', 'deadline',
                             'lifespan', 'liveliness', 'liveliness_lease_duration',
                             'avoid_ros_namespace_conventions']
    assert profile['history'] == 'unknown' and profile['depth'] == 0
    assert profile['liveliness'] == 'automatic'
    infinite = {'sec': 9223372036, 'nsec': 854775807}     # RMW_DURATION_INFINITE
    assert profile['deadline'] == profile['lifespan'] == infinite
    assert profile['avoid_ros_namespace_conventions'] is False
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert yaml.safe_load(offered_qos_yaml(best_effort))[0]['reliability'] == 'best_effort'
    assert mcap_io.parse_offered_qos(offered_qos_yaml(best_effort))['reliability'] == \
        'best_effort'
    assert mcap_io.parse_offered_qos('') is None


def test_add_channel_with_qos_is_stored(tmp_path):
    path = str(tmp_path / 'qos.mcap')
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    with SessionWriter(path) as writer:
        writer.add_channel('/clock', Clock, qos=best_effort)
        writer.write('/clock', Clock(), T0, 0)
    with SessionReader(path) as reader:
        (channel,) = reader.channels
    assert channel.count == 1
    assert yaml.safe_load(channel.metadata['offered_qos_profiles'])[0]['reliability'] == \
        'best_effort'


@pytest.mark.parametrize('name, dependencies', [
    # rosbag2: dependencies from a std::set (byte order), appended depth first, each once.
    ('sensor_msgs/msg/JointState', ['std_msgs/Header', 'builtin_interfaces/Time']),
    ('geometry_msgs/msg/WrenchStamped', ['geometry_msgs/Wrench', 'geometry_msgs/Vector3',
                                         'std_msgs/Header', 'builtin_interfaces/Time']),
    ('diagnostic_msgs/msg/DiagnosticArray', ['diagnostic_msgs/DiagnosticStatus',
                                             'diagnostic_msgs/KeyValue', 'std_msgs/Header',
                                             'builtin_interfaces/Time']),
    ('rosgraph_msgs/msg/Clock', ['builtin_interfaces/Time']),
    ('std_msgs/msg/Float64', []),
    ('std_msgs/msg/Empty', []),
])
def test_schema_is_rosbag2_full_definition_text(name, dependencies):
    expected = msg_file(name)
    for dep in dependencies:
        pkg, cls = dep.split('/')
        expected += '\n' + '=' * 80 + '\n' + f'MSG: {dep}\n' + msg_file(f'{pkg}/msg/{cls}')
    assert message_definition(name) == expected


def srv_file(name):
    pkg, _, cls = name.split('/')
    with open(os.path.join(share(pkg), 'srv', cls + '.srv'), encoding='utf-8') as f:
        return f.read()


@pytest.mark.parametrize('name, request_deps, response_deps', [
    ('std_srvs/srv/SetBool', [], []),
    ('std_srvs/srv/Trigger', [], []),
    ('rcl_interfaces/srv/SetParameters', ['rcl_interfaces/Parameter',
                                          'rcl_interfaces/ParameterValue'],
     ['rcl_interfaces/SetParametersResult']),
])
def test_service_definitions_are_the_halves_of_the_srv_file(name, request_deps, response_deps):
    import importlib
    pkg, _, cls = name.split('/')
    srv = getattr(importlib.import_module(f'{pkg}.srv'), cls)
    halves = srv_file(name).split('---\n')
    expected = []
    for text, deps in zip(halves, (request_deps, response_deps)):
        for dep in deps:
            dep_pkg, dep_cls = dep.split('/')
            text += '\n' + '=' * 80 + '\n' + f'MSG: {dep}\n' + msg_file(f'{dep_pkg}/msg/{dep_cls}')
        expected.append(text)
    assert service_definitions(srv) == (name, *expected)


# -- CDR ---------------------------------------------------------------------------------------

@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_float64_fast_path_is_the_rclpy_serialization(value):
    msg = Float64(data=value)
    assert serialize(msg) == serialize_message(msg)
    back = deserialize_message(serialize(msg), Float64).data
    assert back == value or (math.isnan(back) and math.isnan(value))


# -- numpy access and info ------------------------------------------------------------------------

def test_load_session_arrays_per_topic(session_file):
    path, written = session_file
    session = load_session(path)
    by_topic = {}
    for topic, msg, log_ns, pub_ns in written:
        by_topic.setdefault(topic, []).append((msg, log_ns, pub_ns))
    assert set(session.topics) == set(by_topic)
    for topic, rows in by_topic.items():
        data = session[topic]
        assert len(data) == len(rows)
        assert data.log_time.dtype == np.int64
        assert list(data.log_time) == [r[1] for r in rows]
        assert list(data.publish_time) == [r[2] for r in rows]
    msgs = [r[0] for r in by_topic['/rig/contact_force']]
    assert np.array_equal(session['/rig/contact_force']['data'], [m.data for m in msgs])
    joints = session['/rig/joint_states']
    msgs = [r[0] for r in by_topic['/rig/joint_states']]
    assert joints['name'] == ['drive', 'mass']
    assert np.array_equal(joints['position.mass'], [m.position[1] for m in msgs])
    assert np.array_equal(joints['velocity'][:, 0], [m.velocity[0] for m in msgs])
    assert np.array_equal(joints['effort.mass'], [m.effort[1] for m in msgs])
    assert list(joints['stamp']) == [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                                     for m in msgs]
    wrench = session['/rig/contact_wrench']
    msgs = [r[0] for r in by_topic['/rig/contact_wrench']]
    assert np.array_equal(wrench['wrench.force.x'], [m.wrench.force.x for m in msgs])
    assert np.array_equal(wrench['wrench.torque.y'], [m.wrench.torque.y for m in msgs])
    assert session['/rig/phase']['data'] == [r[0].data for r in by_topic['/rig/phase']]
    assert np.array_equal(session['/rig/drive_cmd']['y'],
                          [r[0].y for r in by_topic['/rig/drive_cmd']])
    assert list(session['/clock']['clock']) == [
        r[0].clock.sec * 10**9 + r[0].clock.nanosec for r in by_topic['/clock']]
    assert len(session['/rig/stop']) == len(by_topic['/rig/stop'])
    assert session.parameters == Parameters.paper(law='IV').replace(u=0.1).as_dict()
    assert session.session['law'] == 'IV'


def test_info_names_topics_counts_law_parameters(session_file):
    path, written = session_file
    text = info(path)
    counts = {}
    for topic, *_ in written:
        counts[topic] = counts.get(topic, 0) + 1
    lines = text.splitlines()
    for topic, count in counts.items():
        row = next(line for line in lines if line.split()[:1] == [topic])
        assert row.split()[1] == str(count)
    assert any(line.startswith('law:') and line.split()[1] == 'IV' for line in lines)
    assert 'u = 0.1' in text and 'finalized' in text
    assert f'messages:        {len(written)}' in text


# -- errors --------------------------------------------------------------------------------------

def assert_one_line(error, path):
    text = str(error.value)
    assert '\n' not in text
    assert text.startswith(str(path))
    return text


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
    with open(path, 'wb') as f:
        writer = PlainMcapWriter(f)
        writer.start(profile='', library='test')
        schema = writer.register_schema('Point', 'jsonschema', b'{"type": "object"}')
        channel = writer.register_channel('/points', 'json', schema)
        writer.add_message(channel, T0, b'{"x": 1}', T0)
        writer.finish()
    with pytest.raises(SessionError) as error:
        load_session(path)
    text = assert_one_line(error, path)
    assert 'profile' in text and 'foreign' in text


def test_ros2_profile_with_json_channel_is_foreign(tmp_path):
    path = tmp_path / 'mixed.mcap'
    with open(path, 'wb') as f:
        writer = PlainMcapWriter(f)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema('Point', 'jsonschema', b'{}')
        writer.register_channel('/points', 'json', schema)
        writer.finish()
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
        assert reader.parameters == Parameters.paper(law='IV').replace(u=0.1).as_dict()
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


def first_chunk(path):
    with open(path, 'rb') as f:
        return make_reader(f).get_summary().chunk_indexes[0]


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_flipped_bytes_in_a_chunk_are_detected(tmp_path, compression):
    path = tmp_path / f'flip_{compression}.mcap'
    write_session(str(path), n=60, compression=compression)
    chunk = first_chunk(path)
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


def test_writer_metadata_without_parameters_and_extra_records(tmp_path):
    path = str(tmp_path / 'plain.mcap')
    with SessionWriter(path, {'note': 'no parameters', 'rate_hz': 1000}) as writer:
        writer.write('/x', Float64(data=1.0), T0, 0)
        writer.add_metadata('stickslip_ros/parameter_change', {'tau': 12.5, 'law': 'III'})
        writer.write('/x', Float64(data=2.0), T0 + 1, 1)
    with SessionReader(path) as reader:
        assert reader.parameters is None
        assert reader.session['note'] == 'no parameters'
        assert json.loads(reader.session['rate_hz']) == 1000
        assert reader.metadata['stickslip_ros/parameter_change'] == {'tau': '12.5',
                                                                     'law': 'III'}
        assert [m.message.data for m in reader.messages()] == [1.0, 2.0]


def test_write_serialized_needs_a_channel(tmp_path):
    with SessionWriter(str(tmp_path / 'w.mcap')) as writer:
        with pytest.raises(KeyError):
            writer.write_serialized('/x', serialize(Float64()), T0, 0)
        writer.write_serialized('/x', serialize(Float64(data=3.0)), T0, 0, msg_type=Float64)
    assert load_session(tmp_path / 'w.mcap')['/x']['data'].tolist() == [3.0]


def test_packed_chunk_builder_writes_the_bytes_of_mcaps_own():
    import io
    rng = random.Random(3)
    outputs = []
    for packed in (False, True):
        rng.seed(3)
        buffer = io.BytesIO()
        writer = PlainMcapWriter(buffer, chunk_size=2000)
        if packed:
            mcap_io._pack_chunks(writer)
            assert type(writer._Writer__chunk_builder) is mcap_io._PackedChunkBuilder
        writer.start('ros2', 'test')
        schema = writer.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data\n')
        channels = [writer.register_channel(f'/c{k}', 'cdr', schema) for k in range(3)]
        for i in range(500):
            # log times out of order now and then, sequence numbers, varying payload sizes
            writer.add_message(rng.choice(channels), T0 + i * 1000 - rng.randrange(3000),
                               rng.randbytes(rng.randrange(1, 40)), i, sequence=i % 7)
        writer.finish()
        outputs.append(buffer.getvalue())
    assert outputs[0] == outputs[1]


def test_joint_states_with_changing_joints_fill_nan(tmp_path):
    path = str(tmp_path / 'joints.mcap')
    with SessionWriter(path) as writer:
        writer.write('/j', JointState(name=['drive'], position=[1.0], velocity=[2.0],
                                      effort=[3.0]), T0, 0)
        writer.write('/j', JointState(name=['mass', 'drive'], position=[4.0, 5.0],
                                      velocity=[6.0, 7.0], effort=[]), T0 + 1, 1)
    joints = load_session(path)['/j']
    assert joints['name'] == ['drive', 'mass']
    np.testing.assert_array_equal(joints['position'], [[1.0, np.nan], [5.0, 4.0]])
    assert joints['velocity.mass'][1] == 6.0
    assert np.isnan(joints['effort']).tolist() == [[False, True], [True, True]]
