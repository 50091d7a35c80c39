"""
The phase loop, compiled: build a phase, search its end, switch (eqs. 5, 6, 9), go on.

The rules of ``integrator``, ``switching`` and ``drive`` for the ends a phase reaches by
itself (restart, the drive ramp's end, a slide reaching xi2' = 0, breakaway, the inadmissible
report), over the arrays of ``layout``.  ``step`` runs phases until the requested tau lies
inside one, or until something the Python layer handles: a work limit, divergence, switching
chatter, a search out of splits, a full event buffer.  ``SETTLE`` and ``SEARCH`` do one of its parts for a disturbance or a
restart decided in Python.
"""

import math

import numpy as np

from stickslip_ros.core.budget import CHATTER_LIMIT, STATE_LIMIT
from stickslip_ros.core.equations import (CONTACT_FORCE, ETA, SLIP_BACKWARD, SLIP_FORWARD,
                                          STICK, X_ETA, XI1, XI1_DOT, XI2, XI2_DOT)
from stickslip_ros.core.events import MAX_SPLITS, ZERO_TOL
from stickslip_ros.core.kernel.jit import compiled
from stickslip_ros.core.kernel.layout import (
    CAUSE_DRIVE_STOP, CAUSE_SETPOINT_REACHED, END_BREAKAWAY_BACKWARD, END_BREAKAWAY_FORWARD, END_INADMISSIBLE,
    END_RESTART, END_SETPOINT, END_UNKNOWN, END_ZERO_VELOCITY, EV_AFTER, EV_BEFORE, EV_CAUSE,
    EV_FLAGS, EV_KIND, EV_OFF_HI, EV_OFF_LO, EV_SNAP_MODE, EV_TAU, EV_VALUE, EV_Y, EVENT_CAPACITY,
    FLAG_DEGENERATE, FLAG_REVERSAL, FLAG_TOUCH, KIND_INADMISSIBLE, KIND_MODE, KIND_TOUCH,
    PRM_AUDIT, PRM_BIDIRECTIONAL, PRM_D, PRM_ONE_MASS, PRM_SIGMA, PRM_STATIC, RUN, SEARCH,
    SETTLE, START, ST_ALPHA, ST_BUILDS, ST_CAUSE, ST_END_REASON, ST_END_S, ST_END_TOUCH, ST_EVENTS, ST_FINISHED,
    ST_INADMISSIBLE, ST_MODE, ST_NOW, ST_OFF_HI, ST_OFF_LO, ST_POS, ST_RAMP_HI, ST_RAMP_LO,
    ST_RAMP_W, ST_RATE, ST_RUNNING, ST_S, ST_SPLIT_A, ST_SPLIT_B, ST_STICKS, ST_TARGET,
    ST_TAU0_HI, ST_TAU0_LO, ST_TAU_AT_END, ST_THETA0, ST_U, ST_W, ST_X, ST_ZERO_LENGTH,
    STOP_BUDGET, STOP_BUFFER, STOP_CHATTER, STOP_DIVERGED, STOP_DONE, STOP_INSIDE,
    STOP_SPLIT_LIMIT, SYS_GROWTH, SYS_H, SYS_K, SYS_N, SYS_PANEL, SYS_RESTART,
    WORK_PHASES)
from stickslip_ros.core.kernel.outputs import audit_stretch, point, samples
from stickslip_ros.core.kernel.search import (FOUND, grid_search, SPLIT_BUDGET, SPLIT_LIMIT,
                                              SPLITS, starts_admissible, value_and_derivative)
from stickslip_ros.core.phase import RESTART_STEPS
from stickslip_ros.core.switching import SETPOINT_TIE

_LIMIT_SQUARED = STATE_LIMIT ** 2
_TWO_PI_1, _TWO_PI_2, _TWO_PI_3 = 6.283185303211212, 3.968374073792802e-09, 2.4492935982947064e-16


# ------------------------------------------------------------- double-double (double_double)

@compiled
def two_sum(a, b):
    """Return s, e with s + e == a + b exactly."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@compiled
def add(hi, lo, x):
    """(hi, lo) + x as a normalised pair."""
    h, e = two_sum(hi, x)
    return two_sum(h, e + lo)


@compiled
def phase_angle(alpha, hi, lo):
    """``double_double.phase_angle``: alpha (hi + lo) reduced to about [-pi, pi]."""
    p = alpha * hi
    c = 134217729.0 * alpha
    ah = c - (c - alpha)
    al = alpha - ah
    c = 134217729.0 * hi
    bh = c - (c - hi)
    bl = hi - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    k = np.rint(p / (_TWO_PI_1 + _TWO_PI_2))
    return (((p - k * _TWO_PI_1) - k * _TWO_PI_2) - k * _TWO_PI_3) + (e + alpha * lo)


# ------------------------------------------------------------------------ drive (drive.py)

@compiled
def acceleration(st):
    """Mean drive acceleration (``DriveState.acceleration``)."""
    if st[ST_W] == st[ST_TARGET] or st[ST_RUNNING] == 0.0:
        return 0.0
    return math.copysign(st[ST_RATE], st[ST_TARGET] - st[ST_W])


@compiled
def ramp_end(st):
    """Return (has an end, hi, lo): the absolute time the ramp reaches its setpoint."""
    if st[ST_RUNNING] == 0.0 or st[ST_W] == st[ST_TARGET]:
        return False, 0.0, 0.0
    rate = st[ST_RATE]
    duration = math.inf if rate == 0.0 else abs(st[ST_TARGET] - st[ST_RAMP_W]) / rate
    hi, lo = add(st[ST_RAMP_HI], st[ST_RAMP_LO], duration)
    return True, hi, lo


@compiled
def reaches_target(st, s):
    """``DriveState.reaches_target``."""
    if st[ST_RUNNING] == 0.0 or st[ST_W] == st[ST_TARGET]:
        return False
    w = st[ST_W] + acceleration(st) * s
    return (st[ST_TARGET] - w) * (st[ST_TARGET] - st[ST_W]) <= 0.0


# ----------------------------------------------------------------- phases (phase.ModeSystem)

@compiled
def build(st, mode, sysf, sysi, rmap, R):
    """Build the phase of ``mode`` from the state in st into R (``ModeSystem.phase``)."""
    mi = mode + 1
    st[ST_BUILDS] += 1
    alpha = st[ST_ALPHA]
    theta0 = phase_angle(alpha, st[ST_TAU0_HI], st[ST_TAU0_LO])
    f = np.empty(12)
    eta0 = st[ST_X + X_ETA]
    if st[ST_RUNNING] == 0.0:
        f[:] = 0.0
        f[0] = eta0
    else:
        acc = acceleration(st)
        u, w = st[ST_U], st[ST_W]
        f[0], f[1], f[2], f[3], f[4] = eta0 - u * math.sin(theta0), w, 0.5 * acc, u, 0.0
        f[5], f[6], f[7], f[8], f[9] = w, acc, 0.0, 0.0, u * alpha
    f[10] = 1.0
    f[11] = st[ST_X + XI2]
    n = int(sysf[mi, SYS_N])
    k = int(sysf[mi, SYS_K])
    ncol = 5 + 2 * k
    if n == 0:
        for r in range(7):
            for c in range(5):
                total = 0.0
                for j in range(12):
                    total += rmap[mi, 5 * r + c, j] * f[j]
                R[r, c] = total
    else:
        z = np.empty(n + 36)
        for i in range(n):
            z[i] = st[ST_X + sysi[mi, i]]
        sn, cs = math.sin(theta0), math.cos(theta0)
        for j in range(12):
            z[n + j] = f[j]
            z[n + 12 + j] = sn * f[j]
            z[n + 24 + j] = cs * f[j]
        for r in range(7):
            for c in range(ncol):
                total = 0.0
                row = ncol * r + c
                for j in range(n + 36):
                    total += rmap[mi, row, j] * z[j]
                R[r, c] = total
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
        names[0] = END_ZERO_VELOCITY
        return 1
    static = prm[PRM_STATIC]
    for c in range(ncol):
        F[0, c] = R[CONTACT_FORCE, c]
        F[1, c] = -R[CONTACT_FORCE, c]
    F[0, 0] += static
    F[1, 0] += static
    names[0] = END_BREAKAWAY_FORWARD
    if prm[PRM_BIDIRECTIONAL] != 0.0:
        names[1] = END_BREAKAWAY_BACKWARD
        return 2
    if st[ST_INADMISSIBLE] == 0.0:
        names[1] = END_INADMISSIBLE
        return 2
    return 1


@compiled
def violated_at_start(st, mode, R, theta0, k, modes, prm):
    """End code of the first event function that does not start admissible, else -1."""
    F = np.empty((2, 5 + 2 * k))
    names = np.empty(2, np.int64)
    nf = functions(st, mode, R, k, prm, F, names)
    for i in range(nf):
        if names[i] != END_INADMISSIBLE and not starts_admissible(F[i], k, modes,
                                                                  theta0, st[ST_ALPHA]):
            return names[i]
    return -1


@compiled
def search(st, s_from, R, work, sysf, modes, ext, prm):
    """
    Find the end of the current phase from ``s_from``: first event, restart or setpoint.

    ``integrator._search`` with ``switching.find_end``; SPLIT_LIMIT leaves the end unknown.
    """
    mi = int(st[ST_MODE]) + 1
    st[ST_END_REASON] = END_UNKNOWN
    st[ST_S] = s_from
    end_s, reason = sysf[mi, SYS_RESTART], END_RESTART
    has_end, end_hi, end_lo = ramp_end(st)
    if has_end:
        t_target = (end_hi - st[ST_TAU0_HI]) + (end_lo - st[ST_TAU0_LO])
        if t_target <= end_s:
            end_s, reason = max(t_target, 0.0), END_SETPOINT
    work[SPLIT_BUDGET] = work[SPLITS] + MAX_SPLITS
    k = int(sysf[mi, SYS_K])
    F = np.empty((2, 5 + 2 * k))
    names = np.empty(2, np.int64)
    nf = functions(st, int(st[ST_MODE]), R, k, prm, F, names)
    res = np.zeros(5)
    status = grid_search(F, nf, k, modes[mi], st[ST_THETA0], st[ST_ALPHA], ext[mi],
                         sysf[mi, SYS_H], RESTART_STEPS, end_s, s_from, work, res)
    if status == SPLIT_LIMIT:
        st[ST_SPLIT_A], st[ST_SPLIT_B] = res[2], res[3]
        return STOP_SPLIT_LIMIT
    touch = 0.0
    if status == FOUND and not (reason == END_SETPOINT and (
            end_s - res[0] <= SETPOINT_TIE or reaches_target(st, res[0]))):
        end_s, reason, touch = res[0], names[int(res[4])], res[1]
    st[ST_END_S], st[ST_END_REASON], st[ST_END_TOUCH] = end_s, reason, touch
    if reason == END_SETPOINT:
        st[ST_TAU_AT_END] = end_hi
    else:
        st[ST_TAU_AT_END] = add(st[ST_TAU0_HI], st[ST_TAU0_LO], end_s)[0]
    return STOP_DONE


# ------------------------------------------------------------------ switching (integrator)

@compiled
def shift_offset(st):
    """Move the position offset to xi2 so that relative positions stay of order one."""
    shift = st[ST_X + XI2]
    if shift != 0.0:
        st[ST_OFF_HI], st[ST_OFF_LO] = add(st[ST_OFF_HI], st[ST_OFF_LO], shift)
        st[ST_X + XI1] -= shift
        st[ST_X + X_ETA] -= shift
        st[ST_X + XI2] = 0.0


@compiled
def record(st, evb, kind, before, after, snap_mode, y, cause, flags):
    """Append an event at the present tau (``Event``) to the buffer."""
    i = int(st[ST_EVENTS])
    evb[i, EV_TAU] = st[ST_NOW]
    evb[i, EV_KIND], evb[i, EV_BEFORE], evb[i, EV_AFTER] = kind, before, after
    evb[i, EV_SNAP_MODE], evb[i, EV_CAUSE], evb[i, EV_FLAGS] = snap_mode, cause, flags
    evb[i, EV_OFF_HI], evb[i, EV_OFF_LO] = st[ST_OFF_HI], st[ST_OFF_LO]
    for r in range(7):
        evb[i, EV_Y + r] = y[r]
    evb[i, EV_VALUE] = st[ST_W]
    st[ST_EVENTS] = i + 1


@compiled
def settle(st, cause, touch, leaving, R, work, sysf, sysi, rmap, modes, ext, prm, evb):
    """
    Choose the mode at the present state (eqs. 5, 6, 9), start it, search its end.

    ``integrator._settle`` with ``switching.choose_mode``; ``leaving``: the stick's end code
    already known to be violated here (-1: none).
    """
    shift_offset(st)
    before = int(st[ST_MODE])
    xi2_dot = st[ST_X + XI2_DOT]
    degenerate = False
    built = False
    theta0 = 0.0
    alpha = st[ST_ALPHA]
    if abs(xi2_dot) > 0.0:
        mode = SLIP_FORWARD if xi2_dot > 0 else SLIP_BACKWARD
    else:
        violated = leaving
        mode = STICK
        if leaving < 0:
            theta0 = build(st, STICK, sysf, sysi, rmap, R)
            violated = violated_at_start(st, STICK, R, theta0, int(sysf[STICK + 1, SYS_K]),
                                         modes[STICK + 1], prm)
            built = violated < 0
        if not built:
            mode = SLIP_FORWARD if violated == END_BREAKAWAY_FORWARD else SLIP_BACKWARD
            theta0 = build(st, mode, sysf, sysi, rmap, R)
            slide_violated = violated_at_start(st, mode, R, theta0, int(sysf[mode + 1, SYS_K]),
                                               modes[mode + 1], prm)
            if slide_violated >= 0:
                # neither phase can start: a numerically degenerate corner; keep sticking
                mode, degenerate = STICK, True
            else:
                built = True
    st[ST_MODE] = mode
    if mode == STICK and before != STICK:
        st[ST_STICKS] += 1
        st[ST_INADMISSIBLE] = 0.0
    if not built:
        theta0 = build(st, mode, sysf, sysi, rmap, R)
    st[ST_THETA0] = theta0
    mi = mode + 1
    y = np.empty(7)
    point(R, int(sysf[mi, SYS_K]), modes[mi], theta0, alpha, 0.0, y)
    inadmissible = (mode == STICK and prm[PRM_BIDIRECTIONAL] == 0.0
                    and st[ST_INADMISSIBLE] == 0.0
                    and y[CONTACT_FORCE] >= prm[PRM_STATIC] - ZERO_TOL)
    if inadmissible:
        st[ST_INADMISSIBLE] = 1.0
    flags = FLAG_DEGENERATE if degenerate else 0
    if mode != before:
        if before != STICK and mode != STICK:
            flags |= FLAG_REVERSAL
        if touch:
            flags |= FLAG_TOUCH
        record(st, evb, KIND_MODE, before, mode, mode, y, cause, flags)
    elif cause == END_ZERO_VELOCITY:
        record(st, evb, KIND_TOUCH, before, mode, mode, y, cause, flags)
    if inadmissible:
        record(st, evb, KIND_INADMISSIBLE, mode, mode, mode, y, cause, 0)
    return search(st, 0.0, R, work, sysf, modes, ext, prm)


@compiled
def finish(st, y, R, work, sysf, sysi, rmap, modes, ext, prm, evb):
    """End the current phase at its end point (outputs y there), start the next one."""
    s_end, reason, touch = st[ST_END_S], int(st[ST_END_REASON]), st[ST_END_TOUCH] != 0.0
    if reason == END_INADMISSIBLE:
        # forward_only: report once that the passive force reached +1 (section 3) and go on
        # with the same stick phase, now without that check
        st[ST_INADMISSIBLE] = 1.0
        st[ST_NOW] = max(st[ST_NOW], add(st[ST_TAU0_HI], st[ST_TAU0_LO], s_end)[0])
        record(st, evb, KIND_INADMISSIBLE, STICK, STICK, STICK, y, reason, 0)
        return search(st, s_end, R, work, sysf, modes, ext, prm)
    mi = int(st[ST_MODE]) + 1
    k = int(sysf[mi, SYS_K])
    leaving = -1
    if (reason == END_BREAKAWAY_FORWARD or reason == END_BREAKAWAY_BACKWARD) and not touch:
        # the stick that would restart here is this one continued: if its threshold function
        # crosses with a clear slope, sticking is inadmissible (eq. 6) without building it
        F = np.empty((2, 5 + 2 * k))
        names = np.empty(2, np.int64)
        nf = functions(st, STICK, R, k, prm, F, names)
        for i in range(nf):
            if names[i] == reason:
                slope = value_and_derivative(F[i], k, modes[mi], st[ST_THETA0], st[ST_ALPHA],
                                             s_end)[1]
                if slope < -ZERO_TOL:
                    leaving = reason
    for r in range(4):
        st[ST_X + r] = y[r]
    st[ST_X + X_ETA] = y[ETA]
    if reason == END_SETPOINT:
        # the ramp's end is kept exact in absolute time, not as tau0 + s
        _, st[ST_TAU0_HI], st[ST_TAU0_LO] = ramp_end(st)
    else:
        st[ST_TAU0_HI], st[ST_TAU0_LO] = add(st[ST_TAU0_HI], st[ST_TAU0_LO], s_end)
    st[ST_S] = 0.0
    st[ST_NOW] = max(st[ST_NOW], st[ST_TAU0_HI])
    if st[ST_RUNNING] != 0.0 and reason == END_SETPOINT:
        st[ST_W] = st[ST_TARGET]                                 # DriveState.advanced
        if st[ST_W] == 0.0:
            st[ST_RUNNING] = 0.0
    elif st[ST_RUNNING] != 0.0:
        st[ST_W] = st[ST_W] + acceleration(st) * s_end          # DriveState.advanced
        acc = acceleration(st)                                   # Ramp.synced
        if acc:
            st[ST_W] = st[ST_RAMP_W] + acc * ((st[ST_TAU0_HI] - st[ST_RAMP_HI])
                                              + (st[ST_TAU0_LO] - st[ST_RAMP_LO]))
    if prm[PRM_ONE_MASS] != 0.0:
        velocity = 0.0
        if st[ST_RUNNING] != 0.0:
            velocity = st[ST_W] + st[ST_U] * st[ST_ALPHA] * math.cos(st[ST_ALPHA]
                                                                     * st[ST_TAU0_HI])
        st[ST_X + XI1_DOT] = velocity
    if reason == END_SETPOINT:
        before = int(st[ST_MODE])
        kind = CAUSE_DRIVE_STOP if st[ST_RUNNING] == 0.0 else CAUSE_SETPOINT_REACHED
        record(st, evb, kind, before, before, before, y, kind, 0)
        if before == STICK:
            return settle(st, kind, False, -1, R, work, sysf, sysi, rmap, modes, ext, prm, evb)
    if reason == END_RESTART or reason == END_SETPOINT:
        shift_offset(st)
        st[ST_THETA0] = build(st, int(st[ST_MODE]), sysf, sysi, rmap, R)
        return search(st, 0.0, R, work, sysf, modes, ext, prm)
    if reason == END_ZERO_VELOCITY:
        st[ST_X + XI2_DOT] = 0.0
    return settle(st, reason, touch, leaving, R, work, sysf, sysi, rmap, modes, ext, prm, evb)


@compiled
def step(action, st, R, work, sysf, sysi, rmap, modes, ext, prm, tau_end, limit, sample_at,
         sample_step, out, out_mode, audit, evb):
    """
    One kernel call: RUN phases towards tau_end, SETTLE at the present state, SEARCH the
    present phase's end, or START a phase of the present mode at the present state.

    RUN stops where tau_end lies inside the current phase (STOP_INSIDE) or before what the
    Python layer handles (``layout.STOP_*``).  ``limit`` < 0: no phase budget.
    """
    if action == SETTLE:
        status = settle(st, int(st[ST_CAUSE]), False, -1, R, work, sysf, sysi, rmap, modes,
                        ext, prm, evb)
        return status
    if action == SEARCH:
        return search(st, st[ST_S], R, work, sysf, modes, ext, prm)
    if action == START:
        shift_offset(st)
        st[ST_THETA0] = build(st, int(st[ST_MODE]), sysf, sysi, rmap, R)
        return search(st, 0.0, R, work, sysf, modes, ext, prm)
    if action != RUN:
        return STOP_DONE
    y = np.empty(7)
    while True:
        if st[ST_END_REASON] == END_UNKNOWN:
            if search(st, st[ST_S], R, work, sysf, modes, ext, prm) == STOP_SPLIT_LIMIT:
                return STOP_SPLIT_LIMIT
        s_end, reason = st[ST_END_S], int(st[ST_END_REASON])
        tau_at_end = st[ST_TAU_AT_END]
        if tau_end < tau_at_end:
            return STOP_INSIDE
        if limit >= 0 and st[ST_FINISHED] >= limit:
            return STOP_BUDGET
        mi = int(st[ST_MODE]) + 1
        k = int(sysf[mi, SYS_K])
        theta0 = st[ST_THETA0]
        point(R, k, modes[mi], theta0, st[ST_ALPHA], s_end, y)
        if sysf[mi, SYS_GROWTH] > 0.0:
            norm = 0.0
            for r in range(7):
                norm += y[r] * y[r]
            if not norm <= _LIMIT_SQUARED:
                return STOP_DIVERGED
        pos = int(st[ST_POS])
        count = 0
        while pos + count < sample_at.size and sample_at[pos + count] < tau_at_end:
            count += 1
        if count:
            samples(R, k, modes[mi], theta0, st[ST_ALPHA], st[ST_TAU0_HI], st[ST_TAU0_LO],
                    st[ST_OFF_HI], st[ST_OFF_LO], int(st[ST_MODE]), sample_at, pos, count,
                    sample_step, out, out_mode)
            st[ST_POS] = pos + count
        if s_end > st[ST_S]:
            if prm[PRM_AUDIT] != 0.0:
                audit_stretch(R, k, modes[mi], theta0, st[ST_ALPHA], st[ST_S], s_end,
                              sysf[mi, SYS_PANEL], prm[PRM_ONE_MASS] != 0.0, prm[PRM_SIGMA],
                              prm[PRM_D], audit)
            st[ST_S] = s_end
        st[ST_ZERO_LENGTH] = st[ST_ZERO_LENGTH] + 1 if s_end <= 0.0 else 0.0
        if st[ST_ZERO_LENGTH] > CHATTER_LIMIT:
            return STOP_CHATTER
        st[ST_FINISHED] += 1
        work[WORK_PHASES] += 1
        if finish(st, y, R, work, sysf, sysi, rmap, modes, ext, prm, evb) == STOP_SPLIT_LIMIT:
            return STOP_SPLIT_LIMIT
        if st[ST_EVENTS] > EVENT_CAPACITY - 8:
            return STOP_BUFFER
