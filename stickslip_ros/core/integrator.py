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

Precision: phases are restarted ("rebased") at fixed points of their own local clock (every 512
scan steps) with all positions taken relative to a moving offset, so that positions near 3e4
never meet the order-one physics; absolute time and the offset are kept as two doubles.  The
restart points depend only on the motion, never on how often ``advance`` is called, so results
do not depend on the caller's tick rate.
"""

from dataclasses import dataclass, field, fields
import math

import numpy as np

from stickslip_ros.core.disturbances import Perturbation
from stickslip_ros.core.drive import DriveState
from stickslip_ros.core.events import first_event, first_event_on_grid, starts_admissible, ZERO_TOL
from stickslip_ros.core.model import Parameters
from stickslip_ros.core.phase import (CONTACT_FORCE, ETA, ETA_DOT, ModeSystem, N_OUT, OUTPUTS,
                                      piecewise_outputs, SLIP_BACKWARD, SLIP_FORWARD, STICK, XI1,
                                      XI1_DOT, XI2, XI2_DOT)

MODE_NAMES = {SLIP_FORWARD: 'slip_forward', STICK: 'stick', SLIP_BACKWARD: 'slip_backward'}
REBASE_STEPS = 512
FIRST_BLOCK = 8
# Audit intervals integrated together (vectorised); bounds what a long-running rig holds.
AUDIT_BATCH = 1024
SAMPLE_CHUNK = 32768   # samples evaluated together
SETPOINT_TIE = 1e-12   # an event this close before the ramp's end is left to the next phase
X_ETA = 4  # index of the drive position in the full state [xi1, xi2, xi1_dot, xi2_dot, eta]
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)
# the outputs that are positions (the offset is added to them when sampled)
_POSITION_ROWS = [XI1, XI2, ETA]
_STATE_ROWS = np.array([XI1, XI2, XI1_DOT, XI2_DOT, ETA])   # outputs -> full state


def _uniform_step(taus):
    """
    Step of a uniform grid (to a few ulp of its largest tau), else None.

    On such a grid the samples of a phase are evaluated at its first sample plus j * step,
    which differs from the stored tau by no more than the rounding of tau itself.
    """
    if taus.size < 16:
        return None
    step = (taus[-1] - taus[0]) / (taus.size - 1)
    ideal = taus[0] + step * np.arange(taus.size)
    tolerance = 8.0 * np.finfo(float).eps * max(abs(taus[0]), abs(taus[-1]), step)
    return step if np.max(np.abs(taus - ideal)) <= tolerance else None


def _two_sum(a, b):
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


# 2 pi in three parts (Cody-Waite): k * C1 and k * C2 are exact for every k that occurs.
_TWO_PI_1, _TWO_PI_2, _TWO_PI_3 = 6.283185303211212, 3.968374073792802e-09, 2.4492935982947064e-16


def _two_product(a, b):
    """Return p, e with p + e == a * b exactly (Veltkamp split, no fma needed)."""
    p = a * b
    c = 134217729.0 * a
    ah = c - (c - a)
    al = a - ah
    c = 134217729.0 * b
    bh = c - (c - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def phase_angle(alpha, pair):
    """
    Return alpha * (hi + lo) reduced to about [-pi, pi], accurate to a few ulp of pi.

    At tau ~ 7500 the plain product alpha * tau is off by 1e-12 rad; reduced first, the
    harmonic keeps its phase to 1e-16 however long the run.
    """
    p, e = _two_product(alpha, pair[0])
    k = round(p / (_TWO_PI_1 + _TWO_PI_2))
    return (((p - k * _TWO_PI_1) - k * _TWO_PI_2) - k * _TWO_PI_3) + (e + alpha * pair[1])


def _add(pair, x):
    """(hi, lo) + x as a normalised pair."""
    hi, lo = _two_sum(pair[0], x)
    return _two_sum(hi, lo + pair[1])


@dataclass(frozen=True)
class Snapshot:
    """State of the system at one instant (dimensionless, absolute positions)."""

    tau: float
    xi1: float
    xi2: float
    xi1_dot: float
    xi2_dot: float
    eta: float
    eta_dot: float
    contact_force: float
    mode: int

    @property
    def mode_name(self):
        """'stick', 'slip_forward' or 'slip_backward'."""
        return MODE_NAMES[self.mode]

    def as_dict(self):
        """Plain dict of the fields."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


SAMPLE_FIELDS = ('tau', 'xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'eta', 'eta_dot', 'contact_force',
                 'mode')


@dataclass
class Samples:
    """A sampled trajectory: one numpy array per quantity."""

    tau: np.ndarray
    xi1: np.ndarray
    xi2: np.ndarray
    xi1_dot: np.ndarray
    xi2_dot: np.ndarray
    eta: np.ndarray
    eta_dot: np.ndarray
    contact_force: np.ndarray
    mode: np.ndarray

    @classmethod
    def empty(cls):
        """No samples."""
        return cls(*([np.zeros(0)] * 8 + [np.zeros(0, dtype=np.int8)]))

    @classmethod
    def allocate(cls, n):
        """
        Uninitialised arrays for n samples: rows of one block, tau then the phase outputs.

        The outputs in the order of ``phase.OUTPUTS``, so that they are evaluated in place.
        """
        data = np.empty((1 + N_OUT, n))
        rows = dict(zip(OUTPUTS, data[1:]))
        return cls(tau=data[0], mode=np.empty(n, dtype=np.int8), **rows)

    @classmethod
    def concatenate(cls, parts):
        """Join several Samples in order."""
        parts = list(parts)
        if not parts:
            return cls.empty()
        if len(parts) == 1:
            return parts[0]
        return cls(*[np.concatenate([getattr(p, name) for p in parts])
                     for name in SAMPLE_FIELDS])

    def __len__(self):
        return len(self.tau)

    def as_dict(self):
        """Return a dict of arrays."""
        return {name: getattr(self, name) for name in SAMPLE_FIELDS}


@dataclass(frozen=True)
class Event:
    """A switching point or another discrete happening, at its exact tau."""

    tau: float
    kind: str
    mode_before: int
    mode_after: int
    snapshot: Snapshot
    info: dict = field(default_factory=dict)

    def as_dict(self):
        """JSON-friendly dict."""
        return {'tau': self.tau, 'kind': self.kind,
                'mode_before': MODE_NAMES[self.mode_before],
                'mode_after': MODE_NAMES[self.mode_after],
                'state': self.snapshot.as_dict(), **self.info}


@dataclass
class EnergyAudit:
    """Energy balance: drive work + disturbance work = stored change + dissipation."""

    drive_work: float = 0.0
    disturbance_work: float = 0.0
    stored_change: float = 0.0
    damper_dissipation: float = 0.0
    friction_dissipation: float = 0.0

    @property
    def residual(self):
        """Imbalance of the energy equation (zero for an exact integration)."""
        return (self.drive_work + self.disturbance_work - self.stored_change
                - self.damper_dissipation - self.friction_dissipation)

    @property
    def relative_residual(self):
        """Residual relative to the largest term of the balance."""
        scale = max(abs(self.drive_work), abs(self.disturbance_work), abs(self.stored_change),
                    abs(self.damper_dissipation), abs(self.friction_dissipation), 1e-300)
        return abs(self.residual) / scale


def trivial_solution(params):
    """
    Coefficients of the trivial solution eq. (11): xi_iP(tau) = c0 + c1 tau + c2 tau**2.

    Derived, not copied: it is the polynomial particular solution of the sliding system
    eq. (8) under the unperturbed drive (u = 0).  Returns a (4, 3) array for
    [xi1, xi2, xi1', xi2'] (for the one-mass model xi1 is the drive).
    """
    p = params.replace(u=0.0)
    direction = SLIP_BACKWARD if p.v < 0 else SLIP_FORWARD
    system = ModeSystem(p, direction)
    eta, eta_dot = DriveState.initial(p).coefficients(0.0, 0.0)
    Q = system.particular_outputs(eta, eta_dot)
    return np.array([Q[XI1, :3], Q[XI2, :3], Q[XI1_DOT, :3], Q[XI2_DOT, :3]])


class HybridIntegrator:
    """Stateful exact integrator: advance to any tau, apply disturbances between calls."""

    def __init__(self, params=None, perturbation=None, audit_energy=True, phase_method='auto'):
        self._params = (params or Parameters()).validate()
        self.phase_method = phase_method
        self.perturbation = perturbation
        self.audit_energy = audit_energy
        self._systems = {}
        self._system_params, self._systems_now = None, {}
        self._phase = None
        self.reset()

    # ---------------------------------------------------------------- public API

    @property
    def params(self):
        """Parameters in force."""
        return self._params

    @property
    def tau(self):
        """Return the current dimensionless time."""
        return self._now

    @property
    def mode(self):
        """Return the current mode: +1 slip forward, 0 stick, -1 slip backward."""
        return self._mode

    @property
    def drive(self):
        """Drive state at the start of the current phase."""
        return self._drive

    def reset(self):
        """Back to tau = 0 in the trivial solution, eqs. (11)-(13)."""
        p = self._params
        self._tau0 = (0.0, 0.0)
        self._offset = (0.0, 0.0)
        self._s = 0.0
        # the reported time: exactly the tau last advanced to, which the pair tau0 + s may
        # not round to (at a tie it rounds to even), so advance(t) leaves tau == t
        self._now = 0.0
        self._drive = DriveState.initial(p)
        self._restart_ramp()
        self.stick_count = 0
        self._energy = EnergyAudit()
        self._audit_pending = []
        self._inadmissible_reported = False
        if p.v != 0.0:
            c = trivial_solution(p)
            xi1, xi2, xi1_dot, xi2_dot = c[:, 0]
            self._x = np.array([xi1, xi2, xi1_dot, xi2_dot, 0.0])
            self._mode = SLIP_FORWARD if p.v > 0 else SLIP_BACKWARD
        else:
            self._x = np.zeros(5)
            self._mode = STICK
        if p.model == 'one_mass':
            self._x[XI1] = 0.0
            self._x[XI1_DOT] = self._drive.velocity(0.0)
        self._energy0 = self._stored_energy(self._x)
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
    def energy(self):
        """Energy audit from tau = 0 (or the last reset) to now."""
        self._flush_audit()
        _, x = self._state_at(self._s)
        self._energy.stored_change = self._stored_energy(x) - self._energy0
        return self._energy

    def snapshot(self):
        """Snapshot at the current tau."""
        y = self._phase.point(self._s)
        return self._snapshot_from(y, self.tau, self._mode)

    def advance(self, tau_end, sample_at=None):
        """
        Advance to ``tau_end``; return the events in (tau, tau_end].

        With ``sample_at`` (sorted taus within [tau, tau_end]) return (events, Samples) with the
        exact state at those times; a sample at an event time shows the state after it.
        """
        if not math.isfinite(tau_end):
            raise ValueError(f'tau_end must be finite, got {tau_end}')
        if tau_end < self.tau:
            raise ValueError(f'cannot advance backwards: tau_end={tau_end} < tau={self.tau}')
        events, self._pending = self._pending, []
        if sample_at is not None:
            sample_at = np.asarray(sample_at, dtype=float)
            if sample_at.size and (np.any(np.diff(sample_at) < 0) or sample_at[0] < self.tau
                                   or sample_at[-1] > tau_end):
                raise ValueError('sample_at must be sorted and lie within [tau, tau_end]')
        pieces = []     # (phase, samples, tau0, offset, mode), evaluated together at the end
        pos = 0
        zero_length = 0
        while True:
            s_end = self._end[0]
            # the phase ends at the time its end event will report (the ramp's end is kept
            # exact): the same time decides whether tau_end is inside and splits the samples,
            # so a sample at an event's time shows the state after it
            if self._end[1] == 'setpoint':
                tau_at_end = self._ramp_end()[0]
            else:
                tau_at_end = _add(self._tau0, s_end)[0]
            if tau_end < tau_at_end:
                if sample_at is not None and pos < sample_at.size:
                    pieces.append(self._piece(sample_at.size - pos))
                    pos = sample_at.size
                s_target = (tau_end - self._tau0[0]) - self._tau0[1]
                self._move_to(min(max(s_target, self._s), s_end))
                self._now = tau_end
                break
            if sample_at is not None and pos < sample_at.size:
                # O(log n): the samples before this phase's end (which belong to the next)
                window = sample_at[pos:]
                k = int(window.searchsorted(tau_at_end, side='left'))
                if k:
                    pieces.append(self._piece(k))
                    pos += k
            self._move_to(s_end)
            zero_length = zero_length + 1 if s_end <= 0.0 else 0
            if zero_length > 1000:
                raise RuntimeError(f'switching chatter at tau={self.tau}: {events[-3:]}')
            events.extend(self._finish())
        if sample_at is None:
            return events
        return events, self._samples(sample_at, pieces)

    def stop_mass(self):
        """Sudden disturbance of section 6: xi2' := 0 now."""
        return self._disturb('stop', set_xi2_dot=0.0)

    def kick(self, d_xi1_dot=0.0, d_xi2_dot=0.0):
        """Velocity kick on the masses now."""
        return self._disturb('impulse', dx=(0.0, 0.0, d_xi1_dot, d_xi2_dot),
                             info={'d_xi1_dot': d_xi1_dot, 'd_xi2_dot': d_xi2_dot})

    def displace(self, d_xi1=0.0, d_xi2=0.0):
        """Displacement kick on the masses now."""
        return self._disturb('displacement', dx=(d_xi1, d_xi2, 0.0, 0.0),
                             info={'d_xi1': d_xi1, 'd_xi2': d_xi2})

    def set_setpoint(self, velocity):
        """Set the drive velocity setpoint, reached at rate |a| from the present mean velocity."""
        if not math.isfinite(velocity):
            raise ValueError(f'setpoint must be finite, got {velocity}')
        return self._disturb('setpoint', drive=lambda d: d.with_setpoint(velocity),
                             info={'velocity': velocity})

    def set_parameters(self, params):
        """Adopt new parameters now; the state is kept (a model change needs ``reset``)."""
        params = params.validate()
        if params.model != self._params.model:
            raise ValueError('changing the model needs a reset')
        old = self._params

        def drive(d):
            d = d.with_parameters(params)
            if params.setpoint != old.setpoint:
                d = d.with_setpoint(params.setpoint)
            return d
        return self._disturb('parameters', params=params, drive=drive,
                             info={'changed': {k: v for k, v in params.as_dict().items()
                                               if old.as_dict()[k] != v}})

    # ------------------------------------------------------------- phase handling

    def _system(self, mode):
        if self._params is self._system_params:
            # the same Parameters object: skip hashing all its fields
            system = self._systems_now.get(mode)
            if system is not None:
                return system
        else:
            self._system_params, self._systems_now = self._params, {}
        key = (self._params, mode)
        system = self._systems.get(key)
        if system is None:
            if len(self._systems) > 32:
                self._systems.clear()
            system = self._systems[key] = ModeSystem(self._params, mode, self.phase_method)
        self._systems_now[mode] = system
        return system

    def _build(self, mode, x):
        """Return (system, phase) of ``mode`` starting from the full relative state x."""
        system = self._system(mode)
        theta0 = phase_angle(self._params.alpha, self._tau0)
        eta, eta_dot = self._drive.coefficients(theta0, x[X_ETA])
        if system.n == 4:
            x0 = x[:4]
        elif system.n == 2 and mode == STICK:
            x0 = x[[XI1, XI1_DOT]]
        elif system.n == 2:
            x0 = x[[XI2, XI2_DOT]]
        else:
            x0 = x[:0]
        return system, system.phase(x0, eta, eta_dot, x[XI2], theta0)

    def _event_functions(self, mode, phase):
        """Event functions of a phase: (function, name), each positive while admissible."""
        return [(phase.function(*spec), name) for spec, name in self._event_specs(mode)]

    def _event_specs(self, mode):
        """(phase.function arguments, name) of the event functions of ``mode``."""
        if mode != STICK:
            return [((XI2_DOT, float(mode)), 'zero_velocity')]
        specs = [((CONTACT_FORCE, 1.0, 1.0), 'breakaway_forward')]
        if self._params.direction == 'bidirectional':
            specs.append(((CONTACT_FORCE, -1.0, 1.0), 'breakaway_backward'))
        elif not self._inadmissible_reported:
            specs.append(((CONTACT_FORCE, -1.0, 1.0), 'inadmissible'))
        return specs

    def _rebase(self):
        """Move the position offset to xi2 so that relative positions stay of order one."""
        x = self._x
        shift = x[XI2]
        if shift != 0.0:
            self._offset = _add(self._offset, shift)
            x[XI1] -= shift
            x[X_ETA] -= shift
            x[XI2] = 0.0

    def _restart_ramp(self):
        """Remember where the present drive ramp starts: its end is timed from there."""
        self._ramp_origin = self._tau0
        self._ramp_w = self._drive.w

    def _ramp_elapsed(self):
        return (self._tau0[0] - self._ramp_origin[0]) + (self._tau0[1] - self._ramp_origin[1])

    def _sync_drive(self):
        """Mean drive velocity from the ramp's start, not summed phase by phase."""
        d = self._drive
        acc = d.acceleration
        if acc:
            self._drive = d.with_velocity(self._ramp_w + acc * self._ramp_elapsed())

    def _ramp_end(self):
        """Absolute (hi, lo) time the ramp reaches its setpoint, or None."""
        d = self._drive
        if not d.running or d.w == d.target:
            return None
        # as eq. (7)'s tau_s = -v/a: one division from the ramp's start
        return _add(self._ramp_origin, abs(d.target - self._ramp_w) / d.rate)

    def _start(self):
        """Rebase and start a phase at the current state; find its end."""
        self._begin()
        self._search()

    def _begin(self, built=None):
        """
        Rebase and build the phase at the current state (its end not searched yet).

        ``built``: the (system, phase) of the current mode already built from this state.
        """
        self._rebase()
        ended = self._phase
        self._phase_system, self._phase = built or self._build(self._mode, self._x)
        if ended is not None and ended is not self._phase:
            ended.release()
        # Audit panels short against the fastest oscillation: the integrands hold products of
        # modes (frequency up to 2 omega_max), and 8-point Gauss on a half-width of
        # 1 / omega_max integrates cos(2 omega_max s) to 1.4e-13 relative.
        self._panel = min(2.0, 4.0 * self._phase_system.grid_step)

    def _search(self, s_from=0.0):
        """
        Find the end of the phase built by ``_begin``: first event, rebase or setpoint.

        ``s_from`` > 0 goes on with the same phase from there (one of its events ended).
        """
        system, phase = self._phase_system, self._phase
        self._functions = self._event_functions(self._mode, phase)
        h = system.grid_step
        length = REBASE_STEPS * h
        reason = 'rebase'
        ramp_end = self._ramp_end()
        if ramp_end is not None:
            t_target = (ramp_end[0] - self._tau0[0]) + (ramp_end[1] - self._tau0[1])
            if t_target <= length:
                length, reason = max(t_target, 0.0), 'setpoint'
        self._end = (length, reason, False)
        funcs = [f for f, _ in self._functions]
        grid = system.scan_grid(REBASE_STEPS)
        if grid is not None:
            # modal phase: the whole phase on the system's tabulated grid at once
            hit = first_event_on_grid(funcs, grid, length, s_from)
        else:
            # Scan in growing blocks: frequent switching costs short scans, quiet sliding long.
            lo, steps, hit = s_from, FIRST_BLOCK, None
            while lo < length and hit is None:
                hi = min(lo + steps * h, length)
                hit = first_event(funcs, lo, hi, h)
                lo, steps = hi, 2 * steps
        if hit is not None:
            s, k, touch = hit
            if not (reason == 'setpoint' and (length - s <= SETPOINT_TIE
                                              or self._drive.reaches_target(s))):
                self._end = (s, self._functions[k][1], touch)
            # else the event coincides with the ramp's end (a slide that stops with the
            # drive): the ramp ends first, so the drive stop is reported and the drive
            # switched off, and the next phase starts on the event's boundary and decides it
        self._s = s_from

    def _move_to(self, s):
        if s > self._s:
            if self.audit_energy:
                self._audit(self._s, s)
            self._s = s

    def _state_at(self, s):
        y = self._phase.point(s)
        return y, y[_STATE_ROWS]

    def _finish(self):
        """End the current phase at its end point and start the next one."""
        s_end, reason, touch = self._end
        if reason == 'inadmissible':
            # forward_only: report once that the passive force reached +1 (section 3) and
            # go on with the same stick phase, now without that check
            self._inadmissible_reported = True
            y = self._phase.point(s_end)
            tau = self._now = max(self._now, _add(self._tau0, s_end)[0])
            self._search(s_from=s_end)
            return [Event(tau, 'inadmissible_stick', STICK, STICK,
                          self._snapshot_from(y, tau, STICK),
                          {'contact_force': float(y[CONTACT_FORCE])})]
        y, x = self._state_at(s_end)
        # the ramp's end is kept exact in absolute time, not as tau0 + s
        self._tau0 = self._ramp_end() if reason == 'setpoint' else _add(self._tau0, s_end)
        self._s = 0.0
        # never an ulp before the time already reported (advance(t) may have rounded up)
        self._now = max(self._now, self._tau0[0])
        self._drive = self._drive.advanced(s_end, at_target=(reason == 'setpoint'))
        self._sync_drive()
        if self._params.model == 'one_mass':
            x[XI1_DOT] = self._drive.velocity(self._tau0[0])
        self._x = x
        tau = self._now
        before = self._mode
        events = []
        if reason == 'rebase':
            self._start()
            return events
        if reason == 'setpoint':
            kind = 'drive_stop' if not self._drive.running else 'setpoint_reached'
            events.append(Event(tau, kind, before, before, self._snapshot_from(y, tau, before),
                                {'drive_velocity': self._drive.w}))
            if before == STICK:
                events.extend(self._settle(cause=kind))
            else:
                self._start()
            return events
        if reason == 'zero_velocity':
            x[XI2_DOT] = 0.0
        leaving = None
        if reason.startswith('breakaway') and not touch:
            # The stick that would restart here is this one continued: if its threshold
            # function crosses with a clear slope, sticking is inadmissible (eq. 6) without
            # building that phase again.
            f = next(f for f, name in self._functions if name == reason)
            if f.value_and_derivative(s_end)[1] < -ZERO_TOL:
                leaving = reason
        return self._settle(cause=reason, touch=touch, leaving=leaving)

    def _admissible(self, mode, x):
        """
        Whether ``mode`` can start from x.

        Returns (ok, name of the violated function, the (system, phase) built to decide).
        """
        built = self._build(mode, x)
        for spec, name in self._event_specs(mode):
            if name == 'inadmissible':
                continue
            if not starts_admissible(built[1].function(*spec)):
                return False, name, built
        return True, None, built

    def _settle(self, cause, touch=False, leaving=None):
        """
        Choose the mode at the current state (eqs. 5, 6, 9) and start it.

        ``leaving``: the name of the stick's event function already known to be violated here.
        """
        self._rebase()
        x = self._x
        before = self._mode
        built = None
        if abs(x[XI2_DOT]) > 0.0:
            mode = SLIP_FORWARD if x[XI2_DOT] > 0 else SLIP_BACKWARD
            info = {}
        else:
            ok, violated = False, leaving
            if not leaving:
                ok, violated, built = self._admissible(STICK, x)
            mode = STICK
            info = {}
            if not ok:
                mode = SLIP_FORWARD if violated == 'breakaway_forward' else SLIP_BACKWARD
                slide_ok, _, built = self._admissible(mode, x)
                if not slide_ok:
                    # Neither phase can start: a numerically degenerate corner; keep sticking.
                    mode, info, built = STICK, {'degenerate': True}, None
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
                        and y[CONTACT_FORCE] >= 1.0 - ZERO_TOL)
        if inadmissible:
            self._inadmissible_reported = True
        self._search()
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
        return events

    def _disturb(self, kind, dx=None, set_xi2_dot=None, drive=None, params=None, info=None):
        """Change state, drive or parameters at the current tau and restart."""
        s = self._s
        y, x = self._state_at(s)
        self._tau0 = _add(self._tau0, s)
        self._s = 0.0
        self._drive = self._drive.advanced(s)
        self._sync_drive()
        self._x = x
        energy_before = self._stored_energy(x)
        if dx is not None:
            if self._params.model == 'one_mass' and (dx[0] or dx[2]):
                raise ValueError('the one-mass model (Fig. 12) has no xi1 degree of freedom')
            x[XI1] += dx[0]
            x[XI2] += dx[1]
            x[XI1_DOT] += dx[2]
            x[XI2_DOT] += dx[3]
        if set_xi2_dot is not None:
            x[XI2_DOT] = set_xi2_dot
        if params is not None:
            self._params = params
        if drive is not None:
            self._drive = drive(self._drive)
            self._restart_ramp()
        if self._params.model == 'one_mass':
            x[XI1_DOT] = self._drive.velocity(self._tau0[0])
        self._energy.disturbance_work += self._stored_energy(x) - energy_before
        tau = self._now
        before = self._mode
        snap_before = self._snapshot_from(y, tau, before)
        events = [Event(tau, 'disturbance', before, before, snap_before,
                        {'type': kind, **(info or {})})]
        events.extend(self._settle(cause=kind))
        return events

    # --------------------------------------------------------------- outputs

    def _snapshot_from(self, y, tau, mode):
        hi, lo = self._offset
        xi1, xi2, xi1_dot, xi2_dot, force, eta, eta_dot = y.tolist()   # the order of OUTPUTS
        return Snapshot(tau=float(tau), xi1=(xi1 + lo) + hi, xi2=(xi2 + lo) + hi,
                        xi1_dot=xi1_dot, xi2_dot=xi2_dot, eta=(eta + lo) + hi,
                        eta_dot=eta_dot, contact_force=force, mode=int(mode))

    def _piece(self, count):
        """Assign the next ``count`` samples to the current phase."""
        return self._phase, count, self._tau0, self._offset, self._mode

    @staticmethod
    def _samples(sample_at, pieces):
        """Exact states at the taus sample_at, piece by piece (see ``_piece``)."""
        out = Samples.allocate(sample_at.size)
        if not pieces:
            return out
        phases, counts, tau0, offset, modes = zip(*pieces)
        counts = np.asarray(counts, dtype=np.intp)
        tau0, offset = np.array(tau0).T, np.array(offset).T
        local = sample_at - np.repeat(tau0[0], counts)
        local -= np.repeat(tau0[1], counts)
        block = out.tau.base    # rows as laid out by Samples.allocate
        block[0] = sample_at
        step = _uniform_step(sample_at)
        # in chunks of whole phases: the temporaries (basis rows, exponentials) stay small
        # instead of as large as the result (measured ~2.5 % faster than one pass)
        ends = np.cumsum(counts)
        k0, a = 0, 0
        while k0 < len(phases):
            k1 = max(k0 + 1, int(ends.searchsorted(a + SAMPLE_CHUNK, side='right')))
            b = int(ends[k1 - 1])
            piecewise_outputs(phases[k0:k1], local[a:b], counts[k0:k1], step=step,
                              out=block[1:, a:b])
            k0, a = k1, b
        offset_lo, offset_hi = np.repeat(offset[1], counts), np.repeat(offset[0], counts)
        for row in _POSITION_ROWS:
            positions = block[1 + row]
            positions += offset_lo
            positions += offset_hi
        out.mode[:] = np.repeat(np.array(modes, dtype=np.int8), counts)
        return out

    # ---------------------------------------------------------------- energy

    def _stored_energy(self, x):
        """Kinetic plus spring energy in units of k X0**2."""
        p = self._params
        if p.model == 'one_mass':
            return 0.5 * x[XI2_DOT] ** 2 + 0.5 * (x[XI2] - x[X_ETA]) ** 2
        return (0.5 * p.mu * x[XI1_DOT] ** 2 + 0.5 * x[XI2_DOT] ** 2
                + 0.5 * p.sigma * (x[XI1] - x[X_ETA]) ** 2 + 0.5 * (x[XI2] - x[XI1]) ** 2)

    def _audit(self, sa, sb):
        """Queue [sa, sb] of the current phase for the energy integrals (see ``_flush_audit``)."""
        self._audit_pending.append((self._phase, sa, sb, self._panel, self._params))
        if len(self._audit_pending) >= AUDIT_BATCH:
            self._flush_audit()

    def _flush_audit(self):
        """Integrate drive power and dissipation over the queued intervals (Gauss panels)."""
        pending, self._audit_pending = self._audit_pending, []
        if not pending:
            return
        phases, sa, sb, panel, params = zip(*pending)
        sa, sb, panel = np.array(sa), np.array(sb), np.array(panel)
        panels = np.maximum(1, np.ceil((sb - sa) / panel)).astype(np.intp)
        owner = np.repeat(np.arange(len(pending)), panels)
        j = np.arange(owner.size) - np.repeat(np.cumsum(panels) - panels, panels)
        step = ((sb - sa) / panels)[owner]
        left = sa[owner] + j * step
        right = np.where(j == panels[owner] - 1, sb[owner], left + step)
        half = 0.5 * (right - left)
        nodes = (0.5 * (right + left))[:, None] + half[:, None] * _GAUSS_X
        weights = (half[:, None] * _GAUSS_W).ravel()
        y = piecewise_outputs(phases, nodes.ravel(), panels * _GAUSS_X.size)
        per_node = np.repeat(owner, _GAUSS_X.size)
        sigma = np.array([q.sigma for q in params])[per_node]
        damping = 2.0 * np.array([q.D for q in params])[per_node]
        eta_dot = y[ETA_DOT]
        if params[0].model == 'one_mass':
            spring = (y[ETA] - y[XI2]) + damping * (eta_dot - y[XI2_DOT])
            damper = damping * (eta_dot - y[XI2_DOT]) ** 2
        else:
            spring = sigma * (y[ETA] - y[XI1])
            damper = damping * (y[XI1_DOT] - y[XI2_DOT]) ** 2
        e = self._energy
        e.drive_work += float(weights @ (spring * eta_dot))
        e.damper_dissipation += float(weights @ damper)
        e.friction_dissipation += float(weights @ (-y[CONTACT_FORCE] * y[XI2_DOT]))


@dataclass
class Run:
    """Result of a batch simulation."""

    params: Parameters
    samples: Samples
    events: list
    energy: EnergyAudit
    disturbances: tuple = ()
    perturbation: Perturbation = None
    sample_grid: tuple = None     # (t0, dt): the samples lie on t0 + k dt, k = 0, 1, ...

    @property
    def stick_events(self):
        """Events entering a stick phase."""
        return [e for e in self.events if e.kind == 'stick']


def simulate(params, tau_end, dt=0.05, t_out_start=0.0, disturbances=(), perturbation=None,
             audit_energy=True):
    """Batch run: sampled trajectory every ``dt`` from ``t_out_start`` plus the exact events."""
    rig = HybridIntegrator(params, perturbation=perturbation, audit_energy=audit_energy)
    n = int(math.floor((tau_end - t_out_start) / dt + 1e-9)) + 1 if dt else 0
    grid = t_out_start + dt * np.arange(max(n, 0))
    grid = grid[(grid >= 0.0) & (grid <= tau_end)]
    timed = sorted(((d.time(rig.params), d) for d in disturbances),
                   key=lambda item: item[0])
    events, parts = [], []
    pos = 0
    for tau_d, d in timed:
        if tau_d < rig.tau or tau_d > tau_end:
            raise ValueError(f'disturbance {d} at tau={tau_d} lies outside [0, {tau_end}]')
        k = int(np.searchsorted(grid, tau_d, side='left'))
        ev, smp = rig.advance(tau_d, sample_at=grid[pos:k])
        events.extend(ev)
        parts.append(smp)
        pos = k
        events.extend(d.apply(rig))
    ev, smp = rig.advance(tau_end, sample_at=grid[pos:])
    events.extend(ev)
    parts.append(smp)
    return Run(params=rig.params, samples=Samples.concatenate(parts), events=events,
               energy=rig.energy, disturbances=tuple(disturbances), perturbation=perturbation,
               sample_grid=(t_out_start, dt))
