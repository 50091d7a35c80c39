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
Where each tick's messages go: the node's DDS publishers, Foxglove, the recording.

The device sends each tick as its topics' CDR bytes (:mod:`stickslip_ros.ros.rig_firmware`);
:meth:`TickSinks.tick` publishes them (``Publisher.publish`` takes serialized bytes) and hands
the same bytes to the Foxglove server and the recording, on the link's reader thread.  A tick
is handed on whole, under a lock that a recording's start and end take (:meth:`holding`).

A node that falls behind its device (a publish slowed down: Fast DDS spends ~0.1 ms of CPU
on each write to a subscriber that was killed, until its lease ends) leaves out the state of
a tick whose ``STALE_TICKS`` later ticks have already arrived: subscribers get the newest
state, not a backlog.  Its events, Foxglove's copy and the recording are never left out; the
ticks left out are counted (``ticks_unpublished``).

The device builds only the topics someone reads: those a DDS subscription matches (the
publishers' matched events), ``~/events`` and /diagnostics always (a client that subscribes
and at once sends an input gets that input's event), every topic while Foxglove serves or a
recording runs.
"""

import contextlib
import functools
import threading
from types import SimpleNamespace
from typing import Callable, Optional

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from stickslip_ros.rig import messages
from stickslip_ros.rig.messages import OutgoingMessage
from stickslip_ros.ros.rig_startup import qos_profile

# Built and published only while read.
LAZY = (messages.STATE, messages.SENSOR_DATA)
STALE_TICKS = 3     # later ticks already here that make a tick's state stale


class TickSinks:
    """
    The publishers of ``node``, and the Foxglove server and recording beside them.

    ``on_read()`` is told when the topics read (:meth:`read`) may have changed.
    """

    def __init__(self, node, on_read: Callable[[], None]):
        self._on_read = on_read
        self.unread = {t for t in messages.OUTPUT_TOPICS if t.qos in LAZY}
        self.publishers = {t: node.create_publisher(
            t.type, t.name, qos_profile(t.qos), event_callbacks=PublisherEventCallbacks(
                matched=functools.partial(self._on_matched, t) if t in self.unread else None,
                use_default_callbacks=False),
            qos_overriding_options=QoSOverridingOptions.with_default_policies())
            for t in messages.OUTPUT_TOPICS}
        self._by_name = {t.name: pub for t, pub in self.publishers.items()}
        self._topics = {t.name: t for t in messages.OUTPUT_TOPICS}
        self.foxglove = None        # the FoxgloveBridge, once serving
        self.recording = None       # the RecordingSink
        self.tau = 0.0              # of the last tick handed on
        self.stale = 0              # ticks whose state was left out
        self._kept = {t.name for t in messages.OUTPUT_TOPICS if t.qos not in LAZY}
        self._lock = threading.Lock()

    @contextlib.contextmanager
    def holding(self):
        """Hold the ticks' hand-over between two ticks (a recording starts or ends there)."""
        with self._lock:
            yield

    def read(self) -> Optional[list]:
        """Return the names of the topics someone reads (None: every topic)."""
        if self.foxglove is not None or self.recording.active:
            return None
        return sorted(t.name for t in messages.OUTPUT_TOPICS if t not in self.unread)

    def tick(self, tau: float, out: list, applied: list, kinds: list, behind: int = 0) -> None:
        """
        Publish one tick's ``out`` [(topic name, bytes)], then hand it to the others.

        ``behind``: the later ticks already here (from STALE_TICKS on, only events published).
        """
        by_name = self._by_name
        if behind >= STALE_TICKS:
            self.stale += 1
            kept = self._kept
            for name, data in out:
                if name in kept:
                    by_name[name].publish(data)
        else:
            for name, data in out:
                by_name[name].publish(data)
        with self._lock:
            self.tau = tau
            if self.foxglove is not None:
                self._to_foxglove(tau, out, applied, kinds)
            if self.recording.active:
                topics = self._topics
                self.recording.tick(SimpleNamespace(tau=tau, applied=applied),
                                    [OutgoingMessage(topics[n], None, d) for n, d in out])

    def between_ticks(self, topic, msg, data: bytes) -> None:
        """Publish a message made between ticks (/diagnostics) to every sink."""
        self.publishers[topic].publish(msg)
        wire = [OutgoingMessage(topic, msg, data)]
        with self._lock:
            if self.foxglove is not None:
                self.foxglove.publish(wire, self.tau)
            self.recording.publish(wire, self.tau)

    def _to_foxglove(self, tau, out, applied, kinds) -> None:
        events = messages.EVENTS_TOPIC
        wire = [OutgoingMessage(self._topics[name], deserialize_message(data, String)
                                if self._topics[name] is events else None, data)
                for name, data in out]
        result = SimpleNamespace(tau=tau, applied=applied,
                                 events=[SimpleNamespace(kind=k) for k in kinds])
        self.foxglove.tick(result, wire)

    def _on_matched(self, topic, info) -> None:
        if info.current_count > 0:
            self.unread.discard(topic)
        else:
            self.unread.add(topic)
        self._on_read()
