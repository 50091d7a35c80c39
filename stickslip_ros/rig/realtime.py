"""
The real-time tick thread: sleep to each absolute deadline, tick the controller, hand on.

No ROS in here.  :class:`TickLoop` runs a :class:`stickslip_ros.rig.controller.RigController`
on a thread of its own: tick ``k`` is due at ``t0 + k / tick_rate`` on the steady clock
(:class:`stickslip_ros.rig.pacing.Pacer`) and advances the tick grid by the number of grid steps
due (one, or more when it woke late), so simulated time never drifts from wall time by more
than one tick.  Each tick's result goes to ``on_tick`` (the node publishes and records it)
under the controller's lock, so that a tick is published whole and in order with the ticks a
front end runs itself (``~/step``).
"""

import os
import threading
import time
from typing import Callable, Optional

from stickslip_ros.rig.controller import RigController, TickResult
from stickslip_ros.rig.pacing import Pacer, TickStats

SLEEP_SLICE_NS = 100_000_000   # longest single sleep: a stop request is seen within it


def request_fifo(priority: int) -> Optional[Exception]:
    """Ask SCHED_FIFO at ``priority`` for the calling thread; return why not, or None."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        return exc
    return None


class TickLoop:
    """
    Tick ``controller`` at ``tick_rate`` on a thread of its own.

    ``on_tick(result)`` is called for every tick, under the controller's lock (it calls
    :meth:`retime` when the result changes the tick rate); ``log(level,
    text)`` receives the loop's own messages (it must not block: the node queues them).
    ``priority`` > 0 asks for SCHED_FIFO at that priority.
    """

    def __init__(self, controller: RigController, tick_rate: float,
                 on_tick: Callable[[TickResult], None],
                 log: Callable[[str, str], None] = lambda level, text: None,
                 priority: int = 0, clock: Callable[[], int] = time.monotonic_ns):
        self.controller = controller
        self.stats = TickStats()
        self._tick_rate = float(tick_rate)
        self._on_tick = on_tick
        self._log = log
        self._priority = priority
        self._clock = clock
        self._stop = threading.Event()
        self._thread = None
        self.last_tick_ns: Optional[int] = None   # steady-clock start of the last tick
        self.errors = 0
        self._retime_to = None

    def start(self) -> None:
        """Start ticking."""
        self._thread = threading.Thread(target=self._run, name='rig_ticks', daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 1.0) -> bool:
        """Stop the thread; return whether it ended within ``timeout`` seconds."""
        self._stop.set()
        thread = self._thread
        if thread is None or thread is threading.current_thread():
            return True
        thread.join(timeout=timeout)
        return not thread.is_alive()

    def retime(self, tick_rate: float) -> None:
        """Tick at ``tick_rate`` from the next tick on (the tick grid changed)."""
        self._retime_to = float(tick_rate)

    @property
    def running(self) -> bool:
        """Return whether the tick thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        self._set_priority()
        pacer = Pacer(self._tick_rate, self._clock())
        while not self._stop.is_set():
            if self._retime_to is not None:
                pacer.retime(self._retime_to)
                self._retime_to = None
                self.stats.restart()
            deadline = pacer.next_deadline_ns
            now = self._clock()
            if deadline > now:
                time.sleep(min(deadline - now, SLEEP_SLICE_NS) / 1e9)
                now = self._clock()
                if now < deadline:
                    continue
            tick = pacer.catch_up(now)
            self.last_tick_ns = now
            self.stats.record(now, tick.lateness_ns, tick.missed, pacer.period_ns)
            try:
                with self.controller.lock:
                    result = self.controller.tick(tick.steps)
                    self._on_tick(result)
            except Exception as exc:   # noqa: B902 - the tick thread must never die silently
                self.errors += 1
                self._log('error', f'tick failed: {exc!r}')
                time.sleep(0.1)

    def _set_priority(self) -> None:
        if not self._priority:
            return
        refused = request_fifo(self._priority)
        if refused is None:
            self._log('info', f'tick thread runs SCHED_FIFO priority {self._priority}')
        else:
            self._log('warning', f'realtime_priority {self._priority} not available: '
                      f'{refused}; normal scheduling')
