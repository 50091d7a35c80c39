"""
The numpy phase engine: phases in modal form or by the augmented exponential, searched in Python.

The reference engine (``HybridIntegrator(compiled=False)``), which the compiled one is tested
against: phases from ``modal_phase``, their event functions and the switching rules from
``switching``, the search of ``root_search``, samples evaluated together at the end of a call
(``sampling``), the energy audit in batches (``energy``).  It runs every parameter set.
"""

from typing import List, Optional, Sequence

import numpy as np

from stickslip_ros.core.double_double import difference, phase_angle
from stickslip_ros.core.energy import panel_length, Stretch
from stickslip_ros.core.engine import Ran, Sampler
from stickslip_ros.core.equations import CONTACT_FORCE, MODE_NAMES, STICK, X_ETA, XI2, XI2_DOT
from stickslip_ros.core.errors import WorkLimitExceeded
from stickslip_ros.core.results import Event, Samples
from stickslip_ros.core.root_search import ZERO_TOL
from stickslip_ros.core.run_state import RunState
from stickslip_ros.core.sampling import Piece, sample
from stickslip_ros.core.switching import (choose_mode, event_specs, find_end, PhaseEnd,
                                          violated_at_start)


def event_functions(state: RunState, mode: int, phase) -> list:
    """Event functions of a phase of ``mode``: (function, name), each positive while admissible."""
    specs = event_specs(mode, state.params, state.inadmissible_reported)
    return [(phase.function(row, sign, const), name) for row, sign, const, name in specs]


class PieceSampler:
    """Samples assigned to phases as ``sampling.Piece``s, evaluated together at the end."""

    def __init__(self, state: RunState, sample_at: np.ndarray):
        self.at = sample_at
        self.pos = 0
        self._state = state
        self._pieces = []

    def take(self, count: int) -> None:
        """Assign the next ``count`` samples to the present phase."""
        st = self._state
        self._pieces.append(Piece(st.phase, count, st.tau0, st.offset, st.mode))
        self.pos += count

    def result(self) -> Samples:
        """Return the samples, all assigned."""
        return sample(self.at, self._pieces)


class NumpyEngine:
    """The numpy ``PhaseEngine`` of one integrator's ``RunState``."""

    compiled = False

    def __init__(self, state: RunState):
        self.state = state

    def adopt(self) -> None:
        """Take up the parameters of the state: the numpy engine runs any."""

    def build(self, mode: int, x):
        """Return (system, phase) of ``mode`` starting from the full relative state x."""
        st = self.state
        system = st.systems.get(st.params, mode)
        theta0 = phase_angle(st.params.alpha, st.tau0)
        eta, eta_dot = st.drive.coefficients(theta0, x[X_ETA])
        return system, system.phase(x[system.state_index], eta, eta_dot, x[XI2], theta0)

    def begin(self, built=None) -> None:
        """
        Shift the offset and build the phase at the present state (its end not searched yet).

        ``built``: the (system, phase) of the present mode already built from this state.
        """
        st = self.state
        st.shift_offset()
        ended = st.phase
        st.phase_system, st.phase = built or self.build(st.mode, st.x)
        if ended is not None and ended is not st.phase:
            ended.release()

    def start(self, happened: Sequence[Event] = ()) -> None:
        """Build the phase of the present mode at the present state and search its end."""
        self.begin()
        self.search(happened=happened)

    def search(self, s_from: float = 0.0, happened: Sequence[Event] = ()) -> None:
        """
        Find the end of the phase built by ``begin``: first event, restart or setpoint.

        ``s_from`` > 0 goes on with the same phase from there (one of its events ended).  If
        the search raises, the end stays unknown (None) and ``advance`` searches again; the
        error carries the events ``happened`` at this instant.
        """
        st = self.state
        st.end = None
        st.s = s_from
        system = st.phase_system
        st.functions = event_functions(st, st.mode, st.phase)
        end = PhaseEnd(system.restart_length, 'restart', False)
        ramp_end = st.ramp_end()
        if ramp_end is not None:
            t_target = difference(ramp_end, st.tau0)
            if t_target <= end.s:
                end = PhaseEnd(max(t_target, 0.0), 'setpoint', False)
        try:
            st.end = find_end(system, st.functions, end, s_from, st.search_work,
                              st.drive.reaches_target)
        except WorkLimitExceeded as exc:
            raise WorkLimitExceeded(f'{exc} at tau={st.now!r} ({MODE_NAMES[st.mode]})',
                                    tau=st.now, events=list(happened)) from None

    def settle(self, cause: str, touch: bool = False, leaving: Optional[str] = None,
               prior: Sequence[Event] = ()) -> List[Event]:
        """
        Choose the mode at the present state (eqs. 5, 6, 9) and start it.

        ``leaving``: the name of the stick's event function already known to be violated here.
        ``prior``: events already produced at this instant (carried by a search error).
        """
        st = self.state
        st.shift_offset()
        x = st.x
        before = st.mode

        def attempt(mode):
            built = self.build(mode, x)
            specs = event_specs(mode, st.params, st.inadmissible_reported)
            return violated_at_start(built[1], specs), built
        mode, info, built = choose_mode(x[XI2_DOT], leaving, attempt)
        st.mode = mode
        if mode == STICK and before != STICK:
            st.stick_count += 1
            st.inadmissible_reported = False
        # The phase's start decides whether it is inadmissible from the outset, so its end is
        # searched once, with the event functions that then remain.
        self.begin(built)
        tau = st.now
        y = st.phase.point(0.0)
        p = st.params
        inadmissible = (mode == STICK and p.direction == 'forward_only'
                        and not st.inadmissible_reported
                        and y[CONTACT_FORCE] >= p.friction_law.static - ZERO_TOL)
        if inadmissible:
            st.inadmissible_reported = True
        snap = st.snapshot_from(y, tau, mode)
        events = []
        if mode != before:
            kind = MODE_NAMES[mode]
            if before != STICK and mode != STICK:
                info['reversal'] = True
            if touch:
                info['touch'] = True
            events.append(Event(tau, kind, before, mode, snap, {'cause': cause, **info}))
        elif cause == 'zero_velocity':
            events.append(Event(tau, 'touch', before, mode, snap, {'cause': cause, **info}))
        if inadmissible:
            events.append(Event(tau, 'inadmissible_stick', mode, mode, snap,
                                {'contact_force': float(y[CONTACT_FORCE])}))
        self.search(happened=list(prior) + events)
        return events

    def point(self, s: float) -> Sequence[float]:
        """Return the outputs of the present phase at local time ``s``."""
        return self.state.phase.point(s).tolist()

    def audit(self, sa: float, sb: float) -> None:
        """Queue [sa, sb] of the present phase for the energy integrals (Gauss panels)."""
        st = self.state
        panel = panel_length(st.phase_system.grid_step)
        st.account.add(Stretch(st.phase, sa, sb, panel, st.params))

    def sampler(self, sample_at: np.ndarray) -> Sampler:
        """Return the sampler of one ``advance``: pieces evaluated together at its end."""
        return PieceSampler(self.state, sample_at)

    def run(self, tau_end: float, limit: Optional[int], finished: int, zero_length: int,
            sampler: Optional[Sampler]) -> Ran:
        """Run no phase on its own: the integrator finishes each."""
        return Ran([], finished, zero_length, False, True)
