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
``replay --foxglove``: serve a session to Foxglove, played, paused and sought from Foxglove.

Every replayed topic is a channel with the recorded schema and the recorded CDR bytes, and
``~/events`` once more as a Foxglove Log channel, as the live rig serves them.  The SDK's
playback control drives the replay (Foxglove's play, pause, seek and speed): its timeline is
the recording's log time, the wall clock the session was recorded on and ``replay`` paces by,
because a session's simulation time restarts at 0 at every reset and cannot order a seek bar
(the simulation time is in the messages' stamps).  The replay starts paused at ``--start``
with speed ``--rate``; at the end it reports Ended, and Play starts it again from the beginning
(``--loop``: it starts again by itself).  No ROS graph: nothing is published on DDS.
"""

import threading
import time
from typing import Callable, Optional

from foxglove import Context
from foxglove.websocket import (Capability, PlaybackCommand, PlaybackControlRequest,
                                PlaybackState, PlaybackStatus, ServerListener)
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from stickslip_ros.rig import messages
from stickslip_ros.ros.foxglove_stream import (cdr_channel, EventLog, start_server,
                                               TimeBroadcast)
from stickslip_ros.sessions import log_time_order, REORDER_WINDOW_NS
from stickslip_ros.sessions import SessionError, SessionReader, type_name

NS = 1_000_000_000
WAIT_SLICE_S = 0.1      # longest wait before a stop is noticed


class Playback:
    """
    Where a served session is on its log time, playing or not, at what speed (any thread).

    While playing the position follows the steady clock: anchor + (now - since) * speed.  A
    seek sets ``seek_to`` for the player, which reads the session again from there.
    """

    def __init__(self, first_ns: int, last_ns: int, start_ns: int, speed: float = 1.0,
                 clock: Callable[[], int] = time.monotonic_ns):
        self.first_ns, self.last_ns = first_ns, last_ns
        self.lock = threading.Condition()
        self.status = PlaybackStatus.Paused
        self.speed = speed
        self.stopped = False
        self._clock = clock
        self._anchor, self._since = self._clamp(start_ns), clock()
        self.seek_to = self._anchor

    def _clamp(self, ns):
        return max(self.first_ns, min(self.last_ns, int(ns)))

    def position(self) -> int:
        """Return the position in log time (ns)."""
        if self.status != PlaybackStatus.Playing:
            return self._anchor
        moved = round((self._clock() - self._since) * self.speed)
        return min(self.last_ns, self._anchor + moved)

    def state(self, did_seek: bool = False, request_id: Optional[str] = None) -> PlaybackState:
        """Return the PlaybackState to tell Foxglove."""
        with self.lock:
            return PlaybackState(status=self.status, current_time=self.position(),
                                 playback_speed=self.speed, did_seek=did_seek,
                                 request_id=request_id)

    def control(self, request: PlaybackControlRequest) -> PlaybackState:
        """Apply Foxglove's request (seek, speed, play or pause); return the new state."""
        with self.lock:
            self._anchor, self._since = self.position(), self._clock()
            did_seek = request.seek_time is not None
            if did_seek:
                self._seek(request.seek_time)
            if request.playback_speed > 0:
                self.speed = float(request.playback_speed)
            if request.playback_command == PlaybackCommand.Play:
                if self.status == PlaybackStatus.Ended:
                    self._seek(self.first_ns)
                    did_seek = True
                self.status = PlaybackStatus.Playing
            elif self.status != PlaybackStatus.Ended:
                self.status = PlaybackStatus.Paused
            self._since = self._clock()     # the request's position is the anchor
            self.lock.notify_all()
            return PlaybackState(status=self.status, current_time=self._anchor,
                                 playback_speed=self.speed, did_seek=did_seek,
                                 request_id=request.request_id)

    def _seek(self, ns):
        self._anchor, self._since = self._clamp(ns), self._clock()
        self.seek_to = self._anchor
        if self.status == PlaybackStatus.Ended:
            self.status = PlaybackStatus.Paused

    def take_seek(self) -> Optional[int]:
        """Return the seek the player has to make, once (None for none)."""
        with self.lock:
            seek, self.seek_to = self.seek_to, None
            return seek

    def end(self, loop: bool = False) -> None:
        """Mark the end of the session (``loop``: seek to its start and play on)."""
        with self.lock:
            if loop:
                self._seek(self.first_ns)
            else:
                self.status, self._anchor = PlaybackStatus.Ended, self.last_ns

    def stop(self) -> None:
        """Stop the player."""
        with self.lock:
            self.stopped = True
            self.lock.notify_all()

    def wait_until(self, log_time: int) -> bool:
        """Wait until the position reaches ``log_time``; False if a seek or a stop comes first."""
        with self.lock:
            while not self.stopped and self.seek_to is None:
                if self.status == PlaybackStatus.Playing:
                    remaining = log_time - self.position()
                    if remaining <= 0:
                        return True
                    self.lock.wait(min(remaining / self.speed / NS, WAIT_SLICE_S))
                else:
                    self.lock.wait(WAIT_SLICE_S)
            return False


class SessionServer(ServerListener):
    """A session file on a Foxglove server, played by a thread of its own."""

    def __init__(self, reader: SessionReader, host: str, port: int, log,
                 topics: Optional[list] = None, start_ns: int = 0, speed: float = 1.0,
                 loop: bool = False):
        self._reader = reader
        self._loop = loop
        self._log = log
        channels = {c.topic: c for c in reader.channels}
        self._topics = set(topics or channels)
        first, last = reader.log_time_range
        if first is None:        # an empty session
            first = last = 0
        self.playback = Playback(first, last, first + start_ns, speed)
        self._context = context = Context()     # the channels live as long as it does
        self.server = start_server(host, port, log, name=f'replay {reader.path}',
                                   context=context, capabilities=[Capability.Time],
                                   server_listener=self, playback_time_range=(first, last))
        if self.server is None:
            return
        self._channels = {t: cdr_channel(context, t, channels[t].schema_name,
                                         reader.schema_text(t)) for t in self._topics}
        events = messages.EVENTS_TOPIC.resolve(reader.session.get('node', messages.NAMESPACE))
        self._events_topic = events
        self._events = None
        if events in self._topics and channels[events].schema_name == type_name(String):
            self._events = EventLog(context, events + '_log')
        self._clock = TimeBroadcast(self.server)
        self._thread = threading.Thread(target=self._play, name='replay_foxglove', daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """Return the port the server listens on."""
        return self.server.port

    def on_playback_control_request(self, request: PlaybackControlRequest) -> PlaybackState:
        """Foxglove's play, pause, seek or speed."""
        state = self.playback.control(request)
        self._clock(state.current_time, force=True)
        return state

    def close(self) -> None:
        """Stop the player and the server."""
        self.playback.stop()
        if self.server is not None:
            self._thread.join(timeout=2.0)
            self.server.stop()

    def _messages_from(self, ns):
        window = max(self.playback.first_ns, ns - REORDER_WINDOW_NS)
        for m in log_time_order(self._reader.messages(topics=self._topics, raw=True,
                                                      start_time=window)):
            if m.log_time >= ns:
                yield m

    def _play(self):
        playback, pending, messages_ = self.playback, None, iter(())
        while not playback.stopped:
            seek = playback.take_seek()
            if seek is not None:
                messages_, pending = self._messages_from(seek), None
            failed = False
            if pending is None:
                try:
                    pending = next(messages_, None)
                except SessionError as exc:     # a corrupt chunk, found when it is reached
                    self._log('error', f'replay: {exc}')
                    messages_, failed = iter(()), True
            if pending is None:
                playback.end(loop=self._loop and not failed)
                self.server.broadcast_playback_state(playback.state())
                playback.wait_until(playback.last_ns + 1)     # until a seek or a stop
                continue
            if playback.wait_until(pending.log_time):
                self._send(pending)
                pending = None

    def _send(self, m):
        data = bytes(m.message)
        channel = self._channels[m.topic]
        if channel.has_sinks():
            channel.log(data, log_time=m.log_time)
        if self._events is not None and m.topic == self._events_topic:
            self._events.log(deserialize_message(data, String).data, m.log_time)
        self._clock(m.log_time)


def serve(reader: SessionReader, options, stop: threading.Event, log) -> int:
    """Serve ``reader`` to Foxglove until ``stop`` is set; exit code 0, or 2 without a port."""
    server = SessionServer(reader, options.foxglove_host, options.foxglove_port, log,
                           topics=options.topics, start_ns=round(options.start * NS),
                           speed=options.rate or 1.0, loop=options.loop)
    if server.server is None:
        return 2
    log('info', f'replay: {reader.path} paused at {options.start:g} s; press play in Foxglove')
    try:
        while not stop.wait(WAIT_SLICE_S):
            pass
    finally:
        server.close()
    return 0
