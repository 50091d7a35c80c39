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
The rig's Foxglove WebSocket stream, without a node: the server, its channels, its clock.

Shared by the rig node (:mod:`stickslip_ros.ros.foxglove_bridge`) and ``replay --foxglove``
(:mod:`stickslip_ros.ros.foxglove_replay`).  Foxglove sees every topic as a channel in
ros2msg + CDR, the schema text and the bytes a session recording holds
(:func:`stickslip_ros.sessions.message_definition`, :func:`stickslip_ros.sessions.serialize`),
and ``~/events`` once more as a Foxglove Log channel (``<events>_log``) for the Log panel.
:class:`TickStream` hands a tick's messages
(:class:`stickslip_ros.rig.messages.OutgoingMessage`: the bytes the node serialized once for
DDS, the recording and Foxglove) to a thread of its own
(:class:`stickslip_ros.rig.outbox.Outbox`, woken once a period), which logs only what a
client subscribes to: the tick thread pays one O(1) put.  Messages are stamped in
simulation time; the Time capability moves Foxglove's clock with them, and a run that restarts
at tau = 0 (``reset``, ``model``) starts a new Foxglove session, so that the clock never runs
backwards under a client.

The connection has no authentication: :func:`start_server` says so when it binds beyond the
loopback interface, and a port it cannot bind is one warning, not an error.
"""

import ipaddress
import time
from typing import Callable, Optional

import foxglove
from foxglove import Channel, Context, Schema
from foxglove.channels import LogChannel
from foxglove.messages import Log, LogLevel, Timestamp

from stickslip_ros.rig import messages
from stickslip_ros.rig.events import event_lines
from stickslip_ros.rig.outbox import Outbox
from stickslip_ros.sessions import message_definition, type_name

NS = 1_000_000_000
# Foxglove draws its clock at display rate: 50 Hz of Time messages suffice, and each one
# takes a place in every client's bounded queue.
TIME_PERIOD_NS = NS // 50
# The sender wakes at most this often and sends the ticks gathered meanwhile: at 1 kHz one
# wake-up per tick would cost the rig more than the sending does.
SEND_PERIOD_S = 0.01
RESTART_KINDS = ('reset', 'model')     # events whose run starts again at tau = 0
_LOG_LEVELS = {'fault': LogLevel.Error, 'rejected': LogLevel.Warning}

Logger = Callable[[str, str], None]    # (level: 'info' | 'warning' | 'error', text)


def is_loopback(host: str) -> bool:
    """Return whether ``host`` names the loopback interface only."""
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def start_server(host: str, port: int, log: Logger,
                 **options) -> Optional[foxglove.WebSocketServer]:
    """
    Start a Foxglove WebSocket server on ``host``:``port`` (0: a free port), or return None.

    A port that cannot be bound is one warning line through ``log``, and None: the caller runs
    on without Foxglove.  ``options`` go to :func:`foxglove.start_server` as they are.
    """
    try:
        server = foxglove.start_server(host=host, port=port, **options)
    except RuntimeError as exc:
        reason = str(exc).replace('FoxgloveError: ', '')
        log('warning', f'foxglove: cannot serve on {host}:{port} ({reason}); running without '
                       'Foxglove (set foxglove_port, or foxglove false)')
        return None
    url = f'ws://{host}:{server.port}'
    if is_loopback(host):
        log('info', f'foxglove: serving {url}')
    else:
        log('warning', f'foxglove: serving {url} beyond this machine without authentication: '
                       'anyone who reaches the port can read the rig and drive it')
    return server


def cdr_channel(context: Context, topic: str, schema_name: str, definition: str) -> Channel:
    """Return a Foxglove channel of ROS 2 messages (ros2msg schema, CDR messages)."""
    return Channel(topic, message_encoding='cdr', context=context,
                   schema=Schema(name=schema_name, encoding='ros2msg',
                                 data=definition.encode('utf-8')))


def stamp(ns: int) -> Timestamp:
    """Return the Foxglove Timestamp of ``ns`` nanoseconds."""
    return Timestamp(int(ns // NS), int(ns % NS))


class EventLog:
    """The ``~/events`` JSON messages once more, as Foxglove Log messages (the Log panel)."""

    def __init__(self, context: Context, topic: str):
        self.channel = LogChannel(topic, context=context)

    def log(self, text: str, stamp_ns: int) -> None:
        """Log each event of an ``~/events`` text (one per line); its ``kind`` names it."""
        if not self.channel.has_sinks():
            return
        for line, record in event_lines(text):
            kind = str(record.get('kind', '')) if record is not None else ''
            self.channel.log(Log(timestamp=stamp(stamp_ns), name=kind, message=line,
                                 level=_LOG_LEVELS.get(kind, LogLevel.Info)), log_time=stamp_ns)


class TimeBroadcast:
    """Foxglove's clock: ``broadcast_time`` at most once per ``period_ns`` of wall time."""

    def __init__(self, server: foxglove.WebSocketServer, period_ns: int = TIME_PERIOD_NS,
                 clock: Callable[[], int] = time.monotonic_ns):
        self._server = server
        self._period_ns = period_ns
        self._clock = clock
        self._last = None

    def __call__(self, stamp_ns: int, force: bool = False) -> None:
        """Tell the clients the time is ``stamp_ns``, unless told less than a period ago."""
        now = self._clock()
        if force or self._last is None or now - self._last >= self._period_ns:
            self._server.broadcast_time(stamp_ns)
            self._last = now


class TickStream:
    """
    The rig's topics on a Foxglove server, sent off the tick thread.

    ``names`` maps each :class:`stickslip_ros.rig.messages.Topic` (outputs and the inputs'
    topics) to its full name; ``stamp_ns(tau)`` gives a tick's stamp.  :meth:`tick` and
    :meth:`publish` queue (O(1), never block); a sender thread logs them.
    """

    def __init__(self, server: foxglove.WebSocketServer, context: Context, names: dict,
                 stamp_ns: Callable[[float], int], on_error: Callable[[BaseException], None],
                 priority: int = 0):
        self._server = server
        self._stamp_ns = stamp_ns
        topics = messages.OUTPUT_TOPICS + tuple(s.topic for s in messages.INPUT_TOPICS)
        self._channels = {t: cdr_channel(context, names[t], type_name(t.type),
                                         message_definition(t.type)) for t in topics}
        # Inputs by the name their Source carries (the topic's relative name).
        self._inputs = {s.topic.name: self._channels[s.topic] for s in messages.INPUT_TOPICS}
        self._events = EventLog(context, names[messages.EVENTS_TOPIC] + '_log')
        self._clock = TimeBroadcast(server)
        self._outbox = Outbox(self._send, name='rig_foxglove', on_error=on_error,
                              priority=priority, period_s=SEND_PERIOD_S)

    def tick(self, result, out: list) -> None:
        """Queue one tick: its ``out`` (OutgoingMessage), what it applied, a restart of the run."""
        self._outbox.put((result.tau, out, result.applied, result.events),
                         keep=bool(result.events))

    def read(self) -> set:
        """Return the output topics a Foxglove client subscribes to now."""
        return {t for t in messages.OUTPUT_TOPICS if self._channels[t].has_sinks()} | (
            {messages.EVENTS_TOPIC} if self._events.channel.has_sinks() else set())

    def publish(self, out: list, tau: float) -> None:
        """Queue messages made between ticks (diagnostics; OutgoingMessage), stamped at ``tau``."""
        self._outbox.put((tau, out, (), ()), keep=True)

    def flush(self, timeout: float) -> bool:
        """Wait until what was queued is sent; False on timeout."""
        return self._outbox.flush(timeout)

    @property
    def dropped(self) -> int:
        """Return the ticks dropped because the sender was behind."""
        return self._outbox.dropped

    def close(self, timeout: float = 1.0) -> None:
        """Send what is queued (within ``timeout`` seconds) and stop the sender."""
        self._outbox.close(timeout)

    def _send(self, batch) -> None:
        tau, out, applied, events = batch
        restart = any(e.kind in RESTART_KINDS for e in events)
        if restart:
            self._server.clear_session()
        for source, at in applied:      # applied at the tick's start: before its state
            self._log_bytes(self._inputs.get(source.topic), source.message, self._stamp_ns(at))
        stamp_ns = self._stamp_ns(tau)
        for wire in out:
            channel = self._channels[wire.topic]
            if channel.has_sinks():
                channel.log(wire.data, log_time=stamp_ns)
            if wire.topic is messages.EVENTS_TOPIC:
                self._events.log(wire.message.data, stamp_ns)
        self._clock(stamp_ns, force=restart)

    @staticmethod
    def _log_bytes(channel: Optional[Channel], data: bytes, stamp_ns: int) -> None:
        if channel is not None and channel.has_sinks():
            channel.log(bytes(data), log_time=stamp_ns)
