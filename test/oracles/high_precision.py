"""
High-precision recomputation of a given phase sequence of the hybrid stick-slip system.

Every phase is linear with polynomial plus harmonic forcing, so it is an autonomous linear
system once the state is augmented by the forcing functions::

    z = (xi1, xi2, xi1', xi2', 1, tau, tau^2, sin(alpha tau), cos(alpha tau)),   z' = M z

and z(tau + h) = expm(M h) z(tau) exactly.  The mode (slide forward/backward, stick) and
whether the drive still runs fix M.  Given the kinds and order of the events of some run
(the core's or the scipy reference's), this module chains the same phases in mpmath at 40
digits: it steps through each phase with the exact propagator expm(M h), and finds the switching
time with ``mpmath.findroot`` on the Taylor series of the exact solution, started at the time the
run under test reported.  Between grid points it checks that the switching function kept its
sign, so a switch missed by the run under test shows up as ``MissedSwitch``.

Nothing here is shared with ``stickslip_ros`` or with the scipy reference.
"""

from dataclasses import dataclass

import mpmath
from mpmath import mp, mpf

STICK, FORWARD, BACKWARD = 0, 1, -1
FIXED_TIME_KINDS = ('drive_stop', 'setpoint_reached')
#: events that change no mode and are not switching points of the physics
SKIPPED_KINDS = ()
# Points at which the switching function's sign is checked before a located root.
SIGN_SAMPLES = 16


class MissedSwitch(AssertionError):
    """
    The exact solution switches before the event the run under test reported.

    ``partial`` holds the recomputed times of the events before it.
    """

    partial = None


@dataclass
class HPResult:
    """Switching times (mpf) and states (after each event) of the recomputed chain."""

    taus: list
    kinds: list
    states: list

    def errors(self, events):
        """|tau_event - tau_exact| for each event, as floats."""
        return [float(abs(mpf(e.tau) - t)) for e, t in zip(events, self.taus)]


def _mp_groups(p):
    """Return the dimensionless groups as exact mpf images of the given doubles."""
    names = ('mu', 'sigma', 'D', 'v', 'a', 'u', 'alpha', 'rho', 'D_star')
    return {n: mpf(float(getattr(p, n))) for n in names}


class Chain:
    """Exact propagation of the phases of one parameter set (use inside mp.workdps)."""

    def __init__(self, p, step):
        if getattr(p, 'model', 'two_mass') != 'two_mass':
            raise ValueError('high-precision chain models the two-mass system only')
        if getattr(p, 'setpoint', 0.0) != 0.0:
            raise ValueError('high-precision chain models the paper drive only (setpoint 0)')
        self.g = g = _mp_groups(p)
        self.bidirectional = getattr(p, 'direction', 'forward_only') == 'bidirectional'
        self.h = mpf(step)
        # Eq. (7): the drive stops when v + a tau = 0 and keeps eta(tau_s) afterwards.
        self.tau_s = -g['v'] / g['a'] if g['a'] < 0 else mpmath.inf
        if mpmath.isfinite(self.tau_s):
            ts = self.tau_s
            self.eta_s = g['v'] * ts + g['a'] * ts ** 2 / 2 + g['u'] * mpmath.sin(g['alpha'] * ts)
        else:
            self.eta_s = mpf(0)
        self._M = {}
        self._P = {}
        self.eps_guard = mpf(10) ** (-mp.dps + 12)

    def matrix(self, mode, drive_on):
        """Augmented system matrix M for one mode (list of 9 rows)."""
        key = (mode, drive_on)
        if key in self._M:
            return self._M[key]
        g = self.g
        mu, sigma, D, Ds, rho = g['mu'], g['sigma'], g['D'], g['D_star'], g['rho']
        M = [[mpf(0)] * 9 for _ in range(9)]
        M[0][2] = mpf(1)
        # Row 2: mu xi1'' = sigma eta - 2 D (xi1' - xi2') - (1 + sigma) xi1 + xi2, eqs. (8)/(9).
        M[2][0] = -(1 + sigma) / mu
        M[2][1] = 1 / mu
        M[2][2] = -2 * D / mu
        M[2][3] = 2 * D / mu
        if drive_on:
            M[2][5] = sigma * g['v'] / mu          # eta = v tau + a tau^2 / 2 + u sin(alpha tau)
            M[2][6] = sigma * g['a'] / 2 / mu
            M[2][7] = sigma * g['u'] / mu
        else:
            M[2][4] = sigma * self.eta_s / mu
        if mode != STICK:
            M[1][3] = mpf(1)
            # Row 3: xi2'' = 2 D (xi1' - xi2') + xi1 - xi2 - rho sgn + 2 D* xi2', eqs. (1), (8).
            M[3][0] = mpf(1)
            M[3][1] = mpf(-1)
            M[3][2] = 2 * D
            M[3][3] = -2 * D + 2 * Ds
            M[3][4] = -rho * mode
        M[5][4] = mpf(1)
        M[6][5] = mpf(2)
        M[7][8] = g['alpha']
        M[8][7] = -g['alpha']
        self._M[key] = M
        return M

    def propagator(self, mode, drive_on):
        """expm(M h) for the grid step h."""
        key = (mode, drive_on)
        if key not in self._P:
            E = mpmath.expm(mpmath.matrix(self.matrix(mode, drive_on)) * self.h)
            self._P[key] = [[E[i, j] for j in range(9)] for i in range(9)]
        return self._P[key]

    def initial_state(self):
        """
        Eq. (13): the polynomial particular solution of the first-order sliding system.

        For y' = A y + b0 + b1 tau + b2 tau^2 the ansatz y = p0 + p1 tau + p2 tau^2 gives
        A p2 = -b2, A p1 = 2 p2 - b1, A p0 = p1 - b0 (u = 0 part of the drive, mode +1).
        """
        M = self.matrix(FORWARD, True)
        A = mpmath.matrix([[M[i][j] for j in range(4)] for i in range(4)])
        b0 = mpmath.matrix([M[i][4] for i in range(4)])
        b1 = mpmath.matrix([M[i][5] for i in range(4)])
        b2 = mpmath.matrix([M[i][6] for i in range(4)])
        p2 = mpmath.lu_solve(A, -b2)
        p1 = mpmath.lu_solve(A, 2 * p2 - b1)
        p0 = mpmath.lu_solve(A, p1 - b0)
        return [p0[0], p0[1], p0[2], p0[3], mpf(1), mpf(0), mpf(0), mpf(0), mpf(1)]

    def passive_force(self, z):
        """Eq. (10) while sticking: F = xi2* - xi1 - 2 D xi1'."""
        return z[1] - z[0] - 2 * self.g['D'] * z[2]

    def taylor(self, z, mode, drive_on, reach):
        """Taylor coefficients w_k = M^k z / k! valid to working precision for |d| <= reach."""
        M = self.matrix(mode, drive_on)
        norm = max(sum(abs(x) for x in row) for row in M)
        eps = mpf(10) ** (-mp.dps - 5)
        w = [list(z)]
        term = mpf(1)
        k = 0
        while True:
            k += 1
            w.append([mpmath.fdot(row, w[-1]) / k for row in M])
            term = term * norm * reach / k
            if k > 8 and term < eps:
                return w

    def guard(self, kind):
        """Switching function as (coefficients over z, constant)."""
        D = self.g['D']
        zero = [mpf(0)] * 9
        if kind == 'velocity':
            c = list(zero)
            c[3] = mpf(1)
            return c, mpf(0)
        if kind in ('force+1', 'force-1'):
            c = list(zero)
            c[0], c[1], c[2] = mpf(-1), mpf(1), -2 * D
            return c, mpf(1) if kind == 'force+1' else mpf(-1)
        raise ValueError(kind)

    def guards(self, mode, drive_on):
        """
        Return the admissibility functions of a mode as (c, c0, cM) over the augmented state.

        g = c . z + c0 is positive while the mode is admissible and g' = cM . z: xi2' (signed
        by the sliding direction) while sliding, F + 1 (and 1 - F when bidirectional) while
        sticking.
        """
        key = ('guards', mode, drive_on)
        if key in self._M:
            return self._M[key]
        if mode == STICK:
            c, c0 = self.guard('force+1')
            out = [(c, c0)]
            if self.bidirectional:
                c, c0 = self.guard('force-1')
                out.append(([-x for x in c], -c0))
        else:
            c, c0 = self.guard('velocity')
            out = [([mode * x for x in c], c0)]
        M = self.matrix(mode, drive_on)
        result = [(c, c0, [mpmath.fsum(c[i] * M[i][j] for i in range(9)) for j in range(9)])
                  for c, c0 in out]
        self._M[key] = result
        return result


def recompute(p, events, dps=40, step=0.25, disturbance_taus=None, check=True,
              same_tau=1e-12):
    """
    Chain the phase sequence given by ``events`` exactly; return an :class:`HPResult`.

    ``events`` need attributes tau, kind, mode_before, mode_after and info (the core's Event
    or the scipy reference's RefEvent).  The drive stop is placed at the exact -v/a; each
    disturbance at ``disturbance_taus[j]`` (exact values, e.g. strings or mpf) when given,
    else at the reported tau.  Events within ``same_tau`` of the previous one are taken as
    happening at the same instant (mode changes caused by a disturbance).
    """
    with mp.workdps(dps):
        chain = Chain(p, step)
        z = chain.initial_state()
        mode = FORWARD if z[3] > 0 else STICK
        drive_on = True
        t = mpf(0)
        prev_reported = 0.0
        i_dist = 0
        taus, kinds, states = [], [], []
        try:
            for e in events:
                reported = float(e.tau)
                if e.kind in SKIPPED_KINDS:
                    continue
                if e.kind in FIXED_TIME_KINDS or e.kind == 'disturbance':
                    if e.kind == 'disturbance':
                        if disturbance_taus is not None:
                            t_ev = mpf(disturbance_taus[i_dist])
                        else:
                            t_ev = mpf(reported)
                        i_dist += 1
                    else:
                        t_ev = chain.tau_s
                    z = _advance_to(chain, z, t, t_ev, mode, drive_on, check)
                    t = t_ev
                    if e.kind in FIXED_TIME_KINDS:
                        drive_on = False
                    else:
                        z = _apply_disturbance(z, e.info)
                elif abs(reported - prev_reported) <= same_tau and taus:
                    pass                          # instantaneous consequence of the previous event
                else:
                    t, z = _locate(chain, z, t, reported, mode, drive_on, e, check)
                mode = _mode_after(e, mode)
                if mode == STICK or e.mode_before == STICK:
                    z[3] = mpf(0)                 # exactly at rest at a stick boundary
                prev_reported = reported
                taus.append(+t)
                kinds.append(e.kind)
                states.append(list(z))
        except MissedSwitch as exc:
            # Keep what was verified: the exact times up to the event before the miss.
            exc.partial = HPResult(taus, kinds, states)
            raise
        return HPResult(taus, kinds, states)


def _mode_after(e, mode):
    after = int(e.mode_after)
    if e.kind in FIXED_TIME_KINDS and after != mode:
        raise AssertionError(f'{e.kind} at {e.tau} changes the mode {mode} -> {after}')
    return after


def _apply_disturbance(z, info):
    z = list(z)
    kind = info.get('type')
    if kind == 'stop':
        z[3] = mpf(0)
    elif kind == 'impulse':
        z[2] += mpf(float(info.get('d_xi1_dot', 0.0)))
        z[3] += mpf(float(info.get('d_xi2_dot', 0.0)))
    elif kind == 'displacement':
        z[0] += mpf(float(info.get('d_xi1', 0.0)))
        z[1] += mpf(float(info.get('d_xi2', 0.0)))
    else:
        raise ValueError(f'disturbance type {kind!r} not supported by the recomputation')
    return z


def _step_grid(chain, z, t, t_target, mode, drive_on, check):
    """
    Step on the grid t + k h while it stays <= t_target; check the mode stays admissible.

    Each admissibility function g must stay positive at the grid points, and wherever g' turns
    from negative to positive inside a step, at the local minimum found there too: a double
    crossing or a touch between two grid points cannot pass unseen (the step h is far below
    the half-periods of the system, so g has at most one minimum per step).
    """
    P = chain.propagator(mode, drive_on)
    guards = chain.guards(mode, drive_on) if check else []
    n = int(mpmath.floor((t_target - t) / chain.h))
    slopes = [mpmath.fdot(cM, z) for _, _, cM in guards]
    for _ in range(max(n, 0)):
        z_prev = z
        z = [mpmath.fdot(row, z) for row in P]
        t = t + chain.h
        for k, (c, c0, cM) in enumerate(guards):
            g = mpmath.fdot(c, z) + c0
            slope = mpmath.fdot(cM, z)
            if g <= 0:
                raise MissedSwitch(f'mode {mode} no longer admissible at tau={float(t):.12g} '
                                   f'(before the reported switch at {float(t_target):.12g})')
            if slopes[k] < 0 < slope:
                g_min, s_min = _local_minimum(chain, z_prev, mode, drive_on, c, c0, cM)
                # A phase that starts on its boundary with zero slope (breakaway with rho = 1)
                # has its minimum at the start, g = 0 to working precision: not a crossing.
                if g_min < -chain.eps_guard:
                    raise MissedSwitch(
                        f'mode {mode} inadmissible inside a grid step, near '
                        f'tau={float(t - chain.h + s_min):.12g} (double crossing or touch '
                        f'before the reported switch at {float(t_target):.12g})')
            slopes[k] = slope
    return z, t


def _local_minimum(chain, z, mode, drive_on, c, c0, cM):
    """Return (g, s) at the minimum of g = c . z(s) + c0 for s in (0, h), g'(0) < 0 < g'(h)."""
    w = chain.taylor(z, mode, drive_on, chain.h)
    gc = [mpmath.fdot(c, wk) for wk in w]
    dc = [k * x for k, x in enumerate(gc)][1:]
    s_min = mpmath.findroot(lambda s: _horner(dc, s), (mpf(0), chain.h), solver='anderson')
    return _horner(gc, s_min) + c0, s_min


def _advance_to(chain, z, t, t_ev, mode, drive_on, check):
    z, t_a = _step_grid(chain, z, t, t_ev, mode, drive_on, check)
    d = t_ev - t_a
    w = chain.taylor(z, mode, drive_on, max(abs(d), mpf(1) / 1000))
    return _eval(w, d)


def _eval(w, d):
    out = [mpf(0)] * len(w[0])
    for wk in reversed(w):
        out = [o * d + x for o, x in zip(out, wk)]
    return out


def _horner(coeffs, d):
    """sum_k coeffs[k] d**k."""
    out = mpf(0)
    for c in reversed(coeffs):
        out = out * d + c
    return out


def _guard_name(e, mode):
    if mode == STICK:
        after = int(e.mode_after)
        if after == FORWARD:
            return 'force+1'
        if after == BACKWARD or e.kind == 'inadmissible_stick':
            return 'force-1'
        raise AssertionError(f'event {e.kind} at {e.tau} leaves a stick to mode {after}')
    return 'velocity'


def _locate(chain, z, t, reported, mode, drive_on, e, check):
    """Find the switching time near ``reported``; return (tau, state at tau)."""
    t_rep = mpf(reported)
    # Leave one grid step of room before the reported time for the root search.
    z, t_a = _step_grid(chain, z, t, t_rep - chain.h, mode, drive_on, check)
    reach = (t_rep - t_a) + 2 * chain.h
    w = chain.taylor(z, mode, drive_on, reach)
    if e.kind == 'touch':
        # Grazing: xi2' touches 0 where xi2'' = 0; locate the tangency, then verify it.
        M = chain.matrix(mode, drive_on)
        coeffs = [mpmath.fdot(M[3], wk) for wk in w]
        const = mpf(0)
    else:
        c, const = chain.guard(_guard_name(e, mode))
        coeffs = [mpmath.fdot(c, wk) for wk in w]

    dcoeffs = [k * ck for k, ck in enumerate(coeffs)][1:]

    def f(d):
        return _horner(coeffs, d) + const

    def df(d):
        return _horner(dcoeffs, d)

    d0 = t_rep - t_a
    d = mpmath.findroot(f, d0, solver='newton', df=df)
    if not (0 <= d <= reach):
        raise AssertionError(f'{e.kind}: root at {float(t_a + d)} outside the searched range')
    if check and e.kind != 'touch':
        # No earlier sign change of the switching function inside the last interval.
        start_sign = None
        for j in range(1, SIGN_SAMPLES):
            val = f(d * j / SIGN_SAMPLES)
            if start_sign is None:
                if val != 0:
                    start_sign = mpmath.sign(val)
            elif mpmath.sign(val) != start_sign and val != 0:
                near = float(t_a + d * j / SIGN_SAMPLES)
                raise MissedSwitch(f'{e.kind} reported at {reported}: the switching function '
                                   f'changes sign earlier, near {near}')
    z_ev = _eval(w, d)
    if e.kind == 'touch' and abs(z_ev[3]) > mpf(10) ** -12:
        raise AssertionError(f"touch at {reported}: xi2' = {float(z_ev[3])} at the tangency")
    return t_a + d, z_ev
