# Copyright 2025 stickslip_ros contributors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Re-simulation of a recording whose writer was killed (``resim --recover``).

A killed writer leaves the chunks it finished; the last of them may end inside a tick.  The
ticks whose messages are all in the file are compared, the cut-off end is reported as such
(and is no failure); a chunk lost inside the file, or a message missing from a tick before the
end, still fails.  Killed files are made two ways: a rig process recording, SIGKILLed; and a
finished recording copied one message per chunk, cut after every message in turn (what a
SIGKILL right after that chunk leaves).  The expected counts come from mcap's own reader on
the whole file: which messages are kept, and which ticks they complete.
"""

import os
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import Vector3
from mcap.reader import make_reader
import pytest
from session_files import chunk_indexes, rewrite_session
from std_msgs.msg import String
from std_srvs.srv import Trigger
from stickslip_ros.rig.events import event_records
from stickslip_ros.sessions import SessionError, SessionReader
from stickslip_ros.sessions.resim import resimulate
from stickslip_ros.studies.cli import main as stickslip

IMPULSE = '/rig/disturbance/impulse'
NOT_TICKS = (IMPULSE, '/diagnostics')
DEADLINE_S = 60.0          # hang guard only


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """Record a lockstep session with impulses and a reset; return its path."""
    import rclpy
    from rclpy.context import Context
    from rig_harness import Harness
    path = tmp_path_factory.mktemp('killed') / 'whole.mcap'
    context = Context()
    rclpy.init(context=context)
    try:
        rig = Harness(context, units='dimensionless', record=True, record_path=str(path))
        rig.step(3)
        for k, steps in enumerate((3, 2, 3)):
            rig.pub_impulse.publish(Vector3(x=0.0, y=0.1 * (k + 1)))
            rig.spin_until(lambda: len(rig.events_of('disturbance', type='impulse')) > k,
                           what='an impulse applied')
            rig.step(steps)
        assert rig.call(rig.srv_reset, Trigger.Request()).success
        rig.step(2)
        rig.pub_impulse.publish(Vector3(x=0.0, y=-0.2))
        rig.spin_until(lambda: len(rig.events_of('disturbance', type='impulse')) > 3,
                       what='the last impulse applied')
        rig.step(3)
        rig.destroy()
    finally:
        context.try_shutdown()
    assert resimulate(path).ok
    return path


def file_order(path):
    """Return (topic, log_time, publish_time) of every message, in file order (mcap's reader)."""
    with open(path, 'rb') as f:
        return [(c.topic, m.log_time, m.publish_time)
                for _, c, m in make_reader(f).iter_messages(log_time_order=False)]


def expected_after_cut(rows, kept):
    """
    Return what a cut after the first ``kept`` messages leaves, worked out from the rows.

    A tick is the run of its output messages (one log_time and publish_time); an input message
    belongs to the tick whose outputs follow it.  Returns (whole ticks, cut-off tick's messages
    or None, input messages kept, of them in the cut-off end).
    """
    ticks = {}
    for topic, log, pub in rows:
        if topic not in NOT_TICKS:
            ticks[log, pub] = ticks.get((log, pub), 0) + 1
    in_file = {}
    for topic, log, pub in rows[:kept]:
        if topic not in NOT_TICKS:
            in_file[log, pub] = in_file.get((log, pub), 0) + 1
    whole = sum(1 for key, n in in_file.items() if n == ticks[key])
    partial = [n for key, n in in_file.items() if n < ticks[key]]
    inputs = cut_inputs = 0
    for i, (topic, _, _) in enumerate(rows[:kept]):
        if topic != IMPULSE:
            continue
        inputs += 1
        tick = next((log, pub) for t, log, pub in rows[i:] if t not in NOT_TICKS)
        cut_inputs += in_file.get(tick, 0) < ticks[tick]
    return whole, (partial[0] if partial else None), inputs, cut_inputs


def one_message_per_chunk(source, target):
    """Copy a session one message per chunk; return the file size after each message."""
    ends = []

    def flush(writer):
        writer.flush()
        ends.append(writer.bytes_written)
    rewrite_session(source, target, after=flush)
    return ends


def test_a_cut_after_any_message_compares_the_whole_ticks(recording, tmp_path):
    source = tmp_path / 'per_message.mcap'
    ends = one_message_per_chunk(recording, source)
    rows = file_order(source)
    assert len(rows) == len(ends)
    data = source.read_bytes()
    cut = tmp_path / 'cut.mcap'
    seen = set()
    for kept in range(1, len(rows) + 1):
        cut.write_bytes(data[:ends[kept - 1]])
        whole, partial, inputs, cut_inputs = expected_after_cut(rows, kept)
        report = resimulate(cut, recover=True)
        # (a file without a whole tick has nothing to compare: not OK)
        assert report.ok == (whole > 0), f'cut after {kept} messages:\n{report}'
        assert report.samples == whole, kept
        assert report.cut_off.ticks == (partial is not None), kept
        assert report.cut_off.messages == (partial or 0), kept
        assert report.inputs_recorded == inputs, kept
        assert report.cut_off.inputs == cut_inputs, kept
        assert report.inputs_matched == inputs - cut_inputs, kept
        seen.add((partial is not None, cut_inputs > 0))
    # A cut inside a tick and between two ticks; an input whose tick is cut off, too.
    assert {(True, False), (False, False), (True, True)} <= seen


def test_a_chunk_lost_inside_a_killed_file_fails(recording, tmp_path):
    source = tmp_path / 'per_message.mcap'
    ends = one_message_per_chunk(recording, source)
    data = bytearray(source.read_bytes()[:ends[-10]])
    middle = [c for c in chunk_indexes(source) if c.chunk_start_offset < len(data) // 2][-1]
    data[middle.chunk_start_offset + middle.chunk_length - 5] ^= 0x5A
    damaged = tmp_path / 'damaged.mcap'
    damaged.write_bytes(bytes(data))
    report = resimulate(damaged, recover=True)
    assert not report.ok
    assert any(f'chunk at offset {middle.chunk_start_offset}' in note
               and 'not in the file' in note for note in report.notes), str(report)


def test_a_message_missing_before_the_end_fails(recording, tmp_path):
    rows = file_order(recording)
    # a joint_states message of a tick in the middle
    middle = [i for i, row in enumerate(rows) if row[0] == '/rig/joint_states'][len(rows) // 30]
    gone = tmp_path / 'gone.mcap'
    count = []

    def drop(m):
        count.append(m)
        return None if len(count) == middle + 1 else m.message
    ends = []

    def flush(writer):
        writer.flush()
        ends.append(writer.bytes_written)
    rewrite_session(recording, gone, drop, after=flush)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(gone.read_bytes()[:ends[-5]])
    report = resimulate(cut, recover=True)
    assert not report.ok
    # (one message fewer in the file than the re-simulation made: counted as extra)
    assert report.topics['/rig/joint_states'].extra == 1, str(report)


def test_a_killed_rig_recording_resimulates(tmp_path, rclpy_context, capsys):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    path = tmp_path / 'killed.mcap'
    log = tmp_path / 'rig.log'
    with open(log, 'w') as out:
        rig = subprocess.Popen(
            [sys.executable, '-m', 'stickslip_ros.ros.rig_main', '--ros-args', '-p',
             'record:=true', '-p', f'record_path:={path}', '-p', 'foxglove_port:=0'],
            stdout=out, stderr=subprocess.STDOUT)
    node = rclpy.create_node('killer', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    applied = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(String, '/rig/events', lambda m: applied.extend(
        e for e in event_records(m.data) if e.get('type') == 'impulse'),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    publisher = node.create_publisher(Vector3, IMPULSE, qos)

    def spin_until(condition, what):
        end = time.monotonic() + DEADLINE_S
        while not condition():
            assert rig.poll() is None, log.read_text()
            if time.monotonic() > end:
                raise AssertionError(f'timed out waiting for {what}')
            executor.spin_once(timeout_sec=0.05)

    def chunks():
        try:
            with SessionReader(path, recover=True, warn=False) as reader:
                return reader.chunk_count
        except (FileNotFoundError, SessionError):   # not there yet, or only its first bytes
            return 0
    try:
        spin_until(lambda: publisher.get_subscription_count() > 0, 'the rig subscribing')
        spin_until(lambda: chunks() >= 1, 'a first chunk in the file')
        for k in range(5):
            publisher.publish(Vector3(x=0.0, y=0.01 * (k + 1)))
            spin_until(lambda: len(applied) > k, f'impulse {k} applied')
        written = chunks()
        spin_until(lambda: chunks() >= written + 2, 'two more chunks')
    finally:
        os.kill(rig.pid, signal.SIGKILL)
        rig.wait(timeout=DEADLINE_S)
        executor.shutdown()
        node.destroy_node()
    report = resimulate(path, recover=True)
    assert report.ok, str(report)
    assert report.cut_off is not None and report.cut_off.ticks in (0, 1)
    assert report.inputs_matched == 5 and report.samples > 100
    assert stickslip(['resim', '--recover', str(path)]) == 0
    out, err = capsys.readouterr()
    assert 'cut off at the end (the file was not finished)' in out and 'result: OK' in out
    assert err == ''
    # Without --recover the unfinished file is refused in one line.
    assert stickslip(['resim', str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'not finalized' in err and '--recover' in err
