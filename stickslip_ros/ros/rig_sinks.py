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
The node's tick sinks: DDS and Foxglove (the recording's is in :mod:`.rig_recording`).

Each is a :class:`stickslip_ros.ros.rig_fanout.TickSink`, handed every tick's bytes by the
:class:`stickslip_ros.ros.rig_fanout.TickFanout`; their ``tick`` never blocks (DDS and
Foxglove queue to a thread of their own, :class:`stickslip_ros.rig.outbox.Outbox`).
"""

import functools
from typing import AbstractSet, Callable

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos_overriding_options import QoSOverridingOptions

from stickslip_ros.rig import messages
from stickslip_ros.rig.outbox import Outbox
from stickslip_ros.ros import fast_rcl
from stickslip_ros.ros.rig_fanout import OUTPUTS
from stickslip_ros.ros.rig_startup import qos_profile

# Built and handed to DDS only while a subscription reads them (volatile: a later subscriber
# gets none of the earlier messages); diagnostics (1 Hz) always go out.
LAZY = (messages.STATE, messages.EVENTS, messages.SENSOR_DATA)


class DdsSink:
    """
    The rig's publishers; each tick's bytes written by a thread of their own (an Outbox).

    A dead or slow subscriber costs the tick nothing: a tick's state may be dropped there when
    far behind (counted), events never are.  ``log(level, text)`` takes its errors.
    """

    def __init__(self, node, log: Callable[[str, str], None], priority: int = 0):
        options = QoSOverridingOptions.with_default_policies
        self.unread = {t for t in messages.OUTPUT_TOPICS if t.qos in LAZY}
        self.publishers = {}
        for t in messages.OUTPUT_TOPICS:
            # No default (incompatible QoS / type) handlers: the subscriber's side reports
            # those, and each handler is an entity every executor wake-up walks in Python.
            events = PublisherEventCallbacks(
                matched=(functools.partial(self._on_matched, t) if t.qos in LAZY else None),
                use_default_callbacks=False)
            self.publishers[t] = node.create_publisher(t.type, t.name, qos_profile(t.qos),
                                                       event_callbacks=events,
                                                       qos_overriding_options=options())
        # Writes with the interpreter lock released: a dead or slow reader's cost in DDS is
        # not taken from the tick thread.
        self._senders = {t: fast_rcl.serialized_sender(p) for t, p in self.publishers.items()}
        self.outbox = Outbox(self._send, on_error=lambda exc: log(
            'error', f'publishing failed: {exc!r}'), priority=priority)

    def read(self, result) -> AbstractSet:
        """Return the topics a DDS subscription reads."""
        if (result.events and messages.EVENTS_TOPIC in self.unread
                and self.publishers[messages.EVENTS_TOPIC].get_subscription_count()):
            # DDS has matched a reader the executor has not told of yet: a client that
            # subscribes and at once sends an input still gets that input's event.
            self.unread.discard(messages.EVENTS_TOPIC)
        return OUTPUTS - self.unread

    def tick(self, result, wire: list) -> None:
        """Queue the tick's messages someone reads (a tick with none wakes no thread)."""
        unread = self.unread
        dds = [w for w in wire if w.topic not in unread]
        if dds:
            self.outbox.put(dds, keep=bool(result.events))

    def publish(self, wire: list, tau: float) -> None:
        """Publish at once, on the caller's thread."""
        self._send(wire)

    def flush(self, timeout: float) -> bool:
        """Wait until what was queued is written; False on timeout."""
        return self.outbox.flush(timeout)

    def close(self, between_ticks: bool = True) -> None:
        """Write what is queued (within 1 s) and stop the writer."""
        self.outbox.close(timeout=1.0)

    def _send(self, wire: list) -> None:
        senders = self._senders
        for w in wire:
            senders[w.topic](w.data)

    def _on_matched(self, topic, info) -> None:
        if info.current_count > 0:
            self.unread.discard(topic)
        else:
            self.unread.add(topic)


class FoxgloveSink:
    """The node's Foxglove server (:class:`stickslip_ros.ros.foxglove_bridge.FoxgloveBridge`)."""

    def __init__(self, bridge):
        self.bridge = bridge

    def read(self, result) -> AbstractSet:
        """Return the topics a Foxglove client subscribes to."""
        return self.bridge.read()

    def tick(self, result, wire: list) -> None:
        """Queue the tick for the server's sender."""
        self.bridge.tick(result, wire)

    def publish(self, wire: list, tau: float) -> None:
        """Queue messages made between ticks."""
        self.bridge.publish(wire, tau)

    def close(self, between_ticks: bool = True) -> None:
        """Stop the server."""
        self.bridge.close()
