"""
The features-only path: a run's switching points as arrays, without Event or Snapshot objects.

A study or a fit needs from a run its stick/slip switching times and modes, the forces there,
counts by the report's rules and, where asked, samples.  ``advance_features`` runs an
integrator to a tau through the compiled kernel and keeps the kernel's event rows
(``layout.EV_*``) as they are; events the Python layer makes (a reset's perturbation, a
disturbance, the numpy path) are turned into the same rows.  ``Features`` reads them.
``stick_counts`` applies the counting rule of ``stickslip_ros.studies.outcome`` to the rows,
compiled.
"""

import math
from typing import Optional, Sequence

import numpy as np

from stickslip_ros.core.equations import CONTACT_FORCE, SLIP_FORWARD, STICK, XI2, XI2_DOT
from stickslip_ros.core.jit import compiled
from stickslip_ros.core.kernel import layout as L
from stickslip_ros.core.kernel.outputs import uniform_step
from stickslip_ros.core.results import Samples

KIND_OTHER = -1          # a row of a Python event that is neither a mode change nor a report
_KINDS = {'inadmissible_stick': L.KIND_INADMISSIBLE, 'touch': L.KIND_TOUCH,
          'drive_stop': L.KIND_DRIVE_STOP, 'setpoint_reached': L.KIND_SETPOINT_REACHED}
_MODE_KINDS = ('stick', 'slip_forward', 'slip_backward')
(COUNT_STICK, COUNT_FORCED, COUNT_CYCLES, COUNT_TERMINAL, COUNT_TAU_FIRST, COUNT_ONSET,
 COUNT_CYCLE_ONSET, COUNT_INADMISSIBLE) = range(8)
COUNT_SIZE = 8


def rows_of_events(events: Sequence) -> np.ndarray:
    """Return ``Event`` objects as event rows (``layout.EV_*``), positions absolute."""
    rows = np.zeros((len(events), L.EV_SIZE))
    for i, e in enumerate(events):
        kind = _KINDS.get(e.kind, KIND_OTHER)
        if e.kind in _MODE_KINDS and e.mode_before != e.mode_after:
            kind = L.KIND_MODE
        cause = e.info.get('cause')
        s = e.snapshot
        rows[i, :L.EV_Y] = (e.tau, kind, e.mode_before, e.mode_after, s.mode, 0.0, 0.0,
                            L.END_CODES.get(cause, L.CAUSE_EXTERNAL), 0.0)
        rows[i, L.EV_Y:L.EV_Y + 7] = (s.xi1, s.xi2, s.xi1_dot, s.xi2_dot, s.contact_force,
                                      s.eta, s.eta_dot)
        rows[i, L.EV_VALUE] = e.info.get('drive_velocity', 0.0)
    return rows


def advance_features(rig, tau_end: float, sample_at=None) -> 'Features':
    """
    Advance ``rig`` (a ``HybridIntegrator``) to ``tau_end``; return the call's ``Features``.

    The same phases, switching points and samples as ``rig.advance(tau_end, sample_at)``
    (the kernel runs them); only the events stay rows.  Where the kernel cannot run the
    parameters, or stops for what the Python layer decides (a work limit, divergence), the
    rest is ``rig.advance`` and its events are turned into rows.  Raises what
    ``advance`` raises.
    """
    parts = []
    if rig._pending:
        parts.append(rows_of_events(rig._pending))
        rig._pending = []
    samples_out = None
    if sample_at is not None:
        sample_at = np.asarray(sample_at, dtype=float)
        if sample_at.size and (np.any(np.diff(sample_at) < 0) or sample_at[0] < rig.tau
                               or sample_at[-1] > tau_end):
            raise ValueError('sample_at must be sorted and lie within [tau, tau_end]')
    if not math.isfinite(tau_end) or tau_end < rig.tau:
        rig.advance(tau_end)      # its ValueError
    pos = 0
    finished = zero_length = 0
    code = L.STOP_BUDGET
    step = 0.0
    if rig._pack is not None:
        if sample_at is not None:
            samples_out = Samples.allocate(sample_at.size)
            samples_out.tau[:] = sample_at
            step = uniform_step(sample_at)
        ks = rig._kernel
        limit = rig.max_phases
        while True:
            code, finished, zero_length, pos = rig._compiled_run(
                tau_end, limit, finished, zero_length, sample_at, pos, samples_out, step)
            count = int(ks.st[L.ST_EVENTS])
            if count:
                rows = ks.events[:count].copy()
                ks.st[L.ST_EVENTS] = 0.0
                hi, lo = rows[:, L.EV_OFF_HI], rows[:, L.EV_OFF_LO]
                for r in (0, 1, 5):       # xi1, xi2, eta: absolute
                    rows[:, L.EV_Y + r] = (rows[:, L.EV_Y + r] + lo) + hi
                parts.append(rows)
            if code != L.STOP_BUFFER:
                break
    if code == L.STOP_INSIDE:
        if sample_at is not None and pos < sample_at.size:
            rig._take_samples(sample_at, pos, sample_at.size - pos, [], samples_out, step)
        rig.advance(tau_end)      # inside the present phase: moves there, no events
    else:
        rest = sample_at[pos:] if sample_at is not None else None
        result = rig.advance(tau_end, sample_at=rest, max_phases=(
            None if rig.max_phases is None else max(rig.max_phases - finished, 0)))
        events, more = result if rest is not None else (result, None)
        parts.append(rows_of_events(events))
        if more is not None:
            samples_out = more if samples_out is None else _merged(samples_out, pos, more)
    rows = np.concatenate(parts) if len(parts) > 1 else (
        parts[0] if parts else np.zeros((0, L.EV_SIZE)))
    return Features(rows, samples_out, float(rig.params.friction_law.static))


def _merged(out: Samples, pos: int, more: Samples) -> Samples:
    """Return the first ``pos`` samples of ``out`` followed by ``more``."""
    for name in ('tau', 'xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'eta', 'eta_dot', 'contact_force',
                 'mode'):
        getattr(out, name)[pos:] = getattr(more, name)
    return out


def jump_on_trivial(rig, tau: float) -> bool:
    """
    Put a just-reset ``rig`` at ``tau`` on its trivial solution, if that is its run; say so.

    Without a harmonic (u = 0) and a perturbation the run from tau = 0 is the trivial
    solution itself, eqs. (11)-(13): the particular solution of eq. (8), a polynomial of tau,
    with no homogeneous part, sliding forward without a switching point as long as the mean
    drive ramps and xi2' > 0.  Where that holds on [0, tau] (and no energy audit is kept),
    the state at tau is the polynomial's: the run starts there instead of following the
    quiet phases up to it.  Else the rig is left as it is (False).
    """
    from stickslip_ros.core.stability import _trivial_coefficients
    p = rig.params
    if (tau <= 0.0 or p.u != 0.0 or p.v <= 0.0 or p.model != 'two_mass' or rig.audit_energy
            or rig.perturbation is not None or rig._pending or rig.tau != 0.0
            or rig.mode != SLIP_FORWARD):
        return False
    ramp_end = rig._ramp_end()
    if ramp_end is None or not tau < ramp_end[0]:
        return False
    rows = _trivial_coefficients(p)
    xi2_dot = rows[3]
    if not (xi2_dot[0] > 0.0 and xi2_dot[0] + xi2_dot[1] * tau + xi2_dot[2] * tau * tau > 0.0
            and xi2_dot[2] == 0.0):
        return False
    x = [c[0] + c[1] * tau + c[2] * tau * tau for c in rows]
    drive = rig._drive
    rig._drive = drive.with_velocity(drive.w + drive.acceleration * tau)
    rig._tau0 = (float(tau), 0.0)
    rig._now = float(tau)
    rig._s = 0.0
    rig._offset = (0.0, 0.0)
    rig._x = np.array(x + [p.v * tau + 0.5 * p.a * tau * tau])
    rig._end = rig._timed_end = None
    rig._start()
    return True


def run_features(params, tau_end: float, disturbances=(), perturbation=None, sample_at=None,
                 rig=None, reset: bool = True, max_phases: Optional[int] = None,
                 skip_quiet: bool = False) -> 'Features':
    """
    Run ``params`` from the trivial solution (eqs. 11-13) to ``tau_end``; return its Features.

    ``disturbances`` are applied at their times (as ``simulate`` does); ``rig``: an
    integrator of ``params`` to reset and reuse (a sweep keeps them), else a new one without
    the energy audit; with ``reset`` False the run goes on from the state ``rig`` is in.
    ``sample_at``: sorted taus in [0, tau_end] to sample (none if None).  ``skip_quiet``:
    without samples, start at the first disturbance where the run up to it is the trivial
    solution (``jump_on_trivial``).
    """
    from stickslip_ros.core.integrator import HybridIntegrator
    if rig is None:
        rig = HybridIntegrator(params, perturbation=perturbation, audit_energy=False,
                               max_phases=max_phases)
    elif reset:
        rig.reset()
    timed = sorted(((d.time(rig.params), d) for d in disturbances), key=lambda item: item[0])
    if skip_quiet and timed and sample_at is None:
        jump_on_trivial(rig, timed[0][0])
    if sample_at is not None:
        sample_at = np.asarray(sample_at, dtype=float)
    parts = []
    pos = 0
    static = float(rig.params.friction_law.static)
    for tau_d, d in timed:
        if tau_d < rig.tau or tau_d > tau_end:
            raise ValueError(f'disturbance {d} at tau={tau_d} lies outside [0, {tau_end}]')
        k = pos if sample_at is None else int(np.searchsorted(sample_at, tau_d, side='left'))
        if tau_d > rig.tau or rig._pending or k > pos:
            parts.append(advance_features(rig, tau_d, None if sample_at is None
                                          else sample_at[pos:k]))
        pos = k
        parts.append(Features(rows_of_events(d.apply(rig)), None, static))
    parts.append(advance_features(rig, tau_end, None if sample_at is None else sample_at[pos:]))
    if len(parts) == 1:
        return parts[0]
    samples = [p.samples for p in parts if p.samples is not None]
    return Features(np.concatenate([p.rows for p in parts]),
                    Samples.concatenate(samples) if samples else None, static)


class Features:
    """
    A run's events as arrays: the rows (``layout.EV_*``) and what a study or a fit reads.

    ``tau``, ``kind``, ``mode_before``, ``mode_after``, ``cause``, ``xi2``, ``xi2_dot``,
    ``contact_force``: one entry per row.  ``sticks()``: each stick phase entered by a mode
    change, with its start, end (nan while it lasts), the breakaway force at its end and the
    slip-force level at the start of the slip that follows.
    """

    def __init__(self, rows: np.ndarray, samples: Optional[Samples], static: float):
        self.rows = rows
        self.samples = samples
        self.static = static

    def __len__(self) -> int:
        return self.rows.shape[0]

    @property
    def tau(self) -> np.ndarray:
        """Return the events' times."""
        return self.rows[:, L.EV_TAU]

    @property
    def kind(self) -> np.ndarray:
        """Return the events' kinds (``layout.KIND_*``; ``KIND_OTHER``: a disturbance's record)."""
        return self.rows[:, L.EV_KIND].astype(np.int64)

    @property
    def mode_before(self) -> np.ndarray:
        """Return the mode before each event."""
        return self.rows[:, L.EV_BEFORE].astype(np.int64)

    @property
    def mode_after(self) -> np.ndarray:
        """Return the mode after each event."""
        return self.rows[:, L.EV_AFTER].astype(np.int64)

    @property
    def cause(self) -> np.ndarray:
        """Why each event happened (``layout.END_*``, ``CAUSE_*``)."""
        return self.rows[:, L.EV_CAUSE].astype(np.int64)

    @property
    def xi2(self) -> np.ndarray:
        """xi2 at each event (absolute)."""
        return self.rows[:, L.EV_Y + XI2]

    @property
    def xi2_dot(self) -> np.ndarray:
        """xi2' at each event."""
        return self.rows[:, L.EV_Y + XI2_DOT]

    @property
    def contact_force(self) -> np.ndarray:
        """Return the contact force just after each event (in the mode after it)."""
        return self.rows[:, L.EV_Y + CONTACT_FORCE]

    def switches(self):
        """Return (tau, mode after) of every mode change."""
        mask = self.rows[:, L.EV_KIND] == L.KIND_MODE
        mask &= self.rows[:, L.EV_BEFORE] != self.rows[:, L.EV_AFTER]
        return self.tau[mask], self.mode_after[mask]

    def sticks(self) -> dict:
        """
        Every stick phase entered by a mode change, as arrays.

        ``start``, ``end`` (nan: it has not ended), ``natural`` (entered by eq. 5: xi2'
        reached 0 while sliding), ``breakaway_force`` (the threshold crossed at its end,
        eq. 6: -static forward, +static backward; nan without one) and ``slip_force`` (the
        contact force at the start of the slip after it, eq. 10 at xi2' = 0; nan without one).
        """
        r = self.rows
        change = (r[:, L.EV_KIND] == L.KIND_MODE) & (r[:, L.EV_BEFORE] != r[:, L.EV_AFTER])
        rows = r[change]
        enter = rows[:, L.EV_AFTER] == STICK
        starts = np.flatnonzero(enter)
        n = starts.size
        end = np.full(n, np.nan)
        breakaway = np.full(n, np.nan)
        slip = np.full(n, np.nan)
        following = starts + 1
        has = following < rows.shape[0]
        nxt = rows[following[has]]
        leaves = nxt[:, L.EV_BEFORE] == STICK
        idx = np.flatnonzero(has)[leaves]
        nxt = nxt[leaves]
        end[idx] = nxt[:, L.EV_TAU]
        direction = np.where(nxt[:, L.EV_AFTER] == SLIP_FORWARD, 1.0, -1.0)
        breakaway[idx] = np.where(nxt[:, L.EV_CAUSE] < L.CAUSE_EXTERNAL,
                                  -direction * self.static, np.nan)
        slip[idx] = nxt[:, L.EV_Y + CONTACT_FORCE]
        return {'start': rows[starts, L.EV_TAU], 'end': end,
                'natural': rows[starts, L.EV_CAUSE] == L.END_ZERO_VELOCITY,
                'breakaway_force': breakaway, 'slip_force': slip}

    def counts(self, window_start: float, tau_stop: float, terminal_fraction: float,
               v: float, a: float, setpoint: float) -> np.ndarray:
        """``stick_counts`` of these rows (``COUNT_*`` entries)."""
        out = np.empty(COUNT_SIZE)
        stick_counts(self.rows, window_start, tau_stop, terminal_fraction, v, a, setpoint, out)
        return out


@compiled
def mean_drive_velocity(v, a, setpoint, tau):
    """Mean drive velocity at tau (``studies.outcome.mean_drive_velocity``)."""
    if a == 0.0:
        return v
    if v >= setpoint:
        return max(setpoint, v - abs(a) * tau)
    return min(setpoint, v + abs(a) * tau)


@compiled
def stick_counts(rows, window_start, tau_stop, terminal_fraction, v, a, setpoint, out):
    """
    Count the stick phases of event rows by the outcome rule (``studies.outcome``) into out.

    out[COUNT_*]: sticks entered, forced, stick-slip cycles, terminal, the first natural
    stick's tau minus tau_stop and its mean drive velocity, the first cycle's tau minus
    tau_stop (nan: none), inadmissible reports.
    """
    eps = 1e-9 * max(1.0, abs(tau_stop)) if math.isfinite(tau_stop) else 0.0
    threshold = terminal_fraction * abs(mean_drive_velocity(v, a, setpoint, window_start))
    n_stick = n_forced = n_cycles = n_terminal = n_inadmissible = 0
    tau_first = onset = cycle_onset = math.nan
    is_open = natural = terminal = False
    open_tau = 0.0
    for i in range(rows.shape[0]):
        tau = rows[i, L.EV_TAU]
        kind = rows[i, L.EV_KIND]
        before, after = rows[i, L.EV_BEFORE], rows[i, L.EV_AFTER]
        before_stop = tau < tau_stop - eps
        if kind == L.KIND_INADMISSIBLE and window_start <= tau and before_stop:
            n_inadmissible += 1
        if after == STICK and before != STICK:
            is_open = False
            if not (window_start <= tau and before_stop):
                continue
            n_stick += 1
            if rows[i, L.EV_CAUSE] != L.END_ZERO_VELOCITY:
                n_forced += 1
                is_open, natural, terminal, open_tau = True, False, False, tau
                continue
            w = abs(mean_drive_velocity(v, a, setpoint, tau))
            is_open, natural, terminal, open_tau = True, True, w < threshold, tau
            if terminal:
                n_terminal += 1
            if math.isnan(tau_first):
                tau_first, onset = tau - tau_stop, w
        elif before == STICK and after != STICK:
            if is_open and before_stop and natural and not terminal:
                n_cycles += 1
                if math.isnan(cycle_onset):
                    cycle_onset = open_tau - tau_stop
            is_open = False
    out[COUNT_STICK], out[COUNT_FORCED], out[COUNT_CYCLES] = n_stick, n_forced, n_cycles
    out[COUNT_TERMINAL], out[COUNT_TAU_FIRST], out[COUNT_ONSET] = n_terminal, tau_first, onset
    out[COUNT_CYCLE_ONSET], out[COUNT_INADMISSIBLE] = cycle_onset, n_inadmissible
