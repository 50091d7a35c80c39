"""
A firmware for the device tests: a controller that counts, run in the device process.

ROS-free and physics-free: each tick reports its index and the inputs (plain integers) it
applied, in the order they were submitted, so a test can check the link end to end.
"""

import collections
from dataclasses import dataclass, field
import os
import threading


@dataclass
class Result:
    """What one tick of the counting controller did (the fields the device reads)."""

    index: int
    applied: list
    events: list = field(default_factory=list)
    timing: object = None


class CountingController:
    """Applies the queued integers at each tick; its index counts the grid steps."""

    def __init__(self, tick_rate):
        self.lock = threading.RLock()
        self.tick_rate = tick_rate
        self.index = 0
        self._queue = collections.deque()

    def submit(self, item):
        self._queue.append(item)

    def tick(self, steps=1):
        applied = []
        while self._queue:
            applied.append(self._queue.popleft())
        self.index += steps
        return Result(self.index, applied, events=list(applied))


class Counter:
    """The firmware: ticks its CountingController; calls ``submitted``, ``fail``."""

    priority = 0

    def __init__(self, config, device):
        self.controller = CountingController(config['tick_rate'])
        self.ready = {'pid': os.getpid()}
        self.submitted = 0
        self.closed = False

    def on_tick(self, result):
        return result.index, result.applied

    def submit(self, items):
        for item in items:
            self.controller.submit(item)
        self.submitted += len(items)

    def call(self, name, args):
        if name == 'submitted':
            return self.submitted
        raise ValueError(f'no call {name}')

    def close(self):
        return {'submitted': self.submitted}


def counter(config, device):
    """Return the Counter firmware (the name the device is given)."""
    return Counter(config, device)


def failing(config, device):
    """Refuse to start, as a firmware whose configuration is wrong does."""
    raise ValueError('tick_rate must be > 0')
