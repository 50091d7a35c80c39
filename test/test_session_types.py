"""What rosbag2 stores per topic: full message definitions, type hashes, offered QoS YAML."""

import json
import os

from mcap.reader import make_reader
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from session_files import written_session
from stickslip_ros.sessions import (message_definition, offered_qos_yaml, parse_offered_qos,
                                    SessionReader)
from stickslip_ros.sessions.ros_types import _share_directory
import yaml


@pytest.fixture(scope='module')
def session_file(tmp_path_factory):
    return written_session(tmp_path_factory)


def share(package):
    return _share_directory(package)


def msg_file(name):
    pkg, _, cls = name.split('/')
    with open(os.path.join(share(pkg), 'msg', cls + '.msg'), encoding='utf-8') as f:
        return f.read()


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
    assert parse_offered_qos(offered_qos_yaml(best_effort))['reliability'] == \
        'best_effort'
    assert parse_offered_qos('') is None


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
