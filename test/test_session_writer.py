"""SessionWriter: the records it writes, channels, metadata, its chunks."""

import json
import os

from mcap.reader import make_reader
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from session_files import PARAMETERS, T0, written_session
from std_msgs.msg import Float64
from stickslip_ros.core import Parameters
from stickslip_ros.sessions import load_session, serialize, SessionReader, SessionWriter
from stickslip_ros.sessions.writer import package_version
import yaml


@pytest.fixture(scope='module')
def session_file(tmp_path_factory):
    return written_session(tmp_path_factory)


def test_metadata_records_carry_parameters_law_version_start_time(session_file):
    path, _ = session_file
    with open(path, 'rb') as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    params = PARAMETERS
    stored = records['stickslip_ros/parameters']
    assert set(stored) == set(params.as_dict())
    assert Parameters.from_dict({k: json.loads(v) for k, v in stored.items()}) == params
    session = records['stickslip_ros/session']
    assert session['law'] == 'IV'
    assert json.loads(session['rho']) == params.rho
    assert json.loads(session['D_star']) == params.D_star
    assert session['package_version'] == package_version() != 'unknown'
    import datetime
    start = datetime.datetime.fromisoformat(session['start_time'])
    assert start.utcoffset() == datetime.timedelta(0)
    assert session['source'] == 'test'
    assert records['rosbag2'] == {'ROS_DISTRO': os.environ.get('ROS_DISTRO', 'jazzy')}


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


def test_chunk_count_is_the_chunks_in_the_file(tmp_path):
    path = str(tmp_path / 'chunks.mcap')
    with SessionWriter(path, chunk_size=4096) as writer:
        for i in range(10):             # 10 records of 43 bytes: the first chunk is not full
            writer.write('/x', Float64(data=float(i)), T0 + i, i)
        assert writer.chunk_count == 0
        writer.flush()
        assert writer.chunk_count == 1
        for i in range(10, 2000):
            writer.write('/x', Float64(data=float(i)), T0 + i, i)
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert writer.chunk_count == summary.statistics.chunk_count == len(summary.chunk_indexes)
    assert writer.chunk_count > 10
