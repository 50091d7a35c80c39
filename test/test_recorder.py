"""Recorder, caller side: never blocks or raises, keeps order, counts drops, closes once."""

import json
import os
import signal
import textwrap
import threading

from geometry_msgs.msg import WrenchStamped
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from recorder_child import run_child, T0
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from stickslip_ros.sessions import load_session, serialize, SessionReader, SessionWriter
from stickslip_ros.sessions.recorder import Recorder
import yaml


def tick(i):
    """Return a node tick's worth of messages."""
    js = JointState(name=['drive', 'mass'], position=[i * 1e-3, -i * 1e-3],
                    velocity=[1.0, 0.5], effort=[0.0, 0.25])
    ws = WrenchStamped()
    ws.wrench.force.x = i * 0.5
    return [('/rig/contact_force', Float64(data=float(i))), ('/rig/joint_states', js),
            ('/rig/contact_wrench', ws), ('/rig/phase', String(data=f'p{i % 3}'))]


@pytest.mark.parametrize('serialize_in', ['caller', 'writer'])
def test_records_every_message_in_order(tmp_path, serialize_in):
    path = tmp_path / 'sub' / 'dir' / 'rec.mcap'          # parents are created
    rec = Recorder(path, {'parameters': {'law': 'III', 'v': 0.5}}, serialize_in=serialize_in,
                   queue_size=100000)
    assert rec.state == 'recording'
    offered = []
    for i in range(500):
        for topic, msg in tick(i):
            assert rec.record(topic, msg, T0 + i * 1000, i * 1000)
            offered.append((topic, msg, T0 + i * 1000, i * 1000))
    stats = rec.close()
    assert stats['state'] == 'idle' and stats['last_error'] is None
    assert stats['written'] == stats['flushed'] == len(offered) and stats['dropped'] == 0
    assert stats['bytes'] == os.path.getsize(path)
    with SessionReader(path) as reader:
        assert reader.finalized
        got = [(m.topic, m.message, m.log_time, m.publish_time) for m in reader.messages()]
        assert reader.parameters == {'law': 'III', 'v': 0.5}
    assert got == offered


def test_caller_may_reuse_its_message_objects(tmp_path):
    rec = Recorder(tmp_path / 'reuse.mcap')
    msg = Float64()
    for i in range(100):
        msg.data = float(i)           # the node's usual pattern: one message object, mutated
        rec.record('/x', msg, T0 + i, i)
    rec.close()
    assert load_session(tmp_path / 'reuse.mcap')['/x']['data'].tolist() == \
        [float(i) for i in range(100)]


def test_full_queue_drops_and_counts_while_the_writer_is_stalled(tmp_path, monkeypatch):
    """A disk that hangs: record() keeps returning at once, drops beyond the bound are counted."""
    stall = threading.Event()
    real_write = SessionWriter.write_serialized

    def stalled_write(self, *args, **kwargs):
        stall.wait()
        return real_write(self, *args, **kwargs)

    monkeypatch.setattr(SessionWriter, 'write_serialized', stalled_write)
    rec = Recorder(tmp_path / 'stall.mcap', queue_size=50)
    results = [rec.record('/x', Float64(data=float(i)), T0 + i, i) for i in range(400)]
    # The writer holds at most one message while stalled; the queue holds queue_size.
    assert results.count(True) <= 51
    assert rec.dropped == results.count(False) >= 349
    assert rec.state == 'recording'
    stall.set()
    stats = rec.close()
    assert stats['written'] == results.count(True)
    assert stats['written'] + stats['dropped'] == 400
    kept = [float(i) for i, ok in enumerate(results) if ok]
    assert load_session(tmp_path / 'stall.mcap')['/x']['data'].tolist() == kept


def test_close_is_idempotent_and_record_after_close_is_ignored(tmp_path):
    rec = Recorder(tmp_path / 'c.mcap')
    rec.record('/x', Float64(data=1.0), T0, 0)
    first = rec.close()
    assert rec.close() == first
    assert rec.record('/x', Float64(data=2.0), T0 + 1, 1) is False
    assert rec.stats()['dropped'] == 0 and rec.stats()['written'] == 1
    with Recorder(tmp_path / 'd.mcap') as other:
        other.record('/x', Float64(data=1.0), T0, 0)
    assert other.state == 'idle'
    assert SessionReader(tmp_path / 'd.mcap').finalized


def test_close_from_a_signal_handler_finalizes(tmp_path):
    """The node's SIGTERM path: a handler that calls close() while the loop is recording."""
    path = tmp_path / 'term.mcap'
    code = textwrap.dedent(f"""
        import signal
        rec = Recorder({str(path)!r})
        def on_term(signum, frame):
            out(stats=rec.close())
            sys.exit(0)
        signal.signal(signal.SIGTERM, on_term)
        i = 0
        end = time.monotonic() + 300                  # a hang guard: signalled long before
        while time.monotonic() < end:                 # a 1 kHz-like loop, signalled from outside
            rec.record('/x', Float64(data=float(i)), time.time_ns(), i)
            i += 1
            if i == 500:
                out(started=True)
            if i % 10 == 0:
                time.sleep(0.001)
        out(error='timed out waiting for SIGTERM')
    """)
    child = run_child(code)
    assert json.loads(child.stdout.readline()) == {'started': True}
    child.send_signal(signal.SIGTERM)
    stdout, stderr = child.communicate(timeout=60)
    assert child.returncode == 0, stderr
    stats = json.loads(stdout.strip().splitlines()[-1])['stats']
    assert stats['state'] == 'idle'
    with SessionReader(path) as reader:
        assert reader.finalized
        assert reader.message_count == stats['written'] >= 500


def test_declared_channels_serialized_input_and_metadata(tmp_path):
    path = tmp_path / 'decl.mcap'
    rec = Recorder(path)
    rec.add_channel('/clock', Clock, qos=QoSProfile(depth=1,
                                                    reliability=ReliabilityPolicy.BEST_EFFORT))
    rec.add_metadata('stickslip_ros/parameter_change', {'law': 'IV'})
    assert rec.record('/clock', Clock(), T0, 0)
    assert rec.record_serialized('/raw', 'std_msgs/msg/Float64',
                                 serialize(Float64(data=4.0)), T0 + 1, 1)
    stats = rec.close()
    assert stats['written'] == 2
    with SessionReader(path) as reader:
        channels = {c.topic: c for c in reader.channels}
        assert yaml.safe_load(channels['/clock'].metadata['offered_qos_profiles'])[0][
            'reliability'] == 'best_effort'
        assert reader.metadata['stickslip_ros/parameter_change'] == {'law': 'IV'}
        assert [m.message.data for m in reader.messages(topics='/raw')] == [4.0]
