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
Where each tick of the rig goes, behind one interface: a tick built once, handed to sinks.

No rclpy in here (the device process runs it too).  :class:`TickFanout` builds a tick's
messages once (only the topics some sink reads), serializes them once
(:class:`stickslip_ros.rig.messages.OutgoingMessage`: DDS, the recording and Foxglove take the same
bytes) and hands them to every :class:`TickSink`.  A sink's ``tick`` is called on the tick
thread under the controller's lock: it never blocks.  ``publish`` hands on what is made
between ticks (/diagnostics).  :class:`LogSink` turns a tick's events into log lines.
"""

from typing import AbstractSet, Callable, Optional, Protocol

from stickslip_ros.rig import messages
from stickslip_ros.rig.messages import OutgoingMessage
from stickslip_ros.rig.narration import Narrator
from stickslip_ros.sessions import serialize

OUTPUTS = frozenset(messages.OUTPUT_TOPICS)


class TickSink(Protocol):
    """One destination of the rig's messages."""

    def read(self, result) -> Optional[AbstractSet]:
        """Return the output topics this sink reads of the tick ``result`` (None: all)."""

    def tick(self, result, wire: list) -> None:
        """Take one tick: its result and its messages (OutgoingMessage), never blocking."""

    def publish(self, wire: list, tau: float) -> None:
        """Take messages made between ticks (OutgoingMessage), stamped at ``tau``."""

    def close(self, between_ticks: bool = True) -> None:
        """
        Hand on what is queued and stop.

        ``between_ticks=False``: the tick thread did not stop (a sink that would wait for the
        end of a tick does not).
        """


class TickFanout:
    """
    Build, serialize and hand on each tick (``on_tick``, under the controller's lock).

    ``retime(rate)`` is called when a tick changes the tick rate.
    """

    def __init__(self, controller, builder, sinks: list, retime: Callable[[float], None]):
        self._controller = controller
        self._builder = builder
        self.sinks = list(sinks)
        self._retime = retime
        self.last_snapshot = None

    def on_tick(self, result) -> None:
        """Build the tick's messages for the sinks that read them and hand them on."""
        if result.timing is not None:
            self._retime(result.timing.tick_rate)
        read = self._read(result)
        if result.snapshot is None:
            out = ([(messages.EVENTS_TOPIC, self._builder.events(result.events))]
                   if result.events else [])
        else:
            self.last_snapshot = result.snapshot
            controller = self._controller
            out = self._builder.tick(result.snapshot, controller.params, result.events,
                                     clock=controller.publish_clock, only=read,
                                     measured=result.measured)
        if not (out or result.applied or result.events):
            return
        wire = [OutgoingMessage(topic, msg, serialize(msg)) for topic, msg in out]
        for sink in self.sinks:
            sink.tick(result, wire)

    def publish(self, topic, msg, tau: float) -> None:
        """Serialize one message made between ticks and hand it to every sink."""
        wire = [OutgoingMessage(topic, msg, serialize(msg))]
        for sink in self.sinks:
            sink.publish(wire, tau)

    def close(self, between_ticks: bool = True) -> None:
        """Close every sink, in order (``between_ticks``: as TickSink.close)."""
        for sink in self.sinks:
            sink.close(between_ticks)

    def _read(self, result) -> Optional[AbstractSet]:
        read = set()
        for sink in self.sinks:
            topics = sink.read(result)
            if topics is None:
                return None
            read |= topics
        return read


class LogSink:
    """A tick's events as the lines a person reads (a Narrator's)."""

    def __init__(self, units, put: Callable[[list], None]):
        self._narrator = Narrator(units)
        self._put = put

    def read(self, result) -> AbstractSet:
        """Return no topic: the lines come from the events themselves."""
        return frozenset()

    def tick(self, result, wire: list) -> None:
        """Queue the tick's lines for the log writer."""
        lines = self._narrator.lines(result.events)
        if lines:
            self._put(lines)

    def publish(self, wire: list, tau: float) -> None:
        """Nothing: diagnostics are not narrated."""

    def close(self, between_ticks: bool = True) -> None:
        """Nothing: the node closes its log writer last."""
