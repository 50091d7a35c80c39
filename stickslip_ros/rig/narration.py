"""
What the rig's log says: one line for each thing a person at the rig wants to know.

No ROS in here.  :class:`Narrator` turns the events of each tick into (level, text) lines:
restarts, model, law and setpoint changes, the drive stop, the first stick-slip of a run,
inadmissible sticks, faults, pauses; inputs at most ``burst`` lines per second, the rest
summed up in one line.
"""

import time
from typing import Callable, List

from stickslip_ros.rig.events import (DriveLimitsEvent, FaultEvent, InstrumentEvent,
                                      ModelEvent, MotionEvent, PauseEvent, RejectedEvent,
                                      ResetEvent, RigEvent, TimingEvent)
from stickslip_ros.rig.units import Units


INPUT_TYPES = ('setpoint', 'stop', 'impulse', 'displacement')


def _is_input(event: RigEvent) -> bool:
    """Return whether ``event`` reports an input topic's message (applied or refused)."""
    return isinstance(event, RejectedEvent) or (
        isinstance(event, MotionEvent) and event.kind == 'disturbance'
        and event.info.get('type') in INPUT_TYPES)


class Narrator:
    """Describe rig events for the log, in the node's units."""

    def __init__(self, units: Units, burst: int = 5,
                 clock: Callable[[], float] = time.monotonic):
        self.units = units
        self.burst = burst
        self._clock = clock
        self._second = None
        self._inputs_this_second = 0
        self._unlogged = 0
        self._first_stick_told = False
        self._setpoint = None        # the setpoint last seen in force (None: not yet)

    def _when(self, event: RigEvent) -> str:
        return f't={self.units.seconds(event.tau):.6g} s (tau={event.tau:.10g})'

    def lines(self, events: List[RigEvent]) -> List[tuple]:
        """Return the (level, text) lines for a tick's events."""
        out = []
        now = self._clock()
        second = int(now)
        if second != self._second:
            if self._unlogged:
                out.append(('info', f'... and {self._unlogged} more inputs applied or refused '
                                    'in the last second'))
            self._second, self._inputs_this_second, self._unlogged = second, 0, 0
        for event in events:
            if self._repeated_setpoint(event):
                continue
            if _is_input(event):     # throttled, and not even worded beyond the burst
                self._inputs_this_second += 1
                if self._inputs_this_second > self.burst:
                    self._unlogged += 1
                    continue
            line = self._line(event)
            if line is not None:
                out.append(line)
        return out

    def _repeated_setpoint(self, event: RigEvent) -> bool:
        """
        Return whether ``event`` sets the setpoint already in force (and follow the setpoint).

        ros2_control's hardware interface sends its command every cycle: the same setpoint
        again changes nothing, and is not logged (``~/events`` still reports each).
        """
        if isinstance(event, ResetEvent):
            self._setpoint = event.setpoint
        elif isinstance(event, ModelEvent):
            self._setpoint = event.parameters.get('setpoint')
        elif isinstance(event, MotionEvent) and event.kind == 'disturbance':
            kind = event.info.get('type')
            if kind == 'parameters' and 'setpoint' in (event.info.get('changed') or {}):
                self._setpoint = event.info['changed']['setpoint']
            elif kind == 'setpoint':
                velocity, self._setpoint = self._setpoint, event.info.get('velocity')
                return velocity == self._setpoint and 'requested' not in event.info
        return False

    def _line(self, event: RigEvent):
        """Return (level, text) or None."""
        u = self.units
        if isinstance(event, ResetEvent):
            self._first_stick_told = False
            return ('info', f'reset: the run restarts at tau=0 in the trivial solution, the '
                            f'drive heading for {u.velocity(event.setpoint):.6g} '
                            f'{u.label("velocity")}')
        if isinstance(event, ModelEvent):
            self._first_stick_told = False
            return ('warning', f'model changed to {event.parameters.get("model")}: the run '
                               'restarts at tau=0 in the trivial solution')
        if isinstance(event, TimingEvent):
            return ('info', f'ticks at {event.tick_rate:g} Hz, real_time_factor '
                            f'{event.real_time_factor:g} (dtau={event.dtau:.6g}) from '
                            f'{self._when(event)}')
        if isinstance(event, PauseEvent):
            return ('info', f'{"paused" if event.paused else "resumed"} at {self._when(event)}')
        if isinstance(event, RejectedEvent):
            return ('warning', f'{event.input} refused: {event.reason}')
        if isinstance(event, FaultEvent):
            return ('error', event.reason)
        if isinstance(event, DriveLimitsEvent):
            return ('info', f'drive limits from {self._when(event)}: velocity '
                            f'{event.velocity_limit:g}, acceleration {event.acceleration_limit:g}'
                            ' (dimensionless; 0: none)')
        if isinstance(event, InstrumentEvent):
            changed = ', '.join(f'{k}={v!r}' for k, v in event.changed.items())
            return ('info', f'instrument {event.quantity}: {changed} from {self._when(event)}')
        if isinstance(event, MotionEvent):
            return self._motion(event)
        return None

    def _motion(self, event: MotionEvent):
        u = self.units
        kind = event.kind
        if kind == 'drive_stop':
            return ('info', f'the drive stopped at {self._when(event)}; {event.stick_count} '
                            f'stick phase{"" if event.stick_count == 1 else "s"} so far')
        if kind == 'setpoint_reached':
            return ('info', f'the drive reached its setpoint '
                            f'{u.velocity(event.info.get("drive_velocity", 0.0)):.6g} '
                            f'{u.label("velocity")} at {self._when(event)}')
        if kind == 'stick' and not self._first_stick_told and event.info.get('cause') == \
                'zero_velocity':
            self._first_stick_told = True
            return ('info', 'stick-slip: m sticks for the first time in this run at '
                            f"{self._when(event)} (xi2' reached 0, eq. 5)")
        if kind == 'inadmissible_stick':
            return ('warning', f'the passive force reached +1 during a stick at '
                               f'{self._when(event)}: outside the forward-only model '
                               '(section 3); direction=bidirectional follows it')
        if kind != 'disturbance':
            return None
        kind = event.info.get('type')
        if kind == 'parameters':
            changed = ', '.join(f'{k}={v!r}' for k, v in (event.info.get('changed') or {}).items())
            return ('info', f'parameters in force from {self._when(event)}: {changed}')
        if kind == 'setpoint':
            limited = ''
            if 'requested' in event.info:
                limited = (f' (limited: {u.velocity(event.info["requested"]):.6g} asked, beyond '
                           'drive_velocity_limit)')
            return ('info', f'drive setpoint {u.velocity(event.info["velocity"]):.6g} '
                            f'{u.label("velocity")} from {self._when(event)}{limited}')
        if kind in ('stop', 'impulse', 'displacement'):
            values = ', '.join(f'{k}={v:.6g}' for k, v in event.info.items() if k != 'type')
            return ('info', f'{kind} applied at {self._when(event)}'
                            + (f' ({values}, dimensionless)' if values else ''))
        return None
