"""
The rig's health over the last seconds: ticks on time, stalls, the achieved real-time factor.

No ROS in here.  :class:`Health` takes one tick-statistics window per diagnostics period and
says, in words a person reads in the log, when the ticks fall behind and when they recover, and
when the tick thread has not ticked for a while.
"""

from collections import deque
from dataclasses import dataclass
import math
from typing import Optional

BEHIND_FRACTION = 0.95       # under this fraction of ticks on time the rig is behind
BEHIND_SPAN_S = 5.0          # ... over this many seconds
STALL_S = 0.5                # a tick this late (past its period): the tick thread is stalled


@dataclass(frozen=True)
class Assessment:
    """One diagnostics period's verdict."""

    on_time_fraction: float       # over the last BEHIND_SPAN_S seconds (nan: no ticks)
    behind: bool
    stalled_s: float              # seconds since the last tick (0 when ticking)
    achieved_real_time_factor: float  # nan: not yet measured (the first period)
    achieved_tick_rate: float = math.nan   # ticks per second; nan: not yet measured
    message: Optional[tuple] = None   # (level, text) to log, on a change only


class Health:
    """Follow the tick windows of consecutive diagnostics periods."""

    def __init__(self, period_s: float = 1.0):
        # (wall ns the window began, or None for the first; its ticks; ticks on time)
        self._windows = deque(maxlen=max(1, round(BEHIND_SPAN_S / period_s)))
        self._behind = False
        self._stalled = False
        self._previous = None      # (wall ns, tau advanced)

    def assess(self, window, now_ns: int, last_tick_ns: Optional[int], tau_advanced: float,
               omega0: float, paused: bool, tick_rate: float = math.inf) -> Assessment:
        """
        Take the tick window of the last period and return the verdict.

        ``tau_advanced`` is the tau the rig has advanced in all (never decreasing, resets
        included), so the achieved factor needs no special case after a reset.  A stall is a
        tick overdue by STALL_S past the period of ``tick_rate`` [Hz], so that slow ticks
        (1 Hz) are not one.
        """
        start_ns = self._previous[0] if self._previous is not None else None
        self._windows.append((start_ns, window.ticks, window.on_time))
        ticks = sum(t for _, t, _ in self._windows)
        on_time = sum(o for _, _, o in self._windows)
        fraction = on_time / ticks if ticks else math.nan
        achieved = math.nan
        if self._previous is not None and now_ns > self._previous[0]:
            achieved = ((tau_advanced - self._previous[1]) / omega0
                        / ((now_ns - self._previous[0]) / 1e9))
        self._previous = (now_ns, tau_advanced)
        if paused:
            achieved = 0.0
        since = 0.0 if last_tick_ns is None else max(0.0, (now_ns - last_tick_ns) / 1e9)
        overdue = since - 1.0 / tick_rate
        message = None
        full = len(self._windows) == self._windows.maxlen
        behind = full and ticks > 0 and fraction < BEHIND_FRACTION
        if overdue >= STALL_S and not self._stalled:
            message = ('error', f'the tick thread has not ticked for {since:.1f} s')
        elif overdue < STALL_S and self._stalled:
            message = ('info', 'the tick thread ticks again')
        elif behind and not self._behind:
            message = ('warning', f'ticks fall behind: {100 * fraction:.1f} % on time over the '
                                  f'last {BEHIND_SPAN_S:g} s (the machine is busy?)')
        elif not behind and self._behind and ticks:
            message = ('info', f'ticks on time again: {100 * fraction:.1f} % over the '
                               f'last {BEHIND_SPAN_S:g} s')
        self._stalled = overdue >= STALL_S
        self._behind = behind
        return Assessment(fraction, behind, since if self._stalled else 0.0, achieved,
                          self._tick_rate(window, now_ns), message)

    def _tick_rate(self, window, now_ns: int) -> float:
        """
        Return the ticks per second of the last period, or of the last BEHIND_SPAN_S seconds.

        A period of two ticks or more has its own rate (between its first and last tick); a
        slower tick rate is counted over the windows kept, from the start of the oldest.
        """
        if window.ticks >= 2:
            return window.rate
        timed = [(start, t) for start, t, _ in self._windows if start is not None]
        if not timed or now_ns <= timed[0][0]:
            return math.nan
        return sum(t for _, t in timed) / ((now_ns - timed[0][0]) / 1e9)
