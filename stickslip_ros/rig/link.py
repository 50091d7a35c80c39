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
The link between the rig's device process and its driver: one local socket, numbered items.

No ROS in here.  The two processes hold the two ends of a ``socket.socketpair`` as
:class:`multiprocessing.connection.Connection` objects; every message is one pickled frame.

Driver to device, one frame each, in the order sent (:meth:`LinkEnd.send`):

* ``('inputs', [item, ...])``: controller inputs (:mod:`stickslip_ros.rig.inputs`), submitted
  in that order;
* ``('call', (id, name, args))``: a call into the device's firmware, answered by a ``reply``;
* ``('stop', None)``: stop ticking, close the firmware (finalize a recording), say ``bye``.

An input process (the driver's reader of the input topics) has a link of its own to the
device, one way, frames of its own: ``('inputs', [item, ...])`` as the driver's,
``('counts', {name: increment})`` (inputs malformed or lost in transport) and
``('log', (level, text))``.

Device to driver, frames of items gathered by :class:`Outgoing` (one frame a wake-up):

* ``('items', [(seq, kind, body), ...])``, ``kind`` one of ``tick`` (what the firmware made of
  a tick), ``log`` (``(level, text)``), ``reply`` (``(id, ok, value)``), ``ready`` (the
  firmware's start-up report), ``failed`` (why the firmware could not start) or
  ``setpoint`` (a drive setpoint the input process handed on, for the driver to show);
* ``('bye', counts)`` last, after a stop.

Every frame carries the sender's frame number, and every item the device's item number:
0, 1, 2, ... without a hole.  The device drops the oldest droppable items (a tick's state)
when the driver falls more than ``max_items`` behind, and never a kept one (events, logs,
replies); a dropped item leaves a hole in the item numbers, which the driver counts
(:class:`SequenceCheck`): nothing is lost unseen.  An end whose peer has gone (the process
ended, or died) reads end-of-file: :class:`LinkClosed`.
"""

import collections
from multiprocessing.connection import Connection
import pickle
import socket
import threading
from typing import Tuple

# Kinds of items the device sends.
TICK, LOG, REPLY, READY, FAILED, SETPOINT = 'tick', 'log', 'reply', 'ready', 'failed', 'setpoint'
# Kinds of frames.
INPUTS, CALL, STOP, ITEMS, BYE, COUNTS = 'inputs', 'call', 'stop', 'items', 'bye', 'counts'
MAX_ITEMS = 1000       # items the device holds for a driver that is behind


class LinkClosed(Exception):
    """The other end of the link has gone (its process ended or died)."""


class SequenceCheck:
    """
    Count the holes in a stream of numbers that should run 0, 1, 2, ...

    ``lost``: numbers never seen; ``out_of_order``: numbers at or below one seen before.
    """

    def __init__(self):
        self.expected = 0
        self.lost = 0
        self.out_of_order = 0

    def accept(self, seq: int) -> int:
        """Take the next number seen; return how many were skipped before it."""
        if seq < self.expected:
            self.out_of_order += 1
            return 0
        skipped = seq - self.expected
        self.lost += skipped
        self.expected = seq + 1
        return skipped


def pair() -> Tuple[Connection, socket.socket]:
    """Return (this end, the other end's socket, to hand to the child by its descriptor)."""
    mine, theirs = socket.socketpair()
    return Connection(mine.detach()), theirs


class LinkEnd:
    """
    One end of the link: numbered frames out (from any thread), checked frames in.

    ``recv`` is for one thread only.  ``frames_lost`` counts holes in the peer's frame
    numbers (none on a working socket: a check, not a mechanism).
    """

    def __init__(self, connection: Connection):
        self.connection = connection
        self._sending = threading.Lock()
        self._sent = 0
        self._frames = SequenceCheck()

    @property
    def frames_lost(self) -> int:
        """Return the peer's frames never seen."""
        return self._frames.lost + self._frames.out_of_order

    def send(self, kind: str, body) -> None:
        """Send one frame; LinkClosed if the peer has gone."""
        with self._sending:
            data = pickle.dumps((self._sent, kind, body), protocol=pickle.HIGHEST_PROTOCOL)
            try:
                self.connection.send_bytes(data)
            except (BrokenPipeError, ConnectionResetError, OSError) as exc:
                raise LinkClosed(str(exc)) from None
            self._sent += 1

    def recv(self):
        """Return the next frame's (kind, body), once it comes; LinkClosed if the peer has gone."""
        try:
            data = self.connection.recv_bytes()
        except (EOFError, ConnectionResetError, OSError) as exc:
            raise LinkClosed(str(exc) or 'end of file') from None
        seq, kind, body = pickle.loads(data)
        self._frames.accept(seq)
        return kind, body

    def close(self) -> None:
        """Close this end (the peer reads end-of-file)."""
        self.connection.close()


class Outgoing:
    """
    The device's items to the driver, numbered at ``put`` and sent by a thread of their own.

    ``put`` never blocks (the tick thread calls it); the sender sends everything queued in
    one frame per wake-up.  Beyond ``max_items`` queued, the oldest droppable item is
    dropped (``dropped`` counts them; the driver sees the hole in the numbers).
    """

    def __init__(self, link: LinkEnd, max_items: int = MAX_ITEMS):
        self._link = link
        self.max_items = int(max_items)
        self._queue = collections.deque()       # (seq, kind, body, keep)
        self._wake = threading.Condition()
        self._next = 0
        self._closed = False
        self.dropped = 0
        self.error = None       # why sending stopped (the driver has gone)
        self._thread = threading.Thread(target=self._run, name='rig_link', daemon=True)
        self._thread.start()

    def put(self, kind: str, body, keep: bool = True) -> int:
        """Queue one item; return its number."""
        with self._wake:
            if len(self._queue) >= self.max_items:
                for i, item in enumerate(self._queue):
                    if not item[3]:
                        del self._queue[i]
                        self.dropped += 1
                        break
            seq = self._next
            self._next += 1
            self._queue.append((seq, kind, body, keep))
            self._wake.notify()
        return seq

    def close(self, timeout: float = 1.0) -> bool:
        """Send what is queued (within ``timeout`` seconds) and stop; return whether done."""
        with self._wake:
            self._closed = True
            self._wake.notify()
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        while True:
            with self._wake:
                while not self._queue and not self._closed:
                    self._wake.wait()
                if not self._queue:
                    return
                items = [(seq, kind, body) for seq, kind, body, _ in self._queue]
                self._queue.clear()
            try:
                self._link.send(ITEMS, items)
            except LinkClosed as exc:
                self.error = str(exc)
                return
