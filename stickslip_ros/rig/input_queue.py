"""
The rig's input queue: typed inputs in arrival order, taken at a tick boundary.

Any thread may :meth:`InputQueue.submit` (a deque append).  A tick takes only the inputs
queued when it began: what arrives meanwhile waits for the next tick, so that a tick's inputs
are exactly what its events record.  Impulses queued one after another are taken together, at
most ``KICK_GROUP`` at once (their velocity changes add and the mode settles once,
``HybridIntegrator.kick_all``): the work of one tick stays bounded, and a group is a constant
of the code, which re-simulation repeats.  No ROS in here.
"""

import collections
import time
from typing import Iterator, Optional

from stickslip_ros.core import Impulse
from stickslip_ros.rig.inputs import Disturb

# Impulses queued one after another are applied together, at most this many at once.
KICK_GROUP = 32


def is_impulse(item) -> bool:
    """Return whether ``item`` is an impulse input (grouped with its neighbours)."""
    return isinstance(item, Disturb) and isinstance(item.disturbance, Impulse)


class InputQueue:
    """Inputs waiting for a tick, in arrival order."""

    def __init__(self):
        self._items = collections.deque()

    def submit(self, item) -> None:
        """Queue an input for the next tick (any thread)."""
        self._items.append(item)

    def __len__(self) -> int:
        """Return the number of inputs waiting."""
        return len(self._items)

    def take(self, budget_s: Optional[float] = None) -> Iterator:
        """
        Yield the inputs queued when called, in order: an input, or a list of impulses.

        ``budget_s`` bounds the wall time from the first input taken to the start of the next
        one (the caller applies each before asking for the next): the first is always taken,
        the rest wait for the next tick, in the same order.  None: every input queued.
        """
        start = time.perf_counter()
        items = self._items
        waiting = len(items)
        first = True
        while waiting:
            if budget_s is not None and not first and time.perf_counter() - start > budget_s:
                return      # the rest at the next tick, in the same order
            first = False
            item = items.popleft()
            waiting -= 1
            if is_impulse(item):
                group = [item]
                while waiting and len(group) < KICK_GROUP and is_impulse(items[0]):
                    group.append(items.popleft())
                    waiting -= 1
                yield group
            else:
                yield item
