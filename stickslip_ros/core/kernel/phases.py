"""
The phase loop, compiled: build a phase, search its end, switch (eqs. 5, 6, 9), go on.

The rules of ``integrator``, ``switching`` and ``drive`` for the ends a phase reaches by
itself (restart, the drive ramp's end, a slide reaching xi2' = 0, breakaway, the inadmissible
report), over the arrays of ``layout``.  ``step`` runs phases until the requested tau lies
inside one, or until something the Python layer handles: a work limit, divergence, switching
chatter, a search out of splits, a full event buffer.  Its actions ``SETTLE``, ``SEARCH`` and
``START`` do one part of that for what the Python layer decided (a disturbance, a reset).
"""

import math

import numpy as np

from stickslip_ros.core.budget import CHATTER_LIMIT, STATE_LIMIT
from stickslip_ros.core.double_double import add, difference, phase_angle
from stickslip_ros.core.equations import (CONTACT_FORCE, ETA, SLIP_BACKWARD, SLIP_FORWARD,
                                          STICK, X_ETA, XI1, XI1_DOT, XI2, XI2_DOT)
from stickslip_ros.core.jit import compiled
from stickslip_ros.core.kernel import layout as L
from stickslip_ros.core.kernel.event_rows import starts_admissible, value_and_derivative
from stickslip_ros.core.kernel.outputs import (audit_stretch, fill_powers, point, sampled,
                                               SCRATCH)
from stickslip_ros.core.kernel.search import FOUND, grid_search, SPLIT_BUDGET, SPLIT_LIMIT, SPLITS
from stickslip_ros.core.modal_phase import RESTART_STEPS
from stickslip_ros.core.root_search import MAX_SPLITS, ZERO_TOL
from stickslip_ros.core.switching import SETPOINT_TIE

_LIMIT_SQUARED = STATE_LIMIT ** 2


# ------------------------------------------------------------------------ drive (drive.py)

@compiled
def acceleration(st):
    """Return the mean acceleration of the drive, as ``DriveState.acceleration`` does."""
    if st[L.ST_W] == st[L.ST_TARGET] or st[L.ST_RUNNING] == 0.0:
        return 0.0
    return math.copysign(st[L.ST_RATE], st[L.ST_TARGET] - st[L.ST_W])


@compiled
def ramp_end(st):
    """Return (has an end, hi, lo): the absolute time the ramp reaches its setpoint."""
    if st[L.ST_RUNNING] == 0.0 or st[L.ST_W] == st[L.ST_TARGET]:
        return False, 0.0, 0.0
    rate = st[L.ST_RATE]
    duration = math.inf if rate == 0.0 else abs(st[L.ST_TARGET] - st[L.ST_RAMP_W]) / rate
    hi, lo = add((st[L.ST_RAMP_HI], st[L.ST_RAMP_LO]), duration)
    return True, hi, lo


@compiled
def reaches_target(st, s):
    """``DriveState.reaches_target``."""
    if st[L.ST_RUNNING] == 0.0 or st[L.ST_W] == st[L.ST_TARGET]:
        return False
    w = st[L.ST_W] + acceleration(st) * s
    return (st[L.ST_TARGET] - w) * (st[L.ST_TARGET] - st[L.ST_W]) <= 0.0


# ----------------------------------------------------------------- phases (phase.ModeSystem)

@compiled
def _combine(rmap, z, nz, rows, R, ncol):
    """R[r, c] = sum_j rmap[j, ncol r + c] z[j], summed in the order of j (zero terms skipped)."""
    total = np.zeros(rows)
    for j in range(nz):
        zj = z[j]
        if zj != 0.0:
            for row in range(rows):
                total[row] += rmap[j, row] * zj
    for r in range(7):
        for c in range(ncol):
            R[r, c] = total[ncol * r + c]


@compiled
def build(st, mode, sysf, sysi, rmap, R):
    """Build the phase of ``mode`` from the state in st into R (``ModeSystem.phase``)."""
    mi = mode + 1
    st[L.ST_BUILDS] += 1
    alpha = st[L.ST_ALPHA]
    theta0 = phase_angle(alpha, (st[L.ST_TAU0_HI], st[L.ST_TAU0_LO]))
    f = np.empty(12)
    eta0 = st[L.ST_X + X_ETA]
    if st[L.ST_RUNNING] == 0.0:
        f[:] = 0.0
        f[0] = eta0
    else:
        acc = acceleration(st)
        u, w = st[L.ST_U], st[L.ST_W]
        f[0], f[1], f[2], f[3], f[4] = eta0 - u * math.sin(theta0), w, 0.5 * acc, u, 0.0
        f[5], f[6], f[7], f[8], f[9] = w, acc, 0.0, 0.0, u * alpha
    f[10] = 1.0
    f[11] = st[L.ST_X + XI2]
    n = int(sysf[mi, L.SYS_N])
    k = int(sysf[mi, L.SYS_K])
    ncol = 5 + 2 * k
    if n == 0:
        _combine(rmap[mi], f, 12, 35, R, 5)
    else:
        z = np.empty(n + 36)
        for i in range(n):
            z[i] = st[L.ST_X + sysi[mi, i]]
        sn, cs = math.sin(theta0), math.cos(theta0)
        for j in range(12):
            z[n + j] = f[j]
            z[n + 12 + j] = sn * f[j]
            z[n + 24 + j] = cs * f[j]
        _combine(rmap[mi], z, n + 36, 7 * ncol, R, ncol)
    return theta0


@compiled
def functions(st, mode, R, k, prm, F, names):
    """
    Fill F with the event functions of a phase of ``mode`` (``switching.event_specs``).

    Each is sign * y_row + const; names[i] its end code.  Returns how many.
    """
    ncol = 5 + 2 * k
    if mode != STICK:
        for c in range(ncol):
            F[0, c] = mode * R[XI2_DOT, c]
        names[0] = L.END_ZERO_VELOCITY
        return 1
    static = prm[L.PRM_STATIC]
    for c in range(ncol):
        F[0, c] = R[CONTACT_FORCE, c]
        F[1, c] = -R[CONTACT_FORCE, c]
    F[0, 0] += static
    F[1, 0] += static
    names[0] = L.END_BREAKAWAY_FORWARD
    if prm[L.PRM_BIDIRECTIONAL] != 0.0:
        names[1] = L.END_BREAKAWAY_BACKWARD
        return 2
    if st[L.ST_INADMISSIBLE] == 0.0:
        names[1] = L.END_INADMISSIBLE
        return 2
    return 1


@compiled
def violated_at_start(st, mode, R, theta0, k, modes, prm):
    """End code of the first event function that does not start admissible, else -1."""
    F = np.empty((2, 5 + 2 * k))
    names = np.empty(2, np.int64)
    nf = functions(st, mode, R, k, prm, F, names)
    for i in range(nf):
        if names[i] != L.END_INADMISSIBLE and not starts_admissible(
                F[i], k, modes, theta0, st[L.ST_ALPHA]):
            return names[i]
    return -1


@compiled
def search(st, s_from, R, work, sysf, modes, ext, prm):
    """
    Find the end of the current phase from ``s_from``: first event, restart or setpoint.

    ``NumpyEngine.search`` with ``switching.find_end``; SPLIT_LIMIT leaves the end unknown.
    """
    mi = int(st[L.ST_MODE]) + 1
    st[L.ST_END_REASON] = L.END_UNKNOWN
    st[L.ST_S] = s_from
    end_s, reason = sysf[mi, L.SYS_RESTART], L.END_RESTART
    has_end, end_hi, end_lo = ramp_end(st)
    if has_end:
        t_target = difference((end_hi, end_lo), (st[L.ST_TAU0_HI], st[L.ST_TAU0_LO]))
        if t_target <= end_s:
            end_s, reason = max(t_target, 0.0), L.END_SETPOINT
    work[SPLIT_BUDGET] = work[SPLITS] + MAX_SPLITS
    k = int(sysf[mi, L.SYS_K])
    F = np.empty((2, 5 + 2 * k))
    names = np.empty(2, np.int64)
    nf = functions(st, int(st[L.ST_MODE]), R, k, prm, F, names)
    res = np.zeros(5)
    status = grid_search(F, nf, k, modes[mi], st[L.ST_THETA0], st[L.ST_ALPHA], ext[mi],
                         sysf[mi, L.SYS_H], RESTART_STEPS, end_s, s_from, work, res)
    if status == SPLIT_LIMIT:
        st[L.ST_SPLIT_A], st[L.ST_SPLIT_B] = res[2], res[3]
        return L.STOP_SPLIT_LIMIT
    touch = 0.0
    if status == FOUND and not (reason == L.END_SETPOINT and (
            end_s - res[0] <= SETPOINT_TIE or reaches_target(st, res[0]))):
        end_s, reason, touch = res[0], names[int(res[4])], res[1]
    st[L.ST_END_S], st[L.ST_END_REASON], st[L.ST_END_TOUCH] = end_s, reason, touch
    if reason == L.END_SETPOINT:
        st[L.ST_TAU_AT_END] = end_hi
    else:
        st[L.ST_TAU_AT_END] = add((st[L.ST_TAU0_HI], st[L.ST_TAU0_LO]), end_s)[0]
    return L.STOP_DONE


# ------------------------------------------------------------------ switching (integrator)

@compiled
def shift_offset(st):
    """Move the position offset to xi2 so that relative positions stay of order one."""
    shift = st[L.ST_X + XI2]
    if shift != 0.0:
        st[L.ST_OFF_HI], st[L.ST_OFF_LO] = add((st[L.ST_OFF_HI], st[L.ST_OFF_LO]), shift)
        st[L.ST_X + XI1] -= shift
        st[L.ST_X + X_ETA] -= shift
        st[L.ST_X + XI2] = 0.0


@compiled
def record(st, evb, kind, before, after, snap_mode, y, cause, flags):
    """Append an event at the present tau (``Event``) to the buffer."""
    i = int(st[L.ST_EVENTS])
    evb[i, L.EV_TAU] = st[L.ST_NOW]
    evb[i, L.EV_KIND], evb[i, L.EV_BEFORE], evb[i, L.EV_AFTER] = kind, before, after
    evb[i, L.EV_SNAP_MODE], evb[i, L.EV_CAUSE], evb[i, L.EV_FLAGS] = snap_mode, cause, flags
    evb[i, L.EV_OFF_HI], evb[i, L.EV_OFF_LO] = st[L.ST_OFF_HI], st[L.ST_OFF_LO]
    for r in range(7):
        evb[i, L.EV_Y + r] = y[r]
    evb[i, L.EV_VALUE] = st[L.ST_W]
    st[L.ST_EVENTS] = i + 1


@compiled
def settle(st, cause, touch, leaving, R, work, sysf, sysi, rmap, modes, ext, prm, evb):
    """
    Choose the mode at the present state (eqs. 5, 6, 9), start it, search its end.

    ``NumpyEngine.settle`` with ``switching.choose_mode``; ``leaving``: the stick's end code
    already known to be violated here (-1: none).
    """
    shift_offset(st)
    before = int(st[L.ST_MODE])
    xi2_dot = st[L.ST_X + XI2_DOT]
    degenerate = False
    built = False
    theta0 = 0.0
    alpha = st[L.ST_ALPHA]
    if abs(xi2_dot) > 0.0:
        mode = SLIP_FORWARD if xi2_dot > 0 else SLIP_BACKWARD
    else:
        violated = leaving
        mode = STICK
        if leaving < 0:
            theta0 = build(st, STICK, sysf, sysi, rmap, R)
            violated = violated_at_start(st, STICK, R, theta0, int(sysf[STICK + 1, L.SYS_K]),
                                         modes[STICK + 1], prm)
            built = violated < 0
        if not built:
            mode = SLIP_FORWARD if violated == L.END_BREAKAWAY_FORWARD else SLIP_BACKWARD
            theta0 = build(st, mode, sysf, sysi, rmap, R)
            slide_violated = violated_at_start(st, mode, R, theta0, int(sysf[mode + 1, L.SYS_K]),
                                               modes[mode + 1], prm)
            if slide_violated >= 0:
                # neither phase can start: a numerically degenerate corner; keep sticking
                mode, degenerate = STICK, True
            else:
                built = True
    st[L.ST_MODE] = mode
    if mode == STICK and before != STICK:
        st[L.ST_STICKS] += 1
        st[L.ST_INADMISSIBLE] = 0.0
    if not built:
        theta0 = build(st, mode, sysf, sysi, rmap, R)
    st[L.ST_THETA0] = theta0
    mi = mode + 1
    y = np.empty(7)
    point(R, int(sysf[mi, L.SYS_K]), modes[mi], theta0, alpha, 0.0, y)
    inadmissible = (mode == STICK and prm[L.PRM_BIDIRECTIONAL] == 0.0
                    and st[L.ST_INADMISSIBLE] == 0.0
                    and y[CONTACT_FORCE] >= prm[L.PRM_STATIC] - ZERO_TOL)
    if inadmissible:
        st[L.ST_INADMISSIBLE] = 1.0
    flags = L.FLAG_DEGENERATE if degenerate else 0
    if mode != before:
        if before != STICK and mode != STICK:
            flags |= L.FLAG_REVERSAL
        if touch:
            flags |= L.FLAG_TOUCH
        record(st, evb, L.KIND_MODE, before, mode, mode, y, cause, flags)
    elif cause == L.END_ZERO_VELOCITY:
        record(st, evb, L.KIND_TOUCH, before, mode, mode, y, cause, flags)
    if inadmissible:
        record(st, evb, L.KIND_INADMISSIBLE, mode, mode, mode, y, cause, 0)
    return search(st, 0.0, R, work, sysf, modes, ext, prm)


@compiled
def finish(st, y, R, work, sysf, sysi, rmap, modes, ext, prm, evb):
    """End the current phase at its end point (outputs y there), start the next one."""
    s_end, reason, touch = st[L.ST_END_S], int(st[L.ST_END_REASON]), st[L.ST_END_TOUCH] != 0.0
    if reason == L.END_INADMISSIBLE:
        # forward_only: report once that the passive force reached +1 (section 3) and go on
        # with the same stick phase, now without that check
        st[L.ST_INADMISSIBLE] = 1.0
        st[L.ST_NOW] = max(st[L.ST_NOW], add((st[L.ST_TAU0_HI], st[L.ST_TAU0_LO]), s_end)[0])
        record(st, evb, L.KIND_INADMISSIBLE, STICK, STICK, STICK, y, reason, 0)
        return search(st, s_end, R, work, sysf, modes, ext, prm)
    mi = int(st[L.ST_MODE]) + 1
    k = int(sysf[mi, L.SYS_K])
    leaving = -1
    if (reason == L.END_BREAKAWAY_FORWARD or reason == L.END_BREAKAWAY_BACKWARD) and not touch:
        # the stick that would restart here is this one continued: if its threshold function
        # crosses with a clear slope, sticking is inadmissible (eq. 6) without building it
        F = np.empty((2, 5 + 2 * k))
        names = np.empty(2, np.int64)
        nf = functions(st, STICK, R, k, prm, F, names)
        for i in range(nf):
            if names[i] == reason:
                slope = value_and_derivative(F[i], k, modes[mi], st[L.ST_THETA0], st[L.ST_ALPHA],
                                             s_end)[1]
                if slope < -ZERO_TOL:
                    leaving = reason
    for r in range(4):
        st[L.ST_X + r] = y[r]
    st[L.ST_X + X_ETA] = y[ETA]
    if reason == L.END_SETPOINT:
        # the ramp's end is kept exact in absolute time, not as tau0 + s
        _, st[L.ST_TAU0_HI], st[L.ST_TAU0_LO] = ramp_end(st)
    else:
        st[L.ST_TAU0_HI], st[L.ST_TAU0_LO] = add((st[L.ST_TAU0_HI], st[L.ST_TAU0_LO]), s_end)
    st[L.ST_S] = 0.0
    st[L.ST_NOW] = max(st[L.ST_NOW], st[L.ST_TAU0_HI])
    if st[L.ST_RUNNING] != 0.0 and reason == L.END_SETPOINT:
        st[L.ST_W] = st[L.ST_TARGET]                                 # DriveState.advanced
        if st[L.ST_W] == 0.0:
            st[L.ST_RUNNING] = 0.0
    elif st[L.ST_RUNNING] != 0.0:
        st[L.ST_W] = st[L.ST_W] + acceleration(st) * s_end          # DriveState.advanced
        acc = acceleration(st)                                   # Ramp.synced
        if acc:
            st[L.ST_W] = st[L.ST_RAMP_W] + acc * difference(
                (st[L.ST_TAU0_HI], st[L.ST_TAU0_LO]), (st[L.ST_RAMP_HI], st[L.ST_RAMP_LO]))
    if prm[L.PRM_ONE_MASS] != 0.0:
        velocity = 0.0
        if st[L.ST_RUNNING] != 0.0:
            alpha = st[L.ST_ALPHA]
            velocity = st[L.ST_W] + st[L.ST_U] * alpha * math.cos(alpha * st[L.ST_TAU0_HI])
        st[L.ST_X + XI1_DOT] = velocity
    if reason == L.END_SETPOINT:
        before = int(st[L.ST_MODE])
        kind = L.CAUSE_DRIVE_STOP if st[L.ST_RUNNING] == 0.0 else L.CAUSE_SETPOINT_REACHED
        record(st, evb, kind, before, before, before, y, kind, 0)
        if before == STICK:
            return settle(st, kind, False, -1, R, work, sysf, sysi, rmap, modes, ext, prm, evb)
        if abs(st[L.ST_X + XI2_DOT]) <= SETPOINT_TIE:
            # a slide that stops with the drive: m at rest, as integrator._finish decides
            st[L.ST_X + XI2_DOT] = 0.0
            return settle(st, L.END_ZERO_VELOCITY, False, -1, R, work, sysf, sysi, rmap, modes,
                          ext, prm, evb)
    if reason == L.END_RESTART or reason == L.END_SETPOINT:
        shift_offset(st)
        st[L.ST_THETA0] = build(st, int(st[L.ST_MODE]), sysf, sysi, rmap, R)
        return search(st, 0.0, R, work, sysf, modes, ext, prm)
    if reason == L.END_ZERO_VELOCITY:
        st[L.ST_X + XI2_DOT] = 0.0
    return settle(st, reason, touch, leaving, R, work, sysf, sysi, rmap, modes, ext, prm, evb)


@compiled
def step(action, st, R, work, sysf, sysi, rmap, modes, ext, prm, tau_end, limit, sample_at,
         sample_step, out, out_mode, audit, evb, powers, powers_step):
    """
    Run one kernel action on the state in st; return why it stopped (``layout.STOP_*``).

    RUN phases towards tau_end, SETTLE at the present state, SEARCH the present phase's end,
    or START a phase of the present mode at the present state.  RUN stops where tau_end lies
    inside the current phase (STOP_INSIDE) or before what the Python layer handles.
    ``limit`` < 0: no phase budget.  ``powers``: the sample step's tables of each mode system
    (``fill_powers``), made where ``powers_step`` does not name this step.
    """
    if action == L.SETTLE:
        status = settle(st, int(st[L.ST_CAUSE]), False, -1, R, work, sysf, sysi, rmap, modes,
                        ext, prm, evb)
        return status
    if action == L.SEARCH:
        return search(st, st[L.ST_S], R, work, sysf, modes, ext, prm)
    if action == L.START:
        shift_offset(st)
        st[L.ST_THETA0] = build(st, int(st[L.ST_MODE]), sysf, sysi, rmap, R)
        return search(st, 0.0, R, work, sysf, modes, ext, prm)
    if action != L.RUN:
        return L.STOP_DONE
    y = np.empty(7)
    scratch = np.empty(SCRATCH if sample_at.size else 0)
    while True:
        if st[L.ST_END_REASON] == L.END_UNKNOWN:
            if search(st, st[L.ST_S], R, work, sysf, modes, ext, prm) == L.STOP_SPLIT_LIMIT:
                return L.STOP_SPLIT_LIMIT
        s_end = st[L.ST_END_S]
        tau_at_end = st[L.ST_TAU_AT_END]
        if tau_end < tau_at_end:
            return L.STOP_INSIDE
        if limit >= 0 and st[L.ST_FINISHED] >= limit:
            return L.STOP_BUDGET
        mi = int(st[L.ST_MODE]) + 1
        k = int(sysf[mi, L.SYS_K])
        theta0 = st[L.ST_THETA0]
        point(R, k, modes[mi], theta0, st[L.ST_ALPHA], s_end, y)
        if sysf[mi, L.SYS_GROWTH] > 0.0:
            norm = 0.0
            for r in range(7):
                norm += y[r] * y[r]
            if not norm <= _LIMIT_SQUARED:
                return L.STOP_DIVERGED
        pos = int(st[L.ST_POS])
        count = 0
        if pos < sample_at.size and sample_at[pos] < tau_at_end:
            # the samples before the phase's end (sample_at sorted): a binary search
            count = np.searchsorted(sample_at[pos:], tau_at_end)
        if count:
            if sample_step > 0.0 and powers_step[mi] != sample_step:
                fill_powers(k, modes[mi], st[L.ST_ALPHA], sample_step, -1, powers[mi])
                powers_step[mi] = sample_step
            sampled(R, k, modes[mi], theta0, st[L.ST_ALPHA], st[L.ST_TAU0_HI], st[L.ST_TAU0_LO],
                    st[L.ST_OFF_HI], st[L.ST_OFF_LO], int(st[L.ST_MODE]), sample_at, pos, count,
                    sample_step, out, out_mode, powers[mi], scratch)
            st[L.ST_POS] = pos + count
        if s_end > st[L.ST_S]:
            if prm[L.PRM_AUDIT] != 0.0:
                audit_stretch(R, k, modes[mi], theta0, st[L.ST_ALPHA], st[L.ST_S], s_end,
                              sysf[mi, L.SYS_PANEL], prm[L.PRM_ONE_MASS] != 0.0, prm[L.PRM_SIGMA],
                              prm[L.PRM_D], audit)
            st[L.ST_S] = s_end
        st[L.ST_ZERO_LENGTH] = st[L.ST_ZERO_LENGTH] + 1 if s_end <= 0.0 else 0.0
        if st[L.ST_ZERO_LENGTH] > CHATTER_LIMIT:
            return L.STOP_CHATTER
        st[L.ST_FINISHED] += 1
        work[L.WORK_PHASES] += 1
        if finish(st, y, R, work, sysf, sysi, rmap, modes, ext, prm, evb) == L.STOP_SPLIT_LIMIT:
            return L.STOP_SPLIT_LIMIT
        if st[L.ST_EVENTS] > L.EVENT_CAPACITY - 8:
            return L.STOP_BUFFER
