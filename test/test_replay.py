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
The ``replay`` executable (stickslip_ros.ros.replay).

The pacing is checked on a fake clock (deadlines exact, no drift, no sleep at --rate max).
Over real DDS the replay runs as its own process (``python -m stickslip_ros.ros.replay``, what
``ros2 run`` starts) and a subscriber node on the test's Context receives: every message,
byte for byte, in order per topic; --topics, --prefix and --clock change what is published.
The timing error over DDS is measured (printed here, and by bench/bench_replay.py), not
asserted: no timing assertions in tests.
"""

import collections
import itertools
import os
import signal
import subprocess
import sys
import threading
import time

from builtin_interfaces.msg import Time
from mcap.reader import make_reader
from mcap.writer import Writer
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, String

from stickslip_ros.ros.replay import main, make_parser, Player, qos_from_offer
from stickslip_ros.sessions import (log_time_order, REORDER_WINDOW_NS, SessionReader,
                                    SessionWriter)

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
T0 = 1_765_000_000_000_000_000      # a wall time (ns) for log_time
TICK_NS = 20_000_000                # 50 Hz ticks in the test session
BOGUS_CLOCK_S = 999                 # what the recorded /clock carries, to tell it apart
TIMEOUT = 30.0
# The replay waits for its reliable subscribers to acknowledge what it published before it
# exits; Fast DDS asks them at its writers' heartbeat, every 3 s by default.  The replay
# processes of these tests get a heartbeat of 50 ms (their own Fast DDS profile): the same
# exchange, sooner.
QUICK_HEARTBEAT_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <publisher profile_name="quick_heartbeat" is_default_profile="true">
    <times><heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod></times>
  </publisher>
</profiles>
"""


class Message:
    """A SessionMessage stand-in for the pure tests."""

    def __init__(self, log_time, name=''):
        self.log_time = log_time
        self.name = name


# ------------------------------------------------------------------------ pacing, fake clock

class FakeClock:
    """A steady clock that only moves when slept on (by ``overshoot_ns`` more than asked)."""

    def __init__(self, overshoot_ns=0):
        self.now = 5_000_000_000
        self.overshoot_ns = overshoot_ns
        self.sleeps = 0

    def clock(self):
        return self.now

    def sleep(self, seconds):
        self.sleeps += 1
        self.now += round(seconds * 1e9) + self.overshoot_ns


def play(messages, clock, **options):
    sent = []
    player = Player(clock=clock.clock, sleep=clock.sleep, **options)
    stats = player.play(messages, lambda m: sent.append((clock.now, m)), messages[0].log_time)
    return sent, stats


def test_player_publishes_on_absolute_deadlines():
    logs = [0, 1_000_000, 1_000_000, 7_500_000, 400_000_000, 400_000_001]
    messages = [Message(T0 + t) for t in logs]
    clock = FakeClock()
    start = clock.now
    sent, stats = play(messages, clock, rate=2.0)
    assert [m for _, m in sent] == messages
    assert [t - start for t, _ in sent] == [round(t / 2.0) for t in logs]
    assert stats.published == len(logs) and stats.max_late_ns == 0


def test_player_lateness_does_not_accumulate():
    # Every sleep wakes 300 us late: each message is that late, never more.
    messages = [Message(T0 + k * 10_000_000) for k in range(200)]
    clock = FakeClock(overshoot_ns=300_000)
    start = clock.now
    sent, stats = play(messages, clock, rate=1.0)
    lateness = [t - start - k * 10_000_000 for k, (t, _) in enumerate(sent)]
    assert max(lateness) == 300_000 == stats.max_late_ns
    assert lateness[-1] <= 300_000


def test_player_at_max_rate_never_sleeps_and_start_skips():
    messages = [Message(T0 + k * 3_600_000_000_000) for k in range(10)]   # an hour apart
    clock = FakeClock()
    sent, stats = play(messages, clock, rate=None, start_ns=2 * 3_600_000_000_000)
    assert clock.sleeps == 0 and [m for _, m in sent] == messages[2:]
    # With a start offset the timing counts from that instant.
    clock = FakeClock()
    start = clock.now
    sent, _ = play(messages[:3], clock, rate=1000.0, start_ns=3_600_000_000_000 // 2)
    assert [t - start for t, _ in sent] == [1_800_000_000, 5_400_000_000]


def test_player_stops_when_told():
    messages = [Message(T0 + k * 1_000_000_000) for k in range(10)]
    clock = FakeClock()
    calls = itertools.count()
    sent, stats = play(messages, clock, rate=1.0, ok=lambda: next(calls) < 8)
    assert stats.stopped and 0 < len(sent) < 10


def test_messages_come_in_log_time_order_file_order_among_equals():
    # The node records an input at the tick that applied it, stamped with its receipt time.
    logs = [0, 10, 10, 5, 20, 30, 30, 25, 40]
    messages = [Message(t, name=i) for i, t in enumerate(logs)]
    out = list(log_time_order(messages))
    assert [m.log_time for m in out] == sorted(logs)
    assert [m.name for m in out if m.log_time in (10, 30)] == [1, 2, 5, 6]
    # Beyond the window a late message comes out at once (it is not held forever).
    w = REORDER_WINDOW_NS
    late = [Message(0), Message(3 * w), Message(5 * w), Message(1)]
    assert [m.log_time for m in log_time_order(late)] == [0, 3 * w, 1, 5 * w]


def test_qos_follows_the_recorded_offer():
    from rclpy.qos import DurabilityPolicy
    qos = qos_from_offer({'reliability': 'best_effort', 'durability': 'transient_local'})
    assert qos.reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    qos = qos_from_offer({'reliability': 1, 'durability': 2})       # older bags: integers
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert qos.durability == DurabilityPolicy.VOLATILE
    assert qos_from_offer(None).reliability == ReliabilityPolicy.RELIABLE


def test_rate_option():
    parser = make_parser()
    assert parser.parse_args(['f', '--rate', 'max']).rate is None
    assert parser.parse_args(['f', '--rate', '0']).rate is None
    assert parser.parse_args(['f', '--rate', '2.5']).rate == 2.5
    with pytest.raises(SystemExit):
        parser.parse_args(['f', '--rate', '-1'])


# --------------------------------------------------------------------------- session files

def write_test_session(path, ticks=60, tick_ns=TICK_NS, bogus_clock=True):
    """
    Write a session of ``ticks`` ticks: /rig/xi1, /rig/phase, /clock, sometimes /rig/events.

    log_time (wall) and publish_time (simulation) differ: simulation runs at 1/2 real time.
    """
    with SessionWriter(path, {'parameters': {'law': 'II'}}) as writer:
        writer.add_channel('/rig/xi1', Float64)
        writer.add_channel('/rig/phase', String, qos='- history: unknown\n  depth: 0\n'
                           '  reliability: best_effort\n  durability: volatile')
        for k in range(ticks):
            log, sim = T0 + k * tick_ns, k * tick_ns // 2
            writer.write('/rig/xi1', Float64(data=0.5 * k), log, sim)
            writer.write('/rig/phase', String(data=f'phase {k}'), log, sim)
            if k % 10 == 3:
                writer.write('/rig/events', String(data=f'{{"k": {k}}}'), log, sim)
            sec = BOGUS_CLOCK_S if bogus_clock else sim // 1_000_000_000
            writer.write('/clock', Clock(clock=Time(sec=sec, nanosec=k)), log, sim)
    return path


@pytest.fixture
def session(tmp_path):
    return write_test_session(tmp_path / 'session.mcap')


def recorded(path):
    """(topic -> list of CDR bytes, topic -> list of publish_time) in file order."""
    data, stamps = collections.defaultdict(list), collections.defaultdict(list)
    with SessionReader(path) as reader:
        for m in reader.messages(raw=True):
            data[m.topic].append(bytes(m.message))
            stamps[m.topic].append(m.publish_time)
    return data, stamps


def decoded(topic, datas):
    """Deserialize the CDR payloads of a topic of TOPICS."""
    return [deserialize_message(d, TOPICS[topic]) for d in datas]


class Subscriber:
    """A node on the test's Context that keeps every message it receives (raw), timed."""

    def __init__(self, context, topics, env=None):
        import rclpy
        self.env = env
        self.node = rclpy.create_node('replay_test_subscriber', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.received = collections.defaultdict(list)    # topic -> [(monotonic ns, bytes)]
        self.topics = list(topics)
        self.offered = {}                                 # topic -> the publisher's QoS
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        best_effort = QoSProfile(depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT)
        for topic, msg_type in topics.items():
            self.node.create_subscription(
                msg_type, topic, lambda data, t=topic: self.received[t].append(
                    (time.monotonic_ns(), data)),
                best_effort if topic.endswith('phase') else qos, raw=True)

    def run_replay(self, *args, until=None):
        """Run the replay process, spin until it ends (and ``until()`` holds); return it."""
        proc = subprocess.Popen(
            [sys.executable, '-m', 'stickslip_ros.ros.replay', *map(str, args),
             '--wait-for-subscribers', '15'],
            cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env=self.env)
        end = time.monotonic() + TIMEOUT
        try:
            while proc.poll() is None or (until is not None and not until()):
                assert time.monotonic() < end, 'timed out waiting for the replay to finish'
                self.executor.spin_once(timeout_sec=0.01)
                for topic in self.topics:
                    if topic not in self.offered:
                        for info in self.node.get_publishers_info_by_topic(topic):
                            self.offered[topic] = info.qos_profile
        finally:
            if proc.poll() is None:
                proc.kill()
        proc.output = proc.stdout.read()
        proc.stdout.close()
        return proc

    def destroy(self):
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope='module')
def replay_env(tmp_path_factory):
    """Return the environment of the replay processes: this one's, a quick heartbeat."""
    profile = tmp_path_factory.mktemp('fastdds') / 'quick_heartbeat.xml'
    profile.write_text(QUICK_HEARTBEAT_PROFILE)
    return dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))


@pytest.fixture
def make_subscriber(rclpy_context, replay_env):
    made = []

    def make(topics):
        made.append(Subscriber(rclpy_context, topics, replay_env))
        return made[-1]
    yield make
    for subscriber in made:
        subscriber.destroy()


TOPICS = {'/rig/xi1': Float64, '/rig/phase': String, '/rig/events': String, '/clock': Clock}


# ----------------------------------------------------------------------------- over DDS

def test_replay_republishes_every_message_in_order(session, make_subscriber):
    # Every message of a reliable topic arrives, in order.  /rig/phase was recorded best
    # effort and is replayed so: what arrives of it is recorded messages, in their order.
    data, _ = recorded(session)
    reliable = [t for t in data if t != '/rig/phase']
    subscriber = make_subscriber(TOPICS)
    proc = subscriber.run_replay(session, until=lambda: all(
        len(subscriber.received[t]) >= len(data[t]) for t in reliable)
        and {'/rig/phase', '/rig/xi1'} <= set(subscriber.offered))
    assert proc.returncode == 0, proc.output
    for topic in reliable:
        # Compared decoded: DDS pads the CDR payload to 4 bytes on the way.
        assert decoded(topic, [d for _, d in subscriber.received[topic]]) == decoded(
            topic, data[topic]), topic
    phases = decoded('/rig/phase', [d for _, d in subscriber.received['/rig/phase']])
    recorded_phases = decoded('/rig/phase', data['/rig/phase'])
    positions = [recorded_phases.index(m) for m in phases]     # each one a recorded one
    assert positions == sorted(set(positions)), 'phase messages out of order or repeated'
    # Each topic offered with its recorded QoS (/rig/phase was recorded best effort).
    assert subscriber.offered['/rig/phase'].reliability == ReliabilityPolicy.BEST_EFFORT
    assert subscriber.offered['/rig/xi1'].reliability == ReliabilityPolicy.RELIABLE
    # Measured, not asserted: arrival relative to the first against the recorded spacing.
    arrivals = [t for t, _ in subscriber.received['/rig/xi1']]
    errors = [(t - arrivals[0]) - k * TICK_NS for k, t in enumerate(arrivals)]
    print(f'replay timing error over DDS, /rig/xi1: max |e| = '
          f'{max(map(abs, errors)) / 1e6:.2f} ms over {len(errors)} messages')


def test_replay_at_max_rate_does_not_wait_for_the_recorded_times(tmp_path, make_subscriber):
    # An hour of recording in 40 ticks: at rate 1 this would take an hour.
    path = write_test_session(tmp_path / 'hour.mcap', ticks=40, tick_ns=90_000_000_000)
    data, _ = recorded(path)
    subscriber = make_subscriber({'/rig/xi1': Float64})
    proc = subscriber.run_replay(path, '--rate', 'max', '--topics', '/rig/xi1',
                                 until=lambda: len(subscriber.received['/rig/xi1']) >= 40)
    assert proc.returncode == 0, proc.output
    assert decoded('/rig/xi1', [d for _, d in subscriber.received['/rig/xi1']]) == decoded(
        '/rig/xi1', data['/rig/xi1'])


def test_topics_and_prefix_select_what_is_published(session, make_subscriber):
    data, _ = recorded(session)
    topics = dict(TOPICS)
    topics.update({'/replay' + t: msg_type for t, msg_type in TOPICS.items()})
    subscriber = make_subscriber(topics)
    wanted = ('/replay/rig/xi1', '/replay/rig/events')
    proc = subscriber.run_replay(
        session, '--rate', 'max', '--topics', '/rig/xi1', '/rig/events', '--prefix', '/replay',
        until=lambda: (len(subscriber.received['/replay/rig/events']) >= len(data['/rig/events'])
                       and len(subscriber.received['/replay/rig/xi1']) >= len(data['/rig/xi1'])))
    assert proc.returncode == 0, proc.output
    assert set(subscriber.received) == set(wanted)
    assert decoded('/rig/xi1', [d for _, d in subscriber.received['/replay/rig/xi1']]) == \
        decoded('/rig/xi1', data['/rig/xi1'])


def test_clock_is_the_recorded_simulation_time(session, make_subscriber):
    _, stamps = recorded(session)
    subscriber = make_subscriber({'/clock': Clock, '/rig/xi1': Float64})
    expected = stamps['/rig/xi1']            # one distinct publish time per tick
    proc = subscriber.run_replay(session, '--rate', '4', '--topics', '/rig/xi1', '--clock',
                                 until=lambda: len(subscriber.received['/clock']) >= len(
                                     expected))
    assert proc.returncode == 0, proc.output
    clocks = [deserialize_message(d, Clock).clock for _, d in subscriber.received['/clock']]
    assert [c.sec * 1_000_000_000 + c.nanosec for c in clocks] == expected
    assert all(c.sec != BOGUS_CLOCK_S for c in clocks)     # not the recorded /clock


@pytest.mark.parametrize('signal_number', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_a_looping_replay_cleanly(session, signal_number):
    env = dict(os.environ, RCUTILS_LOGGING_BUFFERED_STREAM='0')   # each log line at once
    proc = subprocess.Popen(
        [sys.executable, '-m', 'stickslip_ros.ros.replay', str(session), '--loop', '--rate', '5'],
        cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    watchdog = threading.Timer(TIMEOUT, proc.kill)      # never hang on a silent process
    watchdog.start()
    try:
        lines = []
        for line in proc.stdout:        # a pass ends with its log line
            lines.append(line)
            if 'pass 2' in line:
                break
        proc.send_signal(signal_number)
        out, _ = proc.communicate(timeout=TIMEOUT)
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
    out = ''.join(lines) + out
    assert proc.returncode == 0, out
    assert 'Traceback' not in out and 'pass 1' in out


# --------------------------------------------------------------------------- bad files

def one_line_error(capsys, argv):
    code = main(['replay', *map(str, argv)])
    err = capsys.readouterr().err.strip()
    return code, err


def test_missing_empty_and_non_mcap_files(tmp_path, capsys):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    text = tmp_path / 'notes.mcap'
    text.write_text('not a recording\n' * 10)
    for path, why in ((tmp_path / 'missing.mcap', 'cannot open'), (empty, 'empty'),
                      (text, 'not an MCAP file')):
        code, err = one_line_error(capsys, [path])
        assert code == 2 and len(err.splitlines()) == 1, err
        assert why in err and str(path) in err and 'Traceback' not in err


def test_a_foreign_mcap_file(tmp_path, capsys):
    path = tmp_path / 'foreign.mcap'
    with open(path, 'wb') as f:
        writer = Writer(f)
        writer.start(profile='', library='someone else')
        schema = writer.register_schema('Point', 'jsonschema', b'{}')
        channel = writer.register_channel('/points', 'json', schema)
        writer.add_message(channel, 1, b'{"x": 1}', 1)
        writer.finish()
    code, err = one_line_error(capsys, [path])
    assert code == 2 and len(err.splitlines()) == 1 and 'foreign' in err, err


def test_a_truncated_file_needs_recover(session, tmp_path, capsys):
    data = session.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) * 2 // 3])
    code, err = one_line_error(capsys, [cut])
    assert code == 2 and len(err.splitlines()) == 1
    assert 'not finalized' in err and '--recover' in err
    # With --recover the complete chunks are played (nobody listens: it just runs).
    proc = subprocess.run(
        [sys.executable, '-m', 'stickslip_ros.ros.replay', str(cut), '--recover', '--rate', 'max'],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stderr
    assert 'not finalized' in proc.stderr and 'Traceback' not in proc.stderr


def test_a_corrupt_chunk_is_one_line_and_exit_2(tmp_path):
    path = write_test_session(tmp_path / 'big.mcap', ticks=3000)
    with SessionReader(path) as reader:
        assert reader.chunk_count >= 2
    with open(path, 'rb') as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    data = bytearray(path.read_bytes())
    inside = chunks[1].chunk_start_offset + chunks[1].chunk_length // 2   # the second chunk
    data[inside:inside + 64] = bytes(64)
    path.write_bytes(bytes(data))
    proc = subprocess.run(
        [sys.executable, '-m', 'stickslip_ros.ros.replay', str(path), '--rate', 'max'],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if 'error' in line]
    assert len(errors) == 1 and 'corrupt' in errors[0], proc.stderr
    assert 'Traceback' not in proc.stderr


def test_an_unknown_topic_is_refused(session, capsys):
    code, err = one_line_error(capsys, [session, '--topics', '/rig/nothing'])
    assert code == 2 and '/rig/nothing' in err and len(err.splitlines()) == 1


def test_resim_flag_prints_the_report(tmp_path, capsys):
    from stickslip_ros.sessions.batch_session import write_session
    from stickslip_ros.core import simulate, Stop
    from stickslip_ros.core import Parameters
    path = tmp_path / 'batch.mcap'
    write_session(path, simulate(Parameters.paper(law='II'), 60.0, dt=0.5,
                                 disturbances=[Stop(tau=20.0)]))
    assert main(['replay', str(path), '--resim']) == 0
    out = capsys.readouterr().out
    assert 'result: OK' in out and '1 stop' in out
