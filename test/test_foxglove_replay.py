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
``replay --foxglove`` (stickslip_ros.ros.foxglove_replay): a session played from Foxglove.

A real WebSocket client (test/foxglove_client.py) plays, pauses and seeks; what it receives
is compared with the file, byte for byte.  The playback position is checked on a fake clock.
"""

import json
import signal
import subprocess
import sys
import time

from foxglove.websocket import PlaybackCommand, PlaybackStatus
from foxglove_client import FoxgloveClient, PAUSE, PLAY
import pytest
from session_files import chunk_indexes
from std_msgs.msg import Float64, String

from stickslip_ros.ros.foxglove_replay import Playback, SessionServer
from stickslip_ros.sessions import serialize, SessionReader, SessionWriter

T0 = 1_765_000_000_000_000_000      # wall time (ns) of the recording's first message
TICK_NS = 20_000_000
TICKS = 50
TIMEOUT = 15.0


def write_session(path, ticks=TICKS):
    """Write /rig/xi1 every tick and an event on /rig/events every 10 ticks."""
    with SessionWriter(path, {'parameters': {'law': 'II'}, 'node': '/rig'},
                       chunk_size=1024) as writer:
        writer.add_channel('/rig/xi1', Float64)
        writer.add_channel('/rig/events', String)
        for k in range(ticks):
            log, sim = T0 + k * TICK_NS, k * TICK_NS // 2
            writer.write('/rig/xi1', Float64(data=0.5 * k), log, sim)
            if k % 10 == 3:
                writer.write('/rig/events', String(data=json.dumps({'kind': 'stick', 'k': k})),
                             log, sim)
    return path


def recorded(path, topic):
    with SessionReader(path) as reader:
        return [(m.log_time, bytes(m.message))
                for m in reader.messages(topics=[topic], raw=True)]


def wait(predicate, what):
    end = time.monotonic() + TIMEOUT
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(0.01)


@pytest.fixture
def served(tmp_path):
    path = write_session(tmp_path / 'session.mcap')
    reader = SessionReader(path)
    server = SessionServer(reader, '127.0.0.1', 0, lambda level, text: None, speed=5.0)
    client = FoxgloveClient(server.port)
    wait(lambda: client.server_infos and len(client.channels) == 3, 'the advertisements')
    yield path, server, client
    client.close()
    server.close()
    reader.close()


class Request:
    """A PlaybackControlRequest stand-in for the pure tests."""

    def __init__(self, command, speed=1.0, seek=None):
        self.playback_command, self.playback_speed = command, speed
        self.seek_time, self.request_id = seek, 'r'


def test_the_position_follows_the_clock_while_playing():
    now = [0]
    playback = Playback(100, 10_000, 100, speed=2.0, clock=lambda: now[0])
    assert playback.take_seek() == 100 and playback.take_seek() is None
    now[0] = 500
    assert playback.position() == 100          # paused
    playback.control(Request(PlaybackCommand.Play, speed=2.0))
    now[0] = 1500
    assert playback.position() == 2100
    state = playback.control(Request(PlaybackCommand.Pause, speed=2.0, seek=4000))
    assert (state.status, state.current_time, state.did_seek) == (PlaybackStatus.Paused,
                                                                  4000, True)
    assert playback.take_seek() == 4000
    now[0] = 9000
    assert playback.position() == 4000
    playback.control(Request(PlaybackCommand.Play, speed=1.0, seek=99_999))    # clamped
    assert playback.take_seek() == 10_000
    playback.end()
    state = playback.control(Request(PlaybackCommand.Play))     # at the end: from the start
    assert (state.status, state.did_seek, playback.take_seek()) == (PlaybackStatus.Playing,
                                                                    True, 100)


def test_play_pause_and_seek_from_foxglove(served):
    path, server, client = served
    info = client.server_infos[0]
    assert 'playbackControl' in info['capabilities'] and 'time' in info['capabilities']
    assert info['dataStartTime'] == {'sec': T0 // 10**9, 'nsec': T0 % 10**9}
    channels = {c['topic']: c for c in client.channels.values()}
    with SessionReader(path) as reader:
        assert channels['/rig/xi1']['schema'] == reader.schema_text('/rig/xi1')
    assert channels['/rig/events_log']['schemaName'] == 'foxglove.Log'
    client.subscribe()
    xi1 = recorded(path, '/rig/xi1')
    client.playback(PLAY, speed=5.0, request_id='play')
    wait(lambda: len(client.messages.get('/rig/xi1', ())) >= 10, 'ten ticks')
    client.playback(PAUSE, speed=5.0, request_id='pause')
    wait(lambda: any(s[4] == 'pause' for s in client.playback_states), 'the pause')
    paused = next(s for s in client.playback_states if s[4] == 'pause')
    assert paused[0] == PlaybackStatus.Paused.value
    got = client.messages['/rig/xi1']
    assert got == xi1[:len(got)]                    # the recorded bytes, in order
    assert paused[1] >= got[-1][0]
    # Seek back into the recording and play to its end.
    seek = T0 + 30 * TICK_NS + TICK_NS // 2
    mark = len(got)
    client.playback(PLAY, speed=5.0, seek=seek, request_id='seek')
    wait(lambda: any(s[0] == PlaybackStatus.Ended.value for s in client.playback_states),
         'the end')
    sought = next(s for s in client.playback_states if s[4] == 'seek')
    assert sought[1:4] == (seek, 5.0, True)
    assert client.messages['/rig/xi1'][mark:] == [m for m in xi1 if m[0] >= seek]
    assert client.messages['/rig/events_log'][-1][0] == T0 + 43 * TICK_NS
    assert client.times and max(client.times) <= xi1[-1][0]


def test_a_corrupt_chunk_ends_the_replay_with_its_reason(tmp_path):
    path = write_session(tmp_path / 'session.mcap', ticks=150)     # 3 s, 1 s per chunk or so
    chunk = chunk_indexes(path)[-1]
    data = bytearray(path.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length - chunk.compressed_size // 2
    for k in range(4):
        data[middle + k] ^= 0x5A
    lines = []
    with SessionReader(path) as reader:
        # Damaged after the open (which refuses a damaged file): found when it is reached.
        path.write_bytes(bytes(data))
        server = SessionServer(reader, '127.0.0.1', 0, lambda *line: lines.append(line),
                               speed=20.0)
        client = FoxgloveClient(server.port)
        try:
            wait(lambda: len(client.channels) == 3, 'the advertisements')
            client.subscribe(['/rig/xi1'])
            client.playback(PLAY, speed=20.0)
            wait(lambda: any(s[0] == PlaybackStatus.Ended.value
                             for s in client.playback_states), 'the end')
        finally:
            client.close()
            server.close()
    assert lines[0][0] == 'info' and lines[1][0] == 'error'      # serving, then the chunk
    assert 'corrupt' in lines[1][1] and f'offset {chunk.chunk_start_offset}' in lines[1][1]
    # What came before the chunk (less the reorder window) was played as recorded.
    written = [(T0 + k * TICK_NS, serialize(Float64(data=0.5 * k))) for k in range(150)]
    got = client.messages['/rig/xi1']
    assert got and got == written[:len(got)]


def test_the_replay_command_serves_foxglove_until_a_signal(tmp_path):
    path = write_session(tmp_path / 'session.mcap')
    proc = subprocess.Popen(
        [sys.executable, '-m', 'stickslip_ros.ros.replay', str(path), '--foxglove',
         '--foxglove-port', '0'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        serving = proc.stdout.readline()
        assert serving.startswith('foxglove: serving ws://127.0.0.1:'), serving
        assert 'press play in Foxglove' in proc.stdout.readline()
        client = FoxgloveClient(int(serving.rsplit(':', 1)[1]))
        wait(lambda: len(client.channels) == 3, 'the advertisements')
        client.close()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=TIMEOUT) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
