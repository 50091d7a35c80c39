"""load_session() and info(): numpy arrays per topic, and the text summary."""

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from session_files import PARAMETERS, T0, written_session
from stickslip_ros.sessions import info, load_session, SessionWriter


@pytest.fixture(scope='module')
def session_file(tmp_path_factory):
    return written_session(tmp_path_factory)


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
    assert session.parameters == PARAMETERS.as_dict()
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
