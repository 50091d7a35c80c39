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
Real-time pacing of the rig: absolute tick deadlines and tick statistics.

No ROS in here.  A :class:`Pacer` says which tick is due on a steady clock
(``time.monotonic_ns``): tick ``k`` is due at ``t0 + k / tick_rate``, computed from the
anchor, never accumulated.  A tick that wakes up late jumps straight to the latest due
index (it is caught up, its tau advancing by as many grid steps) and the skipped deadlines
are counted as overruns.  Which tau a tick reaches is the tick grid's business
(:mod:`stickslip_ros.rig.ticks`); the pacer only keeps wall time.
"""

import bisect
from dataclasses import dataclass
import itertools
import math


@dataclass(frozen=True)
class Tick:
    """One tick as the pacer schedules it."""

    index: int          # ticks since the anchor
    deadline_ns: int    # steady-clock time at which the first due tick was due
    lateness_ns: int    # how long after that deadline the tick started
    missed: int         # deadlines skipped to catch up (overruns)

    @property
    def steps(self) -> int:
        """Return the grid steps this tick advances: itself and the ticks it caught up."""
        return self.missed + 1


class Pacer:
    """Absolute-deadline schedule of ticks at ``tick_rate`` per second of the steady clock."""

    def __init__(self, tick_rate, start_ns):
        check_rate('tick_rate', tick_rate)
        self._tick_rate = float(tick_rate)
        self._t0_ns = int(start_ns)
        self.index = 0

    @property
    def tick_rate(self):
        """Ticks per wall second."""
        return self._tick_rate

    @property
    def period_ns(self):
        """Nominal tick period in nanoseconds (not rounded)."""
        return 1e9 / self._tick_rate

    def deadline_ns(self, index):
        """Steady-clock time at which tick ``index`` is due."""
        return self._t0_ns + round(index * 1e9 / self._tick_rate)

    @property
    def next_deadline_ns(self):
        """Deadline of the next tick."""
        return self.deadline_ns(self.index + 1)

    def due_index(self, now_ns):
        """Latest tick index whose deadline is not after ``now_ns``."""
        k = math.floor((now_ns - self._t0_ns) * self._tick_rate / 1e9)
        # Guard the floor against rounding of the deadline itself.
        while self.deadline_ns(k + 1) <= now_ns:
            k += 1
        while k > 0 and self.deadline_ns(k) > now_ns:
            k -= 1
        return k

    def catch_up(self, now_ns):
        """
        Move to the latest due tick and return it.

        Called after waking up for ``next_deadline_ns``.  If earlier than that
        (a spurious wake-up), the next tick is taken anyway, so each call
        advances by at least one tick.
        """
        first = self.index + 1
        index = max(first, self.due_index(now_ns))
        deadline = self.deadline_ns(first)
        self.index = index
        return Tick(index=index, deadline_ns=deadline, lateness_ns=int(now_ns) - deadline,
                    missed=index - first)

    def retime(self, tick_rate):
        """
        Tick at ``tick_rate`` from the current tick on.

        The wall-clock grid keeps its phase: the next deadline is one (new) period after the
        current one.
        """
        check_rate('tick_rate', tick_rate)
        self._t0_ns = self.deadline_ns(self.index)
        self.index = 0
        self._tick_rate = float(tick_rate)


def check_rate(name, value):
    """Raise ValueError unless ``value`` is a finite positive number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{name} must be a number, got {value!r}')
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{name} must be finite and > 0, got {value!r}')


class TickStats:
    """
    Tick timing statistics: periods between tick starts, lateness, overruns.

    Periods go into a fixed-resolution histogram (``bin_ns`` wide), so
    percentiles over a whole run cost constant memory; ``window()`` gives
    the figures since the previous call (for /diagnostics at about 1 Hz).
    """

    def __init__(self, bin_ns=10_000, max_ns=20_000_000):
        self._bin_ns = int(bin_ns)
        self._nbins = int(max_ns // bin_ns) + 1   # the last bin collects the rest
        self._total = _Window(self._nbins)
        self._window = _Window(self._nbins)
        self._last_start_ns = None

    def record(self, start_ns, lateness_ns, missed, period_ns):
        """Record one executed tick (``missed`` deadlines were skipped before it)."""
        period = None
        if self._last_start_ns is not None:
            period = start_ns - self._last_start_ns
        self._last_start_ns = start_ns
        on_time = missed == 0 and lateness_ns < period_ns
        b = None if period is None else min(max(period, 0) // self._bin_ns, self._nbins - 1)
        for w in (self._total, self._window):
            w.add(start_ns, b, lateness_ns, missed, on_time)

    def restart(self):
        """Forget the previous tick start (after a pause in ticking or a retime)."""
        self._last_start_ns = None

    def total(self):
        """Summary since construction."""
        return self._total.summary(self._bin_ns)

    def window(self):
        """Summary since the previous call, then start a new window."""
        s = self._window.summary(self._bin_ns)
        self._window = _Window(self._nbins)
        return s


class _Window:

    def __init__(self, nbins):
        self.hist = [0] * nbins
        self.ticks = 0
        self.on_time = 0
        self.overruns = 0
        self.max_lateness_ns = 0
        self.first_ns = None
        self.last_ns = None

    def add(self, start_ns, b, lateness_ns, missed, on_time):
        if self.first_ns is None:
            self.first_ns = start_ns
        self.last_ns = start_ns
        self.ticks += 1
        self.on_time += 1 if on_time else 0
        self.overruns += missed
        self.max_lateness_ns = max(self.max_lateness_ns, lateness_ns)
        if b is not None:
            self.hist[b] += 1

    def _percentile(self, q, bin_ns):
        cumulative = list(itertools.accumulate(self.hist))
        n = cumulative[-1]
        if n == 0:
            return math.nan
        i = bisect.bisect_left(cumulative, q * n)
        return (i + 0.5) * bin_ns

    def summary(self, bin_ns):
        span = None
        if self.first_ns is not None and self.last_ns > self.first_ns:
            span = (self.last_ns - self.first_ns) / 1e9
        return TickSummary(
            ticks=self.ticks,
            on_time=self.on_time,
            overruns=self.overruns,
            rate=(self.ticks - 1) / span if span else math.nan,
            p50_period_ns=self._percentile(0.5, bin_ns),
            p99_period_ns=self._percentile(0.99, bin_ns),
            max_lateness_ns=self.max_lateness_ns)


@dataclass(frozen=True)
class TickSummary:
    """Tick timing figures over some span of ticks."""

    ticks: int
    on_time: int
    overruns: int
    rate: float             # achieved ticks per second (nan with < 2 ticks)
    p50_period_ns: float    # median period between tick starts (bin centre)
    p99_period_ns: float
    max_lateness_ns: int

    @property
    def on_time_fraction(self):
        """Fraction of executed ticks that started before their next deadline."""
        return self.on_time / self.ticks if self.ticks else math.nan
