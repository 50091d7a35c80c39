"""
What one tick of the rig did: :class:`TickResult`, and how it reports the integrator's events.

The controller (:mod:`stickslip_ros.rig.controller`) fills one per tick; the tick loop hands it
to the front end, which publishes its events and state.  No ROS in here.
"""

import dataclasses
from dataclasses import dataclass, field
from typing import List, Optional

from stickslip_ros.core import Snapshot, STICK
from stickslip_ros.rig.events import MotionEvent, RigEvent, TimingEvent
from stickslip_ros.rig.inputs import Source


def stick_counts(events, count: int) -> list:
    """Return the stick count after each integrator event, starting from ``count``."""
    out = []
    for event in events:
        if event.mode_after == STICK and event.mode_before != STICK:
            count += 1
        out.append(count)
    return out


@dataclass
class TickResult:
    """
    What one tick did: the state at its end and the events on the way there.

    ``applied`` lists the inputs applied in this tick with the tau they took effect at (for the
    session); ``timing`` is set when the tick grid changed (the front end retimes its clock);
    ``snapshot`` is None when the state could not be computed (a fault; see ``events``);
    ``measured`` the instruments' values of the tick by quantity, None while every instrument
    is off (the measured values are the exact ones).
    """

    index: int
    tau: float
    snapshot: Optional[Snapshot]
    events: List[RigEvent] = field(default_factory=list)
    applied: list = field(default_factory=list)
    timing: Optional[TimingEvent] = None
    paused: bool = False
    measured: Optional[dict] = None

    def add_motion(self, events, count_before: int, source: Optional[Source] = None) -> None:
        """Report integrator events; the disturbance event of a topic input names its topic."""
        for event, count in zip(events, stick_counts(events, count_before)):
            topic = source.topic if source is not None and event.kind == 'disturbance' else None
            self.events.append(MotionEvent.from_core(event, count, input_topic=topic))

    def mark_limited(self, first: int, requested: float) -> bool:
        """Say in a limited setpoint's event, from ``first`` on, what was asked for."""
        for i in range(first, len(self.events)):
            event = self.events[i]
            if isinstance(event, MotionEvent) and event.kind == 'disturbance':
                self.events[i] = dataclasses.replace(
                    event, info={**event.info, 'requested': requested})
                return True
        return False

    def add_applied(self, source: Optional[Source], tau: float) -> None:
        """Record that the input from ``source`` took effect at ``tau`` (a topic's only)."""
        if source is not None:
            self.applied.append((source, tau))
