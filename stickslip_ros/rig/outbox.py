"""
A tick's messages handed to a thread of their own: a slow send never holds the tick.

No ROS in here.  :class:`Outbox` takes one batch of items per tick (``put``, O(1), never
blocks) and a sender thread hands the batches, in order, to ``send``.  When the sender falls
more than ``max_batches`` behind, the oldest batches that may be dropped (a tick's state, which
the next tick supersedes) are dropped and counted; batches marked ``keep`` (events) are not.
With ``priority`` the sender thread asks for SCHED_FIFO at that priority, like the tick
thread.  With ``period_s`` the sender wakes at most once a period and sends what the period
gathered back to back (a wake-up and cold caches once per period instead of once per tick).
:meth:`flush` waits until what was put before it is sent (a service answers after its tick's
messages are out).
"""

import collections
import threading
import time
from typing import Callable, Optional

from stickslip_ros.rig.realtime import request_fifo


class Outbox:
    """Send batches on a thread of their own, dropping stale droppable ones when behind."""

    def __init__(self, send: Callable[[list], None], max_batches: int = 200,
                 name: str = 'rig_outbox',
                 on_error: Optional[Callable[[BaseException], None]] = None,
                 priority: int = 0, period_s: float = 0.0):
        self._send = send
        self._priority = priority
        self.period_s = float(period_s)
        self._on_error = on_error
        self.max_batches = int(max_batches)
        self._queue = collections.deque()
        self._wake = threading.Condition()
        self._closed = False
        self.sent = 0           # batches handed to send
        self.dropped = 0        # droppable batches dropped because the sender was behind
        self._put = 0           # batches put, and batches done with (sent or dropped)
        self._done = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, items: list, keep: bool = False) -> None:
        """Queue one batch (``keep``: never dropped) for the sender."""
        with self._wake:
            if len(self._queue) >= self.max_batches:
                for i, (_, kept) in enumerate(self._queue):
                    if not kept:
                        del self._queue[i]
                        self.dropped += 1
                        self._done += 1
                        break
            self._queue.append((items, keep))
            self._put += 1
            self._wake.notify_all()

    def flush(self, timeout: float) -> bool:
        """Wait until every batch put so far is sent (or dropped); False on timeout."""
        with self._wake:
            target = self._put
            return self._wake.wait_for(lambda: self._done >= target or self._closed, timeout)

    @property
    def backlog(self) -> int:
        """Return the batches waiting to be sent."""
        return len(self._queue)

    def close(self, timeout: float = 1.0) -> bool:
        """Send what is queued (within ``timeout`` seconds) and stop; return whether done."""
        with self._wake:
            self._closed = True
            self._wake.notify()
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        if self._priority:
            # The sender holds the interpreter lock while it sends; descheduled by other
            # processes it would hold up a real-time tick thread waiting for that lock.
            # (The tick thread reports what scheduling it got.)
            request_fifo(self._priority)
        next_wake = 0.0
        while True:
            with self._wake:
                idle = not self._queue
                while not self._queue and not self._closed:
                    self._wake.wait()
                if not self._queue:
                    return
            if idle and self.period_s:
                # Woken by the first batch of a period: let the period's batches gather.
                delay = next_wake - time.monotonic()
                if delay > 0 and not self._closed:
                    time.sleep(delay)
                next_wake = time.monotonic() + self.period_s
            with self._wake:
                items, _ = self._queue.popleft()
            try:
                self._send(items)
                self.sent += 1
            except Exception as exc:   # noqa: B902 - the sender must outlive a bad batch
                if self._on_error is not None:
                    self._on_error(exc)
            with self._wake:
                self._done += 1
                self._wake.notify_all()
