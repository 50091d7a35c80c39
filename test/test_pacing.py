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

"""Absolute-deadline pacing, the tick grid and tick statistics (stickslip_ros.rig), no ROS."""

import math
import random

import pytest

from stickslip_ros.rig.pacing import Pacer, TickStats
from stickslip_ros.rig.ticks import tick_dtau, TickGrid

MS = 1_000_000


def test_deadlines_and_tau_come_from_the_anchor_not_accumulated():
    # 1 kHz, omega0 = 100 rad/s: 0.1 tau per tick.  After 100 000 jittery ticks the
    # deadline and the tau are still exactly index * period and index * 0.1.
    pacer = Pacer(tick_rate=1000.0, start_ns=5 * MS)
    grid = TickGrid(0.0, tick_dtau(100.0, 1.0, 1000.0))
    rng = random.Random(1)
    index = 0
    for _ in range(100_000):
        now = pacer.next_deadline_ns + rng.randrange(0, 900_000)  # up to 0.9 ms late
        tick = pacer.catch_up(now)
        assert tick.missed == 0 and tick.steps == 1
        index += tick.steps
    assert pacer.index == index == 100_000
    assert grid.tau(index) == pytest.approx(100_000 * 0.1, rel=1e-15, abs=0)
    summed = 0.0
    for _ in range(index):
        summed += grid.dtau
    assert abs(summed - 10_000.0) > abs(grid.tau(index) - 10_000.0)   # summing drifts
    assert pacer.deadline_ns(100_000) == 5 * MS + 100_000 * MS


def test_simulated_time_stays_within_one_tick_of_wall_time():
    pacer = Pacer(tick_rate=500.0, start_ns=0)
    grid = TickGrid(0.0, tick_dtau(100.0, 1.0, 500.0))
    rng = random.Random(2)
    now = index = 0
    for _ in range(20_000):
        now = max(now, pacer.next_deadline_ns) + rng.choice([0, 10_000, 1_500_000, 7 * MS])
        index += pacer.catch_up(now).steps
        wall_tau = now * 100.0 / 1e9
        assert -1e-9 <= wall_tau - grid.tau(index) < grid.dtau + 1e-9


def test_a_late_tick_is_caught_up_and_the_skipped_deadlines_counted():
    pacer = Pacer(tick_rate=1000.0, start_ns=0)
    pacer.catch_up(1 * MS)
    tick = pacer.catch_up(4 * MS + 300_000)   # deadlines 2, 3, 4 ms have passed
    assert tick.index == 4
    assert tick.missed == 2 and tick.steps == 3
    assert tick.lateness_ns == 2 * MS + 300_000
    assert pacer.next_deadline_ns == 5 * MS


def test_an_early_wake_up_still_takes_exactly_the_next_tick():
    pacer = Pacer(tick_rate=1000.0, start_ns=0)
    tick = pacer.catch_up(500_000)
    assert (tick.index, tick.missed) == (1, 0)
    assert tick.lateness_ns < 0


def test_retime_keeps_the_phase_of_the_wall_clock_grid():
    pacer = Pacer(tick_rate=1000.0, start_ns=0)
    for k in range(1, 11):
        pacer.catch_up(k * MS)
    pacer.retime(100.0)                # 10 ms per tick from the current tick on
    assert pacer.next_deadline_ns == 20 * MS
    assert pacer.catch_up(20 * MS).index == 1
    assert pacer.next_deadline_ns == 30 * MS


def test_the_grid_starts_again_at_its_anchor():
    grid = TickGrid(anchor=12.5, dtau=0.25)
    assert grid.tau(0) == 12.5 and grid.tau(3) == 13.25
    assert grid.nearest_index(13.26) == 3 and grid.nearest_index(1.0) == 0


@pytest.mark.parametrize('bad', [0.0, -1.0, math.nan, math.inf, 'fast', True])
def test_rates_must_be_finite_positive_numbers(bad):
    with pytest.raises(ValueError):
        Pacer(tick_rate=bad, start_ns=0)
    with pytest.raises(ValueError):
        Pacer(tick_rate=1.0, start_ns=0).retime(bad)
    with pytest.raises(ValueError):
        tick_dtau(100.0, bad, 1000.0)
    if not isinstance(bad, (str, bool)):
        with pytest.raises(ValueError):
            TickGrid(0.0, bad)


def test_tick_stats_rate_percentiles_lateness_and_overruns():
    stats = TickStats(bin_ns=10_000)
    t = 0
    for k in range(1000):
        late = 3 * MS if k == 500 else 20_000
        missed = 2 if k == 500 else 0
        t = k * MS + late
        stats.record(t, late, missed, period_ns=MS)
    total = stats.total()
    assert total.ticks == 1000
    assert total.overruns == 2
    assert total.on_time == 999
    assert total.on_time_fraction == pytest.approx(0.999)
    assert total.max_lateness_ns == 3 * MS
    assert abs(total.p50_period_ns - MS) <= 10_000
    assert abs(total.p99_period_ns - MS) <= 10_000
    assert total.rate == pytest.approx(1000.0, rel=1e-2)


def test_tick_stats_window_restarts():
    stats = TickStats()
    for k in range(10):
        stats.record(k * MS, 0, 0, period_ns=MS)
    first = stats.window()
    assert first.ticks == 10
    stats.record(10 * MS + 5 * MS, 5 * MS, 4, period_ns=MS)
    second = stats.window()
    assert second.ticks == 1 and second.overruns == 4
    assert stats.total().ticks == 11
    assert stats.total().p99_period_ns > 5 * MS
