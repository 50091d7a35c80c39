"""
Exact hybrid (stick/slip) integrator of the decelerated friction system.

The motion is a sequence of smooth phases, sliding (eq. 8) and sticking (eq. 9), each solved
exactly (``modal_phase``), joined at switching points located on the exact solutions
(``root_search``):

* slide -> stick when xi2' reaches 0 (eq. 5) and the passive force (eq. 10) is inside the
  static threshold;
* stick -> slide when the passive force reaches -1 (eq. 6; +1 too in ``bidirectional`` mode).

``forward_only`` is the paper's restriction (eqs. 8-9, sgn xi2' = 1): a stick whose passive
force reaches +1 is kept and reported as ``inadmissible_stick``, as section 3 says the result
must be checked.  ``bidirectional`` is the physical sgn law of eq. (1).

Precision: a phase is restarted at fixed points of its own local clock (``modal_phase``: every
RESTART_STEPS scan steps), and at each phase start the position offset is shifted to xi2, so
that positions near 3e4 never meet the order-one physics; absolute time and the offset are
double-double pairs (``double_double``).  The restart points depend only on the motion, never
on how often ``advance`` is called, so results do not depend on the caller's tick rate.

The per-phase work (build, search, settle, sample, audit) is a phase engine's
(``engine.PhaseEngine``), chosen once when the integrator is built: the numpy engine
(``compiled=False``, the reference) or the compiled one.  The integrator keeps the orchestration:
the advance loop, where a phase ends and what it reports, disturbances, errors.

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
from stickslip_ros.core.double_double import add
from stickslip_ros.core.drive import DriveState
from stickslip_ros.core.energy import EnergyAccount, EnergyAudit, stored_energy
from stickslip_ros.core.engine import PhaseEngine
from stickslip_ros.core.engine_compiled import CompiledEngine, RowSampler
from stickslip_ros.core.engine_numpy import event_functions, NumpyEngine
from stickslip_ros.core.equations import CONTACT_FORCE, MODE_NAMES, STICK, XI1_DOT, XI2_DOT
from stickslip_ros.core.errors import IntegrationError, WorkLimitExceeded
from stickslip_ros.core.integrator_disturbances import IntegratorDisturbances
from stickslip_ros.core.model import Parameters
from stickslip_ros.core.results import Event, Samples, Snapshot
from stickslip_ros.core.root_search import ZERO_TOL
from stickslip_ros.core.run_state import RunState, STATE_ROWS
from stickslip_ros.core.stability import initial_state
from stickslip_ros.core.switching import SETPOINT_TIE

_FROM_CONSTRUCTOR = object()


def _state_field(name: str) -> property:
    return property(lambda self: getattr(self._state, name),
                    lambda self, value: setattr(self._state, name, value))


class HybridIntegrator(IntegratorDisturbances):
    """
    Stateful exact integrator: advance to any tau, apply disturbances between calls.

    ``max_phases`` bounds the work of one ``advance`` (None: unbounded); past it the call
    raises ``WorkLimitExceeded``.  Every ``IntegrationError`` leaves the integrator consistent
    at the tau it reached.  ``compiled`` chooses the engine: False the numpy engine (the
    reference), None the compiled one, which runs a parameter set the kernel cannot run
    (``kernel``) on the numpy engine, True the compiled one insisting on the kernel
    (ValueError where it cannot run the parameters); they give the same events.
    """

    def __init__(self, params: Optional[Parameters] = None,
                 perturbation: Optional[Perturbation] = None, audit_energy: bool = True,
                 phase_method: str = 'auto', max_phases: Optional[int] = DEFAULT_MAX_PHASES,
                 compiled: Optional[bool] = None):
        self._state = RunState((params or Parameters()).validate(), phase_method,
                               audit_energy)
        self.phase_method = phase_method
        self.perturbation = perturbation
        self.max_phases = max_phases
        self._engine: PhaseEngine = (NumpyEngine(self._state) if compiled is False
                                     else CompiledEngine(self._state, insist=bool(compiled)))
        self._pending = []
        self.reset()

    # ---------------------------------------------------------------- public API

    @property
    def params(self) -> Parameters:
        """Parameters in force."""
        return self._state.params

    @property
    def tau(self) -> float:
        """Return the current dimensionless time."""
        return self._state.now

    @property
    def mode(self) -> int:
        """Return the current mode: +1 slip forward, 0 stick, -1 slip backward."""
        return self._state.mode

    @property
    def drive(self) -> DriveState:
        """Drive state at the start of the current phase."""
        return self._state.drive

    @property
    def compiled(self) -> bool:
        """Whether the present parameters run in the compiled kernel."""
        return self._engine.compiled

    @property
    def audit_energy(self) -> bool:
        """Whether the energy audit is kept."""
        return self._state.audit_energy

    @property
    def stick_count(self) -> int:
        """Stick phases begun since tau = 0 (or the last reset)."""
        return self._state.stick_count

    @property
    def work(self) -> Work:
        """Phases finished, scan steps and splits since construction."""
        w = self._state.search_work
        return Work(self._state.phases, w.scan_steps, w.splits)

    def reset(self) -> List[Event]:
        """Back to tau = 0 in the trivial solution, eqs. (11)-(13)."""
        st = self._state
        p = st.params
        self._engine.adopt()
        st.tau0 = (0.0, 0.0)
        st.offset = (0.0, 0.0)
        st.s = 0.0
        st.now = 0.0
        st.drive = DriveState.initial(p)
        st.restart_ramp()
        st.stick_count = 0
        st.account = EnergyAccount()
        st.inadmissible_reported = False
        self._pending = []
        st.x, st.mode = initial_state(p, st.drive)
        self._energy0 = stored_energy(p, st.x)
        self._engine.start()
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
        st = self._state
        st.account.flush()
        _, x = st.state_at(st.s)
        audit = st.account.audit
        audit.stored_change = stored_energy(st.params, x) - self._energy0
        return audit

    def snapshot(self) -> Snapshot:
        """Snapshot at the current tau."""
        st = self._state
        return st.snapshot_from(self._engine.point(st.s), st.now, st.mode)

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
        st = self._state
        end = st.end
        if (sample_at is None and end is not None and not self._pending
                and st.now <= tau_end < st.tau_at(end)):
            # within the present phase (a live rig's tick): the first step of the loop below
            s_target = (tau_end - st.tau0[0]) - st.tau0[1]
            self._move_to(min(max(s_target, st.s), end.s))
            st.now = tau_end
            return []
        if not math.isfinite(tau_end):
            raise ValueError(f'tau_end must be finite, got {tau_end}')
        if tau_end < self.tau:
            raise ValueError(f'cannot advance backwards: tau_end={tau_end} < tau={self.tau}')
        limit = self.max_phases if max_phases is _FROM_CONSTRUCTOR else max_phases
        sampler = None
        if sample_at is not None:
            sample_at = np.asarray(sample_at, dtype=float)
            if sample_at.size and (np.any(np.diff(sample_at) < 0) or sample_at[0] < self.tau
                                   or sample_at[-1] > tau_end):
                raise ValueError('sample_at must be sorted and lie within [tau, tau_end]')
            sampler = self._engine.sampler(sample_at)
        events, self._pending = self._pending, []
        finished = 0
        zero_length = 0
        integrator_turn = False     # the engine stopped before what this loop decides
        try:
            while True:
                if st.end is None:
                    self._engine.search(st.s)     # its search raised before: try it again
                s_end, reason, _ = st.end
                # the phase ends at the time its end event will report (the ramp's end is kept
                # exact): the same time decides whether tau_end is inside and splits the
                # samples, so a sample at an event's time shows the state after it
                tau_at_end = st.tau_at(st.end)
                if tau_end < tau_at_end:
                    if sampler is not None and sampler.pos < sample_at.size:
                        sampler.take(sample_at.size - sampler.pos)
                    s_target = (tau_end - st.tau0[0]) - st.tau0[1]
                    self._move_to(min(max(s_target, st.s), s_end))
                    st.now = tau_end
                    break
                if not integrator_turn:
                    ran = self._engine.run(tau_end, limit, finished, zero_length, sampler)
                    finished, zero_length = ran.finished, ran.zero_length
                    events.extend(ran.events)
                    if ran.chatter:
                        raise self._chatter(events)
                    integrator_turn = ran.step
                    continue
                integrator_turn = False
                if limit is not None and finished >= limit:
                    raise WorkLimitExceeded(
                        f'advance to tau={tau_end!r} finished {finished} phases (max_phases) and '
                        f'stopped at tau={self.tau!r}: these parameters need about '
                        f'{work_per_tau(st.params).phases:.3g} phases per unit tau',
                        tau=self.tau)
                y_end = st.phase.point(s_end)
                if st.phase_system.growth > 0.0:
                    # only a growing mode takes the state beyond STATE_LIMIT (the drive is
                    # bounded, positions are relative): StateDiverged before going there
                    check_outputs(y_end, st.now, MODE_NAMES[st.mode])
                if sampler is not None and sampler.pos < sample_at.size:
                    # O(log n): the samples before this phase's end (which belong to the next)
                    k = int(sample_at[sampler.pos:].searchsorted(tau_at_end, side='left'))
                    if k:
                        sampler.take(k)
                self._move_to(s_end)
                zero_length = zero_length + 1 if s_end <= 0.0 else 0
                if zero_length > CHATTER_LIMIT:
                    raise self._chatter(events)
                finished += 1
                st.phases += 1
                events.extend(self._finish(y_end))
        except IntegrationError as exc:
            exc.tau = self.tau
            exc.events[:0] = events
            raise
        if sampler is None:
            return events
        return events, sampler.result()

    def _chatter(self, events) -> WorkLimitExceeded:
        return WorkLimitExceeded(f'switching chatter: {CHATTER_LIMIT} zero-length phases at '
                                 f'tau={self.tau!r}: {events[-3:]}', tau=self.tau)

    # ------------------------------------------------------------- phase handling

    def _move_to(self, s):
        st = self._state
        if s > st.s:
            if st.audit_energy:
                self._engine.audit(st.s, s)
            st.s = s

    def _finish(self, y):
        """End the current phase at its end point (outputs y there) and start the next one."""
        st = self._state
        s_end, reason, touch = st.end
        if reason == 'inadmissible':
            # forward_only: report once that the passive force reached +1 (section 3) and
            # go on with the same stick phase, now without that check
            st.inadmissible_reported = True
            tau = st.now = max(st.now, add(st.tau0, s_end)[0])
            events = [Event(tau, 'inadmissible_stick', STICK, STICK,
                            st.snapshot_from(y, tau, STICK),
                            {'contact_force': float(y[CONTACT_FORCE])})]
            self._engine.search(s_from=s_end, happened=events)
            return events
        x = y[STATE_ROWS]
        # the ramp's end is kept exact in absolute time, not as tau0 + s
        st.tau0 = st.ramp_end() if reason == 'setpoint' else add(st.tau0, s_end)
        st.s = 0.0
        # never an ulp before the time already reported (advance(t) may have rounded up)
        st.now = max(st.now, st.tau0[0])
        st.drive = st.drive.advanced(s_end, at_target=(reason == 'setpoint'))
        st.drive = st.ramp.synced(st.drive, st.tau0)
        if st.params.model == 'one_mass':
            x[XI1_DOT] = st.drive.velocity(st.tau0[0])
        st.x = x
        tau = st.now
        before = st.mode
        if reason == 'restart':
            self._engine.start()
            return []
        if reason == 'setpoint':
            kind = 'drive_stop' if not st.drive.running else 'setpoint_reached'
            events = [Event(tau, kind, before, before, st.snapshot_from(y, tau, before),
                            {'drive_velocity': st.drive.w})]
            if before == STICK:
                return events + self._settle(cause=kind, prior=events)
            if abs(x[XI2_DOT]) <= SETPOINT_TIE:
                # a slide that stops with the drive (a mass following it reaches xi2' = 0
                # with it): m is at rest here, and eqs. (5), (9) decide, not rounding's sign
                x[XI2_DOT] = 0.0
                return events + self._settle(cause='zero_velocity', prior=events)
            self._engine.start(happened=events)
            return events
        if reason == 'zero_velocity':
            x[XI2_DOT] = 0.0
        leaving = None
        if reason.startswith('breakaway') and not touch:
            # The stick that would restart here is this one continued: if its threshold
            # function crosses with a clear slope, sticking is inadmissible (eq. 6) without
            # building that phase again.
            functions = st.functions or event_functions(st, st.mode, st.phase)
            f = next(f for f, name in functions if name == reason)
            if f.value_and_derivative(s_end)[1] < -ZERO_TOL:
                leaving = reason
        return self._settle(cause=reason, touch=touch, leaving=leaving)

    def _settle(self, cause, touch=False, leaving=None, prior=()):
        """Choose the mode at the current state (eqs. 5, 6, 9) and start it; its events."""
        return self._engine.settle(cause, touch, leaving, prior)

    # ------------------------------------------------ what tools and tests look inside

    # the run's state, and the engine's steps that the features-only path
    # (``kernel.features``) takes on its own
    _x, _tau0, _offset, _s, _now, _drive, _end, _timed_end, _phase = (
        _state_field(name) for name in ('x', 'tau0', 'offset', 's', 'now', 'drive', 'end',
                                        'timed_end', 'phase'))

    @property
    def _pack(self):
        return getattr(self._engine, 'pack', None)

    @property
    def _kernel(self):
        return getattr(self._engine, 'kernel', None)

    def _ramp_end(self):
        return self._state.ramp_end()

    def _start(self):
        self._engine.start()

    def _build(self, mode, x):
        return NumpyEngine(self._state).build(mode, x)

    def _event_functions(self, mode, phase):
        return event_functions(self._state, mode, phase)

    def _compiled_run(self, tau_end, limit, finished, zero_length, sample_at, pos, out, step):
        sampler = None if sample_at is None else RowSampler(self._state, sample_at, out, step,
                                                            pos)
        code, finished, zero_length = self._engine.run_kernel(tau_end, limit, finished,
                                                              zero_length, sampler)
        return code, finished, zero_length, (pos if sampler is None else sampler.pos)

    def _take_samples(self, sample_at, pos, count, pieces, out, step):
        RowSampler(self._state, sample_at, out, step, pos).take(count)
        return pos + count
