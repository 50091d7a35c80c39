"""
Which phase comes next and where it ends: the switching rules of eqs. (5), (6) and (9).

Each mode has event functions, positive while the mode is admissible: sliding, the sliding
velocity sgn(xi2') xi2' (eq. 5: the slide ends where it reaches 0); sticking, the passive
force's distance to the static threshold, F + R_S and R_S - F (eq. 6, R_S = ``law.static``).
``choose_mode`` decides the mode at a switching point, ``find_end`` searches a phase's end.
"""

from functools import lru_cache
from typing import Callable, List, NamedTuple, Optional, Sequence, Tuple

from stickslip_ros.core.equations import (CONTACT_FORCE, SLIP_BACKWARD, SLIP_FORWARD, STICK,
                                          XI2_DOT)
from stickslip_ros.core.event_functions import EventFunction
from stickslip_ros.core.modal_phase import ModeSystem, RESTART_STEPS
from stickslip_ros.core.model import Parameters
from stickslip_ros.core.root_search import (first_event, first_event_on_grid, SearchWork,
                                            starts_admissible)

FIRST_BLOCK = 8        # first block of the block scan (augmented phases), in scan steps
# An event this close before the ramp's end is left to the next phase; a slide this slow at
# the ramp's end (xi2', dimensionless) is a mass that stops with the drive.
SETPOINT_TIE = 1e-12


class EventSpec(NamedTuple):
    """The event function sign * y[row] + const of a phase, and its name."""

    row: int
    sign: float
    const: float
    name: str

    def function(self, phase) -> EventFunction:
        """Return this event function of ``phase``."""
        return phase.function(self.row, self.sign, self.const)


class PhaseEnd(NamedTuple):
    """Where a phase ends: local time, why, and whether its event only touches."""

    s: float
    reason: str     # 'restart', 'setpoint', or the name of an event function
    touch: bool


def event_specs(mode: int, params: Parameters,
                inadmissible_reported: bool) -> Tuple[EventSpec, ...]:
    """
    Event functions of a phase of ``mode``.

    forward_only sticking has 'inadmissible' instead of 'breakaway_backward' (section 3): the
    passive force reaching +R_S is reported once, not acted on.
    """
    if mode != STICK:
        return _SLIDING[mode]
    return _sticking(params.direction, params.friction_law.static, inadmissible_reported)


_SLIDING = {m: (EventSpec(XI2_DOT, float(m), 0.0, 'zero_velocity'),)
            for m in (SLIP_FORWARD, SLIP_BACKWARD)}


@lru_cache(maxsize=64)
def _sticking(direction: str, static: float,
              inadmissible_reported: bool) -> Tuple[EventSpec, ...]:
    specs = [EventSpec(CONTACT_FORCE, 1.0, static, 'breakaway_forward')]      # F + R_S
    if direction == 'bidirectional':
        specs.append(EventSpec(CONTACT_FORCE, -1.0, static, 'breakaway_backward'))  # R_S - F
    elif not inadmissible_reported:
        specs.append(EventSpec(CONTACT_FORCE, -1.0, static, 'inadmissible'))
    return tuple(specs)


def violated_at_start(phase, specs: Sequence[EventSpec]) -> Optional[str]:
    """Name of the first event function that does not start admissible, else None."""
    for row, sign, const, name in specs:
        if name != 'inadmissible' and not starts_admissible(phase.function(row, sign, const)):
            return name
    return None


def choose_mode(xi2_dot: float, leaving: Optional[str],
                attempt: Callable[[int], Tuple[Optional[str], object]]
                ) -> Tuple[int, dict, object]:
    """
    Mode at a switching point (eqs. 5, 6, 9): (mode, what its event carries, its build).

    Sliding goes on while xi2' != 0; at xi2' = 0 m sticks if the passive force is admissible,
    else it slides the way the violated threshold points.  ``attempt(mode)`` builds that mode's
    phase and returns (the event function it violates at its start or None, the build);
    ``leaving`` names the stick's function already known to be violated.
    """
    if abs(xi2_dot) > 0.0:
        return (SLIP_FORWARD if xi2_dot > 0 else SLIP_BACKWARD), {}, None
    built = None
    violated = leaving
    if not leaving:
        violated, built = attempt(STICK)
        if violated is None:
            return STICK, {}, built
    mode = SLIP_FORWARD if violated == 'breakaway_forward' else SLIP_BACKWARD
    slide_violated, built = attempt(mode)
    if slide_violated is not None:
        # Neither phase can start: a numerically degenerate corner; keep sticking.
        return STICK, {'degenerate': True}, None
    return mode, {}, built


def find_end(system: ModeSystem, functions: List[Tuple[EventFunction, str]], end: PhaseEnd,
             s_from: float, work: SearchWork, reaches_target: Callable[[float], bool]
             ) -> PhaseEnd:
    """
    First event of a phase before ``end`` (its restart or the drive ramp's end), else ``end``.

    ``s_from`` > 0 goes on from there (an event of the same phase ended); ``reaches_target(s)``
    tells whether the ramp is on its setpoint after s (an event tied with the ramp's end).
    """
    funcs = [f for f, _ in functions]
    h = system.grid_step
    work.begin()
    grid = system.scan_grid(RESTART_STEPS)
    if grid is not None:
        # modal phase: the whole phase on the system's tabulated grid at once
        hit = first_event_on_grid(funcs, grid, end.s, s_from, work)
    else:
        # Scan in growing blocks: frequent switching costs short scans, quiet sliding long.
        lo, steps, hit = s_from, FIRST_BLOCK, None
        while lo < end.s and hit is None:
            hi = min(lo + steps * h, end.s)
            hit = first_event(funcs, lo, hi, h, work)
            lo, steps = hi, 2 * steps
    if hit is None:
        return end
    if end.reason == 'setpoint' and (end.s - hit.s <= SETPOINT_TIE or reaches_target(hit.s)):
        # the event coincides with the ramp's end (a slide that stops with the drive): the
        # ramp ends first, so the drive stop is reported and the drive switched off, and the
        # next phase starts on the event's boundary and decides it
        return end
    return PhaseEnd(hit.s, functions[hit.index][1], hit.touch)
