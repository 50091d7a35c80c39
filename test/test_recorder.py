"""Recorder: never blocks or raises in the caller, counts drops, survives SIGKILL and errors."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

from geometry_msgs.msg import WrenchStamped
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from stickslip_ros.sessions import (load_session, mcap_io, SessionError, SessionReader,
                                    SessionWarning)
from stickslip_ros.sessions.recorder import Recorder
import yaml

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
T0 = 1_765_000_000_000_000_000


def tick(i):
    """Return a node tick's worth of messages."""
    js = JointState(name=['drive', 'mass'], position=[i * 1e-3, -i * 1e-3],
                    velocity=[1.0, 0.5], effort=[0.0, 0.25])
    ws = WrenchStamped()
    ws.wrench.force.x = i * 0.5
    return [('/rig/contact_force', Float64(data=float(i))), ('/rig/joint_states', js),
            ('/rig/contact_wrench', ws), ('/rig/phase', String(data=f'p{i % 3}'))]


def wait_for(predicate, timeout=20.0):
    """Poll until predicate() is true (generous timeout: the machine is shared)."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError('condition not reached in time')
        time.sleep(0.01)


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
    real_write = mcap_io.SessionWriter.write_serialized

    def stalled_write(self, *args, **kwargs):
        stall.wait()
        return real_write(self, *args, **kwargs)

    monkeypatch.setattr(mcap_io.SessionWriter, 'write_serialized', stalled_write)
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


def test_unwritable_path_gives_error_state_not_an_exception(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    rec = Recorder(blocker / 'sessions' / 'x.mcap')
    assert rec.state == 'error'
    assert str(blocker) in rec.last_error
    assert rec.record('/x', Float64(), T0, 0) is False
    assert rec.dropped == 1
    stats = rec.close()
    assert stats['state'] == 'error' and stats['written'] == 0


def test_full_disk_gives_error_state(tmp_path):
    if not os.path.exists('/dev/full'):
        pytest.skip('no /dev/full')
    rec = Recorder('/dev/full')
    assert rec.state == 'error'
    assert 'No space left on device' in rec.last_error
    assert rec.record('/x', Float64(), T0, 0) is False
    rec.close()


CHILD_PRELUDE = textwrap.dedent("""
    import json, os, sys, time
    sys.path.insert(0, {root!r})
    from std_msgs.msg import Float64
    from stickslip_ros.sessions.recorder import Recorder
    def out(**kw):
        print(json.dumps(kw), flush=True)
""")


def run_child(code, **kwargs):
    env = dict(os.environ, PYTHONPATH=REPO_ROOT)
    return subprocess.Popen([sys.executable, '-c', CHILD_PRELUDE.format(root=REPO_ROOT) + code],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            **kwargs)


def test_write_error_mid_recording_never_reaches_the_caller(tmp_path):
    """The file hits a size limit (EFBIG, as ENOSPC would) while recording."""
    path = tmp_path / 'limited.mcap'
    code = textwrap.dedent(f"""
        import resource, signal
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)     # get EFBIG instead of dying
        resource.setrlimit(resource.RLIMIT_FSIZE, (60000, 60000))
        rec = Recorder({str(path)!r}, {{'parameters': {{'law': 'II'}}}}, chunk_size=4096,
                       flush_interval=0.02)
        i = 0
        while rec.state == 'recording' and i < 2_000_000:
            rec.record('/x', Float64(data=float(i)), {T0} + i, i)
            i += 1
            if i % 1000 == 0:
                time.sleep(0.001)
        after = [rec.record('/x', Float64(data=-1.0), {T0}, 0) for _ in range(10)]
        out(stats=rec.close(), offered=i, after=after)
    """)
    child = run_child(code)
    stdout, stderr = child.communicate(timeout=120)
    assert child.returncode == 0, stderr
    report = json.loads(stdout.strip().splitlines()[-1])
    stats = report['stats']
    assert stats['state'] == 'error'
    assert 'File too large' in stats['last_error']
    assert report['after'] == [False] * 10
    # What reached the file before the error is still readable, in order.
    with pytest.warns(SessionWarning):
        session = load_session(path, recover=True)
    data = session['/x']['data']
    # (+1: the failing call may have completed its chunk before the index write failed.)
    assert 0 < len(data) <= stats['written'] + 1
    assert data.tolist() == [float(i) for i in range(len(data))]


def test_sigkill_mid_recording_keeps_every_completed_chunk(tmp_path):
    path = tmp_path / 'killed.mcap'
    code = textwrap.dedent(f"""
        rec = Recorder({str(path)!r}, {{'parameters': {{'law': 'II', 'mu': 5.0}}}},
                       chunk_size=16 * 1024, flush_interval=0.05)
        i = 0
        reported = False
        while True:                                   # a 1 kHz-like loop, killed from outside
            rec.record('/x', Float64(data=float(i)), time.time_ns(), i)
            i += 1
            if i % 10 == 0:
                time.sleep(0.001)
            if not reported and i >= 3000 and rec.flushed >= 3000:
                out(flushed=rec.flushed, recorded=i)
                reported = True
    """)
    child = run_child(code)
    line = child.stdout.readline()
    assert line, child.stderr.read()
    report = json.loads(line)
    time.sleep(0.2)                              # keep recording: killed mid-chunk
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    with pytest.raises(SessionError, match='not finalized'):
        SessionReader(path)
    with pytest.warns(SessionWarning, match='not finalized'):
        reader = SessionReader(path, recover=True)
    with reader:
        assert reader.parameters == {'law': 'II', 'mu': 5.0}
        publish = [m.publish_time for m in reader.messages(raw=True)]
        values = [m.message.data for m in reader.messages()]
    # Every message in a chunk that was complete when the child reported is there, in order.
    assert len(publish) >= report['flushed'] >= 3000
    assert publish == list(range(len(publish)))
    assert values == [float(i) for i in range(len(values))]


def test_time_based_flush_makes_recent_messages_readable(tmp_path):
    """A chunk far from full is still written within flush_interval."""
    path = tmp_path / 'slow.mcap'
    rec = Recorder(path, chunk_size=10 * 1024 * 1024, flush_interval=0.05)
    for i in range(20):
        rec.record('/x', Float64(data=float(i)), T0 + i, i)
    wait_for(lambda: rec.flushed == 20)
    copy = tmp_path / 'copy.mcap'
    copy.write_bytes(path.read_bytes())          # the file as a SIGKILL would leave it
    with pytest.warns(SessionWarning):
        assert load_session(copy, recover=True)['/x']['data'].tolist() == \
            [float(i) for i in range(20)]
    rec.close()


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
        while True:
            rec.record('/x', Float64(data=float(i)), time.time_ns(), i)
            i += 1
            if i == 500:
                out(started=True)
            if i % 10 == 0:
                time.sleep(0.001)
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
                                 mcap_io.serialize(Float64(data=4.0)), T0 + 1, 1)
    stats = rec.close()
    assert stats['written'] == 2
    with SessionReader(path) as reader:
        channels = {c.topic: c for c in reader.channels}
        assert yaml.safe_load(channels['/clock'].metadata['offered_qos_profiles'])[0][
            'reliability'] == 'best_effort'
        assert reader.metadata['stickslip_ros/parameter_change'] == {'law': 'IV'}
        assert [m.message.data for m in reader.messages(topics='/raw')] == [4.0]
