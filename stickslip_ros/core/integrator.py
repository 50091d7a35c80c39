"""
Exact hybrid (stick/slip) integrator of the decelerated friction system.

The motion is a sequence of smooth phases, sliding (eq. 8) and sticking (eq. 9), each solved
exactly (``phase``), joined at switching points located on the exact solutions (``events``):

* slide -> stick when xi2' reaches 0 (eq. 5) and the passive force (eq. 10) is inside the
  static threshold;
* stick -> slide when the passive force reaches -1 (eq. 6; +1 too in ``bidirectional`` mode).

``forward_only`` is the paper's restriction (eqs. 8-9, sgn xi2' = 1): a stick whose passive
force reaches +1 is kept and reported as ``inadmissible_stick``, as section 3 says the result
must be checked.  ``bidirectional`` is the physical sgn law of eq. (1).

Precision: a phase is restarted at fixed points of its own local clock (``phase``: every
RESTART_STEPS scan steps), and at each phase start the position offset is shifted to xi2, so
that positions near 3e4 never meet the order-one physics; absolute time and the offset are
double-double pairs (``double_double``).  The restart points depend only on the motion, never
on how often ``advance`` is called, so results do not depend on the caller's tick rate.

Bounded work (``budget``): one ``advance`` finishes at most ``max_phases`` phases, and a state
beyond STATE_LIMIT stops the integration (``errors``); ``budget.work_per_tau`` tells beforehand
how many phases and scan steps a unit of tau costs.
"""

import math
from typing import List, Optional, Tuple, Union

import numpy as np

from stickslip_ros.core.budget import (CHATTER_LIMIT, check_outputs, DEFAULT_MAX_PHASES, Work,
                                       work_per_tau)
from stickslip_ros.core.disturbances import Perturbation
from stickslip_ros.core.disturbing import Disturbing
from stickslip_ros.core.double_double import add, difference, Pair, phase_angle
from stickslip_ros.core.drive import DriveState, Ramp
from stickslip_ros.core.energy import (EnergyAccount, EnergyAudit, panel_length, stored_energy,
                                       Stretch)
from stickslip_ros.core.equations import (CONTACT_FORCE, MODE_NAMES, STATE_OUTPUTS, STICK, X_ETA,
                                          XI1, XI1_DOT, XI2, XI2_DOT)
from stickslip_ros.core.errors import IntegrationError, WorkLimitExceeded
from stickslip_ros.core.events import SearchWork, ZERO_TOL
from stickslip_ros.core.kernel import layout as kernel_codes
from stickslip_ros.core.kernel.bridge import CompiledPhases
from stickslip_ros.core.kernel.outputs import uniform_step as compiled_uniform_step
from stickslip_ros.core.model import Parameters
from stickslip_ros.core.phase import SystemCache
from stickslip_ros.core.results import Event, Samples, Snapshot, snapshot_of
from stickslip_ros.core.sampling import Piece, sample
from stickslip_ros.core.stability import initial_state
from stickslip_ros.core.switching import (choose_mode, event_specs, find_end, PhaseEnd,
                                          SETPOINT_TIE, violated_at_start)

_STATE_ROWS = np.array(STATE_OUTPUTS)
_FROM_CONSTRUCTOR = object()


class HybridIntegrator(CompiledPhases, Disturbing):
    """
    Stateful exact integrator: advance to any tau, apply disturbances between calls.

    ``max_phases`` bounds the work of one ``advance`` (None: unbounded); past it the call
    raises ``WorkLimitExceeded``.  Every ``IntegrationError`` leaves the integrator consistent
    at the tau it reached.  ``compiled``: None runs the phases in the compiled kernel where it
    can (``kernel``), False on the numpy path, True insists on the kernel (ValueError where it
    cannot run the parameters); both give the same events.
    """

    def __init__(self, params: Optional[Parameters] = None,
                 perturbation: Optional[Perturbation] = None, audit_energy: bool = True,
                 phase_method: str = 'auto', max_phases: Optional[int] = DEFAULT_MAX_PHASES,
                 compiled: Optional[bool] = None):
        self._params = (params or Parameters()).validate()
        self.phase_method = phase_method
        self.perturbation = perturbation
        self.audit_energy = audit_energy
        self.max_phases = max_phases
        self._systems = SystemCache(phase_method)
        self._compiled = compiled
        self._kernel = self._kernel_phase = None
        self._phase = None
        self._end = self._timed_end = None
        self._end_tau = math.inf
        self._search_work = SearchWork()
        self._phases = 0
        self.reset()

    # ---------------------------------------------------------------- public API

    @property
    def params(self) -> Parameters:
        """Parameters in force."""
        return self._params

    @property
    def tau(self) -> float:
        """Return the current dimensionless time."""
        return self._now

    @property
    def mode(self) -> int:
        """Return the current mode: +1 slip forward, 0 stick, -1 slip backward."""
        return self._mode

    @property
    def drive(self) -> DriveState:
        """Drive state at the start of the current phase."""
        return self._drive

    @property
    def compiled(self) -> bool:
        """Whether the present parameters run in the compiled kernel."""
        return self._pack is not None

    @property
    def work(self) -> Work:
        """Phases finished, scan steps and splits since construction."""
        w = self._search_work
        return Work(self._phases, w.scan_steps, w.splits)

    def reset(self) -> List[Event]:
        """Back to tau = 0 in the trivial solution, eqs. (11)-(13)."""
        p = self._params
        self._choose_path()
        self._tau0 = (0.0, 0.0)
        self._offset = (0.0, 0.0)
        self._s = 0.0
        # the reported time: exactly the tau last advanced to, which the pair tau0 + s may
        # not round to (at a tie it rounds to even), so advance(t) leaves tau == t
        self._now = 0.0
        self._drive = DriveState.initial(p)
        self._restart_ramp()
        self.stick_count = 0
        self._account = EnergyAccount()
        self._inadmissible_reported = False
        self._pending = []
        self._x, self._mode = initial_state(p, self._drive)
        self._energy0 = stored_energy(p, self._x)
        self._start()
        events = []
        if self.perturbation is not None:
            d1, d2, v1, v2 = self.perturbation.kicks(p.model)
            events = self._disturb('perturbation', dx=(d1, d2, v1, v2),
                                   info={'size': self.perturbation.size,
                                         'seed': self.perturbation.seed})
        self._pending = events
        return events

    @property
    def energy(self) -> EnergyAudit:
        """Energy audit from tau = 0 (or the last reset) to now."""
        self._account.flush()
        _, x = self._state_at(self._s)
        audit = self._account.audit
        audit.stored_change = stored_energy(self._params, x) - self._energy0
        return audit

    def snapshot(self) -> Snapshot:
        """Snapshot at the current tau."""
        if self._pack is not None:
            y = self._compiled_point(self._s)
        else:
            y = self._phase.point(self._s).tolist()
        return self._snapshot_from(y, self._now, self._mode)

    def advance(self, tau_end: float, sample_at=None, max_phases=_FROM_CONSTRUCTOR
                ) -> Union[List[Event], Tuple[List[Event], Samples]]:
        """
        Advance to ``tau_end``; return the events in (tau, tau_end].

        With ``sample_at`` (sorted taus within [tau, tau_end]) return (events, Samples) with the
        exact state at those times; a sample at an event time shows the state after it.
        ``max_phases`` overrides the constructor's budget for this call.  An
        ``IntegrationError`` (``WorkLimitExceeded``, ``StateDiverged``) stops the call at the
        tau it reached, carrying the call's events so far; its samples are not returned.
        """
        end = self._end
        if (sample_at is None and end is not None and not self._pending
                and self._now <= tau_end < self._tau_at(end)):
            # within the present phase (a live rig's tick): the first step of the loop below
            s_target = (tau_end - self._tau0[0]) - self._tau0[1]
            self._move_to(min(max(s_target, self._s), end.s))
            self._now = tau_end
            return []
        if not math.isfinite(tau_end):
            raise ValueError(f'tau_end must be finite, got {tau_end}')
        if tau_end < self.tau:
            raise ValueError(f'cannot advance backwards: tau_end={tau_end} < tau={self.tau}')
        limit = self.max_phases if max_phases is _FROM_CONSTRUCTOR else max_phases
        if sample_at is not None:
            sample_at = np.asarray(sample_at, dtype=float)
            if sample_at.size and (np.any(np.diff(sample_at) < 0) or sample_at[0] < self.tau
                                   or sample_at[-1] > tau_end):
                raise ValueError('sample_at must be sorted and lie within [tau, tau_end]')
        events, self._pending = self._pending, []
        pieces = []     # evaluated together at the end (numpy path)
        out = step = None
        if sample_at is not None and self._pack is not None:
            # compiled: samples are evaluated into their rows phase by phase
            out = Samples.allocate(sample_at.size)
            out.tau[:] = sample_at
            step = compiled_uniform_step(sample_at)
        pos = 0
        finished = 0
        zero_length = 0
        python_turn = False     # the kernel stopped before what this loop decides
        try:
            while True:
                if self._end is None:
                    self._search(self._s)     # its search raised before: try it again
                s_end, reason, _ = self._end
                # the phase ends at the time its end event will report (the ramp's end is kept
                # exact): the same time decides whether tau_end is inside and splits the
                # samples, so a sample at an event's time shows the state after it
                tau_at_end = self._tau_at(self._end)
                if tau_end < tau_at_end:
                    if sample_at is not None and pos < sample_at.size:
                        pos = self._take_samples(sample_at, pos, sample_at.size - pos, pieces,
                                                 out, step)
                    s_target = (tau_end - self._tau0[0]) - self._tau0[1]
                    self._move_to(min(max(s_target, self._s), s_end))
                    self._now = tau_end
                    break
                if self._pack is not None and not python_turn:
                    code, finished, zero_length, pos = self._compiled_run(
                        tau_end, limit, finished, zero_length, sample_at, pos, out, step)
                    events.extend(self._kernel.take_events())
                    if code == kernel_codes.STOP_CHATTER:
                        raise self._chatter(events)
                    if code == kernel_codes.STOP_SPLIT_LIMIT:
                        raise self._split_limit([])
                    python_turn = code in (kernel_codes.STOP_BUDGET, kernel_codes.STOP_DIVERGED)
                    continue
                python_turn = False
                if limit is not None and finished >= limit:
                    raise WorkLimitExceeded(
                        f'advance to tau={tau_end!r} finished {finished} phases (max_phases) and '
                        f'stopped at tau={self.tau!r}: these parameters need about '
                        f'{work_per_tau(self._params).phases:.3g} phases per unit tau',
                        tau=self.tau)
                y_end = self._phase.point(s_end)
                if self._phase_system.growth > 0.0:
                    # only a growing mode takes the state beyond STATE_LIMIT (the drive is
                    # bounded, positions are relative): StateDiverged before going there
                    check_outputs(y_end, self._now, MODE_NAMES[self._mode])
                if sample_at is not None and pos < sample_at.size:
                    # O(log n): the samples before this phase's end (which belong to the next)
                    window = sample_at[pos:]
                    k = int(window.searchsorted(tau_at_end, side='left'))
                    if k:
                        pos = self._take_samples(sample_at, pos, k, pieces, out, step)
                self._move_to(s_end)
                zero_length = zero_length + 1 if s_end <= 0.0 else 0
                if zero_length > CHATTER_LIMIT:
                    raise self._chatter(events)
                finished += 1
                self._phases += 1
                events.extend(self._finish(y_end))
        except IntegrationError as exc:
            exc.tau = self.tau
            exc.events[:0] = events
            raise
        if sample_at is None:
            return events
        return events, (out if out is not None else sample(sample_at, pieces))

    def _tau_at(self, end: PhaseEnd) -> float:
        """
        Return the tau at which the phase ends at ``end`` (the ramp's end is kept exact).

        Kept for the present end: a tick inside a phase only compares with it.
        """
        if end is not self._timed_end:
            if end.reason == 'setpoint':
                self._end_tau = self._ramp_end()[0]
            else:
                self._end_tau = add(self._tau0, end.s)[0]
            self._timed_end = end
        return self._end_tau

    def _take_samples(self, sample_at, pos, count, pieces, out, step) -> int:
        """Assign the next ``count`` samples to the current phase; return the next position."""
        if out is not None:
            self._compiled_samples(sample_at, pos, count, step, out)
        else:
            pieces.append(self._piece(count))
        return pos + count

    def _chatter(self, events) -> WorkLimitExceeded:
        return WorkLimitExceeded(f'switching chatter: {CHATTER_LIMIT} zero-length phases at '
                                 f'tau={self.tau!r}: {events[-3:]}', tau=self.tau)

    # ------------------------------------------------------------- phase handling

    def _build(self, mode, x):
        """Return (system, phase) of ``mode`` starting from the full relative state x."""
        system = self._systems.get(self._params, mode)
        theta0 = phase_angle(self._params.alpha, self._tau0)
        eta, eta_dot = self._drive.coefficients(theta0, x[X_ETA])
        return system, system.phase(x[system.state_index], eta, eta_dot, x[XI2], theta0)

    def _event_functions(self, mode, phase):
        """Event functions of a phase: (function, name), each positive while admissible."""
        specs = event_specs(mode, self._params, self._inadmissible_reported)
        return [(phase.function(row, sign, const), name) for row, sign, const, name in specs]

    def _shift_offset(self):
        """Move the position offset to xi2 so that relative positions stay of order one."""
        x = self._x
        shift = x[XI2]
        if shift != 0.0:
            self._offset = add(self._offset, shift)
            x[XI1] -= shift
            x[X_ETA] -= shift
            x[XI2] = 0.0

    def _restart_ramp(self):
        """Remember where the present drive ramp starts: its end is timed from there."""
        self._ramp = Ramp(self._tau0, self._drive.w)

    def _ramp_end(self) -> Optional[Pair]:
        """Return the absolute (hi, lo) time the ramp reaches its setpoint, or None."""
        return self._ramp.end(self._drive)

    def _start(self, happened=()):
        """Shift the offset and start a phase at the current state; find its end."""
        if self._pack is not None:
            self._compiled_start(happened)
            return
        self._begin()
        self._search(happened=happened)

    def _begin(self, built=None):
        """
        Shift the offset and build the phase at the current state (its end not searched yet).

        ``built``: the (system, phase) of the current mode already built from this state.
        """
        self._shift_offset()
        ended = self._phase
        self._phase_system, self._phase = built or self._build(self._mode, self._x)
        if ended is not None and ended is not self._phase:
            ended.release()

    def _search(self, s_from=0.0, happened=()):
        """
        Find the end of the phase built by ``_begin``: first event, restart or setpoint.

        ``s_from`` > 0 goes on with the same phase from there (one of its events ended).  If
        the search raises, the end stays unknown (None) and ``advance`` searches again; the
        error carries the events ``happened`` at this instant.
        """
        if self._pack is not None:
            self._compiled_search(s_from, happened)
            return
        self._end = None
        self._s = s_from
        system = self._phase_system
        self._functions = self._event_functions(self._mode, self._phase)
        end = PhaseEnd(system.restart_length, 'restart', False)
        ramp_end = self._ramp.end(self._drive)
        if ramp_end is not None:
            t_target = difference(ramp_end, self._tau0)
            if t_target <= end.s:
                end = PhaseEnd(max(t_target, 0.0), 'setpoint', False)
        try:
            self._end = find_end(system, self._functions, end, s_from, self._search_work,
                                 self._drive.reaches_target)
        except WorkLimitExceeded as exc:
            raise WorkLimitExceeded(f'{exc} at tau={self._now!r} ({MODE_NAMES[self._mode]})',
                                    tau=self._now, events=happened) from None

    def _move_to(self, s):
        if s > self._s:
            if self.audit_energy:
                if self._pack is not None:
                    self._compiled_audit(self._s, s)
                else:
                    panel = panel_length(self._phase_system.grid_step)
                    self._account.add(Stretch(self._phase, self._s, s, panel, self._params))
            self._s = s

    def _state_at(self, s):
        y = self._phase.point(s)
        return y, y[_STATE_ROWS]

    def _finish(self, y):
        """End the current phase at its end point (outputs y there) and start the next one."""
        s_end, reason, touch = self._end
        if reason == 'inadmissible':
            # forward_only: report once that the passive force reached +1 (section 3) and
            # go on with the same stick phase, now without that check
            self._inadmissible_reported = True
            tau = self._now = max(self._now, add(self._tau0, s_end)[0])
            events = [Event(tau, 'inadmissible_stick', STICK, STICK,
                            self._snapshot_from(y, tau, STICK),
                            {'contact_force': float(y[CONTACT_FORCE])})]
            self._search(s_from=s_end, happened=events)
            return events
        x = y[_STATE_ROWS]
        # the ramp's end is kept exact in absolute time, not as tau0 + s
        self._tau0 = self._ramp_end() if reason == 'setpoint' else add(self._tau0, s_end)
        self._s = 0.0
        # never an ulp before the time already reported (advance(t) may have rounded up)
        self._now = max(self._now, self._tau0[0])
        self._drive = self._drive.advanced(s_end, at_target=(reason == 'setpoint'))
        self._drive = self._ramp.synced(self._drive, self._tau0)
        if self._params.model == 'one_mass':
            x[XI1_DOT] = self._drive.velocity(self._tau0[0])
        self._x = x
        tau = self._now
        before = self._mode
        if reason == 'restart':
            self._start()
            return []
        if reason == 'setpoint':
            kind = 'drive_stop' if not self._drive.running else 'setpoint_reached'
            events = [Event(tau, kind, before, before, self._snapshot_from(y, tau, before),
                            {'drive_velocity': self._drive.w})]
            if before == STICK:
                return events + self._settle(cause=kind, prior=events)
            if abs(x[XI2_DOT]) <= SETPOINT_TIE:
                # a slide that stops with the drive (a mass following it reaches xi2' = 0
                # with it): m is at rest here, and eqs. (5), (9) decide, not rounding's sign
                x[XI2_DOT] = 0.0
                return events + self._settle(cause='zero_velocity', prior=events)
            self._start(happened=events)
            return events
        if reason == 'zero_velocity':
            x[XI2_DOT] = 0.0
        leaving = None
        if reason.startswith('breakaway') and not touch:
            # The stick that would restart here is this one continued: if its threshold
            # function crosses with a clear slope, sticking is inadmissible (eq. 6) without
            # building that phase again.
            functions = self._functions or self._event_functions(self._mode, self._phase)
            f = next(f for f, name in functions if name == reason)
            if f.value_and_derivative(s_end)[1] < -ZERO_TOL:
                leaving = reason
        return self._settle(cause=reason, touch=touch, leaving=leaving)

    def _settle(self, cause, touch=False, leaving=None, prior=()):
        """
        Choose the mode at the current state (eqs. 5, 6, 9) and start it.

        ``leaving``: the name of the stick's event function already known to be violated here.
        ``prior``: events already produced at this instant (carried by a search error).
        """
        if self._pack is not None and not touch and leaving is None:
            return self._compiled_settle(cause, prior)
        self._shift_offset()
        x = self._x
        before = self._mode

        def attempt(mode):
            built = self._build(mode, x)
            specs = event_specs(mode, self._params, self._inadmissible_reported)
            return violated_at_start(built[1], specs), built
        mode, info, built = choose_mode(x[XI2_DOT], leaving, attempt)
        self._mode = mode
        if mode == STICK and before != STICK:
            self.stick_count += 1
            self._inadmissible_reported = False
        # The phase's start decides whether it is inadmissible from the outset, so its end is
        # searched once, with the event functions that then remain.
        self._begin(built)
        tau = self._now
        y = self._phase.point(0.0)
        inadmissible = (mode == STICK and self._params.direction == 'forward_only'
                        and not self._inadmissible_reported
                        and y[CONTACT_FORCE] >= self._params.friction_law.static - ZERO_TOL)
        if inadmissible:
            self._inadmissible_reported = True
        snap = self._snapshot_from(y, tau, mode)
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
        self._search(happened=list(prior) + events)
        return events

    # --------------------------------------------------------------- outputs

    def _snapshot_from(self, y, tau, mode):
        hi, lo = self._offset
        if isinstance(y, np.ndarray):
            y = y.tolist()
        xi1, xi2, xi1_dot, xi2_dot, force, eta, eta_dot = y     # the order of OUTPUTS
        return snapshot_of((float(tau), (xi1 + lo) + hi, (xi2 + lo) + hi, xi1_dot, xi2_dot,
                            (eta + lo) + hi, eta_dot, force, int(mode)))

    def _piece(self, count):
        """Assign the next ``count`` samples to the current phase."""
        return Piece(self._phase, count, self._tau0, self._offset, self._mode)
