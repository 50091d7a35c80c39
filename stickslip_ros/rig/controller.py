"""
The rig controller: what an input means, in one place, without ROS.

:class:`RigController` owns the exact integrator, the queue of typed inputs
(:mod:`stickslip_ros.rig.inputs`, queued by :mod:`stickslip_ros.rig.input_queue`) applied at
tick boundaries in arrival order, the node-level events (:mod:`stickslip_ros.rig.events`), the
seeded perturbation a reset starts with, and the tick grid (:mod:`stickslip_ros.rig.ticks`).
The live node, ``~/step`` and re-simulation all drive the rig through :meth:`RigController.tick`
(its :class:`stickslip_ros.rig.tick_result.TickResult`), so a session re-simulates through
exactly the code that produced it.  What a real-time rig can integrate is
:mod:`stickslip_ros.rig.workload`'s.

Threads: :meth:`submit` may be called from any thread (a deque append).  :meth:`tick` and
everything that reads or changes the integrator run under :attr:`lock`; a front end that must
stay responsive acquires it with a timeout.
"""

import collections
import math
import threading
from typing import Optional

from stickslip_ros.core import (HybridIntegrator, ParameterChange, Parameters, Perturbation,
                                Setpoint, Snapshot)
from stickslip_ros.rig.events import (ClockEvent, DriveLimitsEvent, FaultEvent,
                                      InstrumentEvent, ModelEvent, MotionEvent, PauseEvent,
                                      RejectedEvent, ResetEvent, TimingEvent)
from stickslip_ros.rig.input_queue import InputQueue, KICK_GROUP
from stickslip_ros.rig.inputs import (Disturb, Pause, Reject, Reset, SetDriveLimits,
                                      SetInstrument, SetParameters, SetPerturbation,
                                      SetPublishClock, SetTiming, Source)
from stickslip_ros.rig.limits import limited
from stickslip_ros.rig.tick_result import stick_counts, TickResult
from stickslip_ros.rig.ticks import TickGrid
from stickslip_ros.rig.units import check_value
from stickslip_ros.rig.workload import MAX_PHASES_PER_SECOND, realtime_reason

# Errors of the integrator that pause the rig instead of ending it.
INTEGRATOR_ERRORS = (RuntimeError, ValueError, ArithmeticError)


def _topic(source: Optional[Source]) -> Optional[str]:
    return source.topic if source is not None else None


class RigController:
    """
    The rig without ROS: integrator, input queue, node-level events, tick grid.

    ``dtau`` is the tau one tick advances, ``tick_rate`` the ticks per wall second (their
    product is the tau per wall second the real-time check uses); ``input_limit`` bounds the
    magnitude of every dimensionless disturbance value; ``input_share`` bounds the wall time a
    tick spends applying inputs, as a fraction of the tick period (the rest wait for the next
    tick, in order; None: no bound, as re-simulation needs); ``publish_clock`` whether a
    tick's messages include /clock; ``instruments`` a
    :class:`stickslip_ros.rig.measurement.Measurement` that measures every tick (None: none);
    ``velocity_limit`` and ``acceleration_limit`` the drive's (:mod:`stickslip_ros.rig.limits`).
    """

    def __init__(self, params: Parameters, dtau: float, tick_rate: float,
                 perturbation: Optional[Perturbation] = None, paused: bool = False,
                 input_limit: float = 1e4, input_share: Optional[float] = None,
                 publish_clock: bool = True, instruments=None, velocity_limit: float = 0.0,
                 acceleration_limit: float = 0.0):
        self.lock = threading.RLock()
        self._queue = InputQueue()
        self._params = params.validate()
        self.start_setpoint = params.setpoint
        self._perturbation = perturbation
        self._paused = bool(paused)
        self.input_limit = float(input_limit)
        self.input_share = input_share
        self.publish_clock = bool(publish_clock)    # whether a tick's messages include /clock
        self.counts = collections.Counter()
        self.fault = ''              # why the integrator stopped, until the run restarts
        self.runs = 0                # runs started: the first, then one per reset or model
        self.tau_advanced = 0.0      # all tau advanced, restarts included (never decreases)
        self._grid = TickGrid(0.0, dtau)
        self._tick_rate = float(tick_rate)
        self._pending = []
        self.instruments = instruments
        self.velocity_limit = float(velocity_limit)
        self.acceleration_limit = float(acceleration_limit)
        self._new_run(self._params)

    # ------------------------------------------------------------------ reading

    @property
    def params(self) -> Parameters:
        """Return the parameters in force."""
        return self._params

    @property
    def perturbation(self) -> Optional[Perturbation]:
        """Return the perturbation the next reset starts with."""
        return self._perturbation

    @property
    def paused(self) -> bool:
        """Return whether the rig holds its tau."""
        return self._paused

    @property
    def grid(self) -> TickGrid:
        """Return the tick grid in force."""
        return self._grid

    @property
    def tick_rate(self) -> float:
        """Return the ticks per wall second the grid is meant for [Hz]."""
        return self._tick_rate

    @property
    def index(self) -> int:
        """Return the index of the last tick on the grid."""
        return self._index

    @property
    def tau(self) -> float:
        """Return the rig's dimensionless time."""
        return self._rig.tau

    @property
    def stick_count(self) -> int:
        """Return the stick phases entered since the start or the last reset."""
        return self._rig.stick_count

    @property
    def queued(self) -> int:
        """Return the number of inputs waiting for a tick."""
        return len(self._queue)

    # ---------------------------------------------------------------- inputs

    def submit(self, item) -> None:
        """Queue an input for the next tick (any thread)."""
        self._queue.submit(item)

    # ------------------------------------------------------------------ ticks

    def tick(self, steps: int = 1, while_paused: bool = False, until: Optional[float] = None,
             to: Optional[float] = None, all_queued: bool = False) -> TickResult:
        """
        Apply the queued inputs at the present tau, then advance ``steps`` ticks of the grid.

        A paused rig holds its tau (``while_paused``: it advances, as ``~/step`` asks); a tick
        that restarts the run (reset, model change) holds at tau = 0 so that the restart's state
        is published.  Re-simulation replaces ``steps``: ``until`` advances to the tick of the
        grid nearest to that tau (the grid as the inputs left it); ``to`` advances to exactly
        that tau, off the grid (a batch run's samples).  ``all_queued``: every input queued is
        applied, whatever the tick's share for inputs (a service's tick, whose answer reports
        them).  Call it under :attr:`lock`.
        """
        result = TickResult(index=self._index, tau=self.tau, snapshot=None)
        self._take_pending(result)
        restarted = self._apply_queued(result, all_queued)
        if to is not None:
            if to > self.tau:
                self._advance(to, result)
            steps = 0
        elif until is not None:
            steps = self._grid.nearest_index(until) - self._index
        if steps > 0 and (while_paused or not self._paused) and not restarted:
            index = self._index + steps
            if self._advance(self._grid.tau(index), result):
                self._index = index     # (a fault stops between ticks: the index stays)
        result.index, result.tau, result.paused = self._index, self.tau, self._paused
        result.snapshot = self._snapshot(result)
        if result.snapshot is not None and self.instruments is not None:
            measured = self.instruments.measure(result.snapshot, self._params)
            if not self.instruments.exact:
                result.measured = measured
        return result

    def _take_pending(self, result: TickResult) -> None:
        """Report the events of a new run's start (its perturbation) with this tick."""
        result.events.extend(self._pending)
        self._pending = []

    def _snapshot(self, result: TickResult) -> Optional[Snapshot]:
        try:
            snapshot = self._rig.snapshot()
        except INTEGRATOR_ERRORS as exc:
            self._fault(f'no state at tau={self.tau!r}: {exc}', result)
            return None
        values = (snapshot.xi1, snapshot.xi2, snapshot.xi1_dot, snapshot.xi2_dot,
                  snapshot.eta, snapshot.eta_dot, snapshot.contact_force)
        if not all(math.isfinite(v) for v in values):
            self._fault(f'non-finite state at tau={snapshot.tau!r}', result)
            return None
        return snapshot

    def _advance(self, target: float, result: TickResult) -> bool:
        """Advance the integrator to ``target``; return False on a fault."""
        before, tau = self._rig.stick_count, self.tau
        try:
            events = self._rig.advance(target)
        except INTEGRATOR_ERRORS as exc:
            self._fault(f'integrator failed at tau={self.tau!r}: {exc}', result)
            return False
        finally:
            self.tau_advanced += self.tau - tau
        result.add_motion(events, before)
        return True

    def _fault(self, reason: str, result: TickResult) -> None:
        self._paused = True
        self.counts['integrator_errors'] += 1
        self.fault = reason + '; paused (call ~/reset)'
        result.events.append(FaultEvent(tau=self.tau, stick_count=self.stick_count,
                                        reason=self.fault))

    def _apply_queued(self, result: TickResult, all_queued: bool = False) -> bool:
        """Apply queued inputs in order; return whether the run restarted at tau = 0."""
        restarted = False
        budget = (None if self.input_share is None or all_queued
                  else self.input_share / self._tick_rate)
        for item in self._queue.take(budget):
            if isinstance(item, list):
                self._apply_kicks(item, result)
            else:
                restarted |= self._apply(item, result)
        return restarted

    def _apply_kicks(self, group: list, result: TickResult) -> None:
        """Apply impulses queued one after another, together (``kick_all``: one settle)."""
        tau = self.tau
        reasons, kicks, kicked = {}, [], []
        for i, item in enumerate(group):
            reason = self._input_reason(item)
            if reason is None:
                kicks.append((item.disturbance.d_xi1_dot, item.disturbance.d_xi2_dot))
                kicked.append(i)
            else:
                reasons[i] = reason
        events, counts = [], []
        if kicks:
            before = self._rig.stick_count
            try:
                events, refused = self._rig.kick_all(kicks)
            except ValueError as exc:
                refused = dict.fromkeys(range(len(kicks)), str(exc))
            for k, reason in refused.items():
                reasons[kicked[k]] = reason
            counts = stick_counts(events, before)
        applied = iter(zip(events, counts))
        state = events[0].snapshot.as_dict() if events else None   # the kicks' one instant
        for i, item in enumerate(group):
            if i in reasons:
                self._reject(item, reasons[i], result, tau)
                continue
            event, count = next(applied)
            result.events.append(MotionEvent.from_core(
                event, count, input_topic=_topic(item.source), state=state))
            self.counts['inputs_applied'] += 1
            result.add_applied(item.source, tau)
        # the settle's events, after the kicks'
        result.events.extend(MotionEvent.from_core(event, count) for event, count in applied)

    def _apply(self, item, result: TickResult) -> bool:
        """Apply one input at the present tau; return whether it restarted the run."""
        tau = self.tau
        if isinstance(item, Disturb):
            reason = self._input_reason(item)
            if reason is None:
                before = self._rig.stick_count
                disturbance, requested = item.disturbance, None
                if isinstance(disturbance, Setpoint):
                    velocity = limited(disturbance.velocity, self.velocity_limit)
                    if velocity != disturbance.velocity:
                        requested = disturbance.velocity
                        disturbance = Setpoint(velocity=velocity)
                try:
                    events = disturbance.apply(self._rig)
                except ValueError as exc:
                    reason = str(exc)
                else:
                    first = len(result.events)
                    result.add_motion(events, before, item.source)
                    if isinstance(disturbance, Setpoint):
                        self._params = self._params.replace(setpoint=disturbance.velocity)
                    if requested is not None and result.mark_limited(first, requested):
                        self.counts['setpoints_limited'] += 1
                    self.counts['inputs_applied'] += 1
                    result.add_applied(item.source, tau)
                    return False
            item = Reject(item.name, reason, item.source)
        if isinstance(item, Reject):
            self._reject(item, item.reason, result, tau)
            return False
        if isinstance(item, SetParameters):
            params = item.params
            if params is None:
                params = ParameterChange(changed=item.changed).parameters(self._params)
            return self._set_parameters(params, result)
        if isinstance(item, Reset):
            setpoint = self.start_setpoint if item.setpoint is None else item.setpoint
            before = self._rig.snapshot()
            self._params = self._params.replace(setpoint=setpoint)
            self._new_run(self._params)
            after = self._rig.snapshot()
            result.events.append(ResetEvent(
                tau=0.0, tau_before=before.tau, mode_before=before.mode_name,
                mode_after=after.mode_name, perturbation=self._perturbation_record(),
                setpoint=setpoint, state=after.as_dict()))
            self._take_pending(result)
            return True
        if isinstance(item, SetTiming):
            self._grid = TickGrid(tau, item.dtau)
            self._tick_rate = item.tick_rate
            self._index = 0
            result.timing = TimingEvent(tau=tau, stick_count=self.stick_count,
                                        tick_rate=item.tick_rate,
                                        real_time_factor=item.real_time_factor, dtau=item.dtau)
            result.events.append(result.timing)
            return False
        if isinstance(item, SetInstrument):
            if self.instruments is not None:
                try:
                    spec = self.instruments.configure(item.quantity, tau, item.settings)
                except ValueError as exc:
                    self._reject(item, str(exc), result, tau)
                    return False
                result.events.append(InstrumentEvent(
                    tau=tau, stick_count=self.stick_count, quantity=item.quantity,
                    changed=dict(item.settings), spec=vars(spec).copy()))
            return False
        if isinstance(item, SetDriveLimits):
            self.velocity_limit = item.velocity_limit
            self.acceleration_limit = item.acceleration_limit
            result.events.append(DriveLimitsEvent(
                tau=tau, stick_count=self.stick_count, velocity_limit=item.velocity_limit,
                acceleration_limit=item.acceleration_limit))
            return False
        if isinstance(item, SetPerturbation):
            self._perturbation = item.perturbation
            return False
        if isinstance(item, SetPublishClock):
            if item.publish_clock != self.publish_clock:
                self.publish_clock = item.publish_clock
                result.events.append(ClockEvent(tau=tau, stick_count=self.stick_count,
                                                publish_clock=item.publish_clock))
            return False
        if isinstance(item, Pause):
            if item.paused != self._paused:
                if not item.paused and self._unapplied and not self._apply_held(result):
                    return False    # still faulted, still paused
                self._paused = item.paused
                # after a fault the rig may have stopped between two ticks of the grid
                self._index = max(self._index, math.ceil((tau - self._grid.anchor)
                                                         / self._grid.dtau - 1e-9))
                result.events.append(PauseEvent(tau=tau, stick_count=self.stick_count,
                                                paused=item.paused))
            return False
        raise TypeError(f'not a rig input: {item!r}')

    def _input_reason(self, item: Disturb) -> Optional[str]:
        for name, value in item.disturbance.info().items():
            reason = check_value(f'{item.name} {name}', value, self.input_limit)
            if reason is not None:
                return reason
        return None

    def _reject(self, item, reason: str, result: TickResult, tau: float) -> None:
        self.counts['inputs_rejected'] += 1
        result.events.append(RejectedEvent(tau=tau, stick_count=self.stick_count,
                                           input=item.name, reason=reason,
                                           input_topic=_topic(item.source)))
        result.add_applied(item.source, tau)

    def _set_parameters(self, params: Parameters, result: TickResult) -> bool:
        old = self._params
        changed = {k: v for k, v in params.as_dict().items() if old.as_dict()[k] != v}
        if not changed:
            return False
        self.counts['parameter_changes'] += 1
        self._params = params
        if 'model' in changed:
            tau_before = self.tau
            self._new_run(params)
            result.events.append(ModelEvent(
                tau=0.0, tau_before=tau_before, parameters=params.as_dict(),
                perturbation=self._perturbation_record(), state=self._rig.snapshot().as_dict()))
            self._take_pending(result)
            return True
        if self.fault:
            # A faulted state takes no change (it may be beyond any limit): the parameters are
            # those of the next run, or applied when the rig is resumed.
            self._unapplied = True
            return False
        if not self._apply_to_integrator(params, set(changed) == {'setpoint'}, result,
                                         str(changed)):
            self._unapplied = True     # in force from the next run (~/reset)
        return False

    def _apply_to_integrator(self, params: Parameters, setpoint_only: bool,
                             result: TickResult, what: str) -> bool:
        """Put ``params`` in force in the run; on failure fault (paused) and return False."""
        before = self._rig.stick_count
        try:
            if setpoint_only:
                events = self._rig.set_setpoint(params.setpoint)
            else:
                events = self._rig.set_parameters(params)
        except INTEGRATOR_ERRORS as exc:
            self._fault(f'parameters {what} could not be applied: {exc}', result)
            return False
        result.add_motion(events, before)
        return True

    def _apply_held(self, result: TickResult) -> bool:
        """Put the parameters set while faulted in force before resuming; False if refused."""
        if not self._apply_to_integrator(self._params, False, result, 'set while faulted'):
            return False
        self._unapplied = False
        return True

    # ------------------------------------------------------------------ runs

    def _new_run(self, params: Parameters) -> None:
        """Start the run of ``params`` at tau = 0 in the trivial solution, grid from 0."""
        # No energy audit: the rig never reports it, and its batched integration would make
        # one tick in a thousand slow.
        self._rig = HybridIntegrator(params, perturbation=self._perturbation,
                                     audit_energy=False)
        self._grid = TickGrid(0.0, self._grid.dtau)
        self._index = 0
        self.fault = ''
        self._unapplied = False      # parameters set but not yet in the run's integrator
        self.runs += 1
        if self.instruments is not None:
            self.instruments.restart()
        # The perturbation's events come with the first tick of the run.
        self._pending = [MotionEvent.from_core(e, 0) for e in self._rig.advance(0.0)]

    def _perturbation_record(self) -> Optional[dict]:
        p = self._perturbation
        return None if p is None else p.as_dict()


# What the front ends import from here: the real-time check and the impulse group are the
# controller's rules, kept in modules of their own.
__all__ = ['INTEGRATOR_ERRORS', 'KICK_GROUP', 'MAX_PHASES_PER_SECOND', 'realtime_reason',
           'RigController', 'stick_counts', 'TickResult']
