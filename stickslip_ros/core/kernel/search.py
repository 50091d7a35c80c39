"""
The switching-point search of ``root_search``, compiled: a modal phase's event functions, its grid.

The same method and the same decisions as ``root_search.first_event_on_grid`` (the numpy path, the
reference it is tested against): the chord bound min g >= min(g(a), g(b)) - M2 (b - a)**2 / 8 on
every grid interval, refinement of the intervals it cannot clear, a local minimum located from
g', roots by Brent's method (``brent``).  The grid is scanned in order and the search stops at
the first interval that holds a zero; g' is evaluated only where needed.  An event function is
a row of a phase's real form (``event_rows``).

Status codes: FOUND (res = [s, touch]), NONE, SPLIT_LIMIT (res[2:4] = the interval [a, b]).
"""

import math

import numpy as np

from stickslip_ros.core.jit import compiled
# (brent and derivative_at_zero: the parts of the search, reachable from it too)
from stickslip_ros.core.kernel.brent import brent, crossing, minimum, root  # noqa: F401
from stickslip_ros.core.kernel.event_rows import (derivative_at_zero,  # noqa: F401
                                                  derivative_bound, start_exclusion,
                                                  value_and_derivative)
from stickslip_ros.core.root_search import GRID_PREFIX, MIN_WIDTH, TOUCH_TOL, ZERO_TOL

FOUND, NONE, SPLIT_LIMIT = 1, 0, -1
_LONG = 64      # grid intervals from which a scan's values are summed over views
# work counters: grid intervals scanned, intervals split, the split budget of this phase
SCAN_STEPS, SPLITS, SPLIT_BUDGET = 0, 1, 2


@compiled
def _split(work, a, b, res):
    """Count one split; False past the phase's budget (the interval kept in res[2:4])."""
    work[SPLITS] += 1
    if work[SPLITS] > work[SPLIT_BUDGET]:
        res[2] = a
        res[3] = b
        return False
    return True


@compiled
def first_zero(c, k, modes, theta0, alpha, a, b, ga, gb, da, db, work, res):
    """``root_search._first_zero`` depth first on a stack: first zero in (a, b] given g(a) > 0."""
    stack = [(a, b, ga, gb, da, db)]
    while len(stack):
        a, b, ga, gb, da, db = stack.pop()
        if gb <= 0.0:
            ok, s = root(c, k, modes, theta0, alpha, a, b)
            if ok:
                res[0], res[1] = s, 0.0
                return FOUND
            gb, db = value_and_derivative(c, k, modes, theta0, alpha, b)
        width = b - a
        m2 = derivative_bound(c, k, modes, alpha, 2, a, b)
        if min(ga, gb) > m2 * width * width / 8.0:
            continue
        if da < 0.0 < db:
            s_min = minimum(c, k, modes, theta0, alpha, a, b)
            g_min = value_and_derivative(c, k, modes, theta0, alpha, s_min)[0]
            if g_min <= 0.0:
                res[0], res[1] = crossing(c, k, modes, theta0, alpha, a, s_min), 0.0
                return FOUND
            if g_min <= TOUCH_TOL:
                res[0], res[1] = s_min, 1.0
                return FOUND
            if not _split(work, a, b, res):
                return SPLIT_LIMIT
            stack.append((s_min, b, g_min, gb, 0.0, db))
            stack.append((a, s_min, ga, g_min, da, 0.0))
            continue
        if width < MIN_WIDTH:
            continue
        if not _split(work, a, b, res):
            return SPLIT_LIMIT
        mid = 0.5 * (a + b)
        gm, dm = value_and_derivative(c, k, modes, theta0, alpha, mid)
        if gm <= 0.0:
            res[0], res[1] = crossing(c, k, modes, theta0, alpha, a, mid), 0.0
            return FOUND
        stack.append((mid, b, gm, gb, dm, db))
        stack.append((a, mid, ga, gm, da, dm))
    return NONE


@compiled
def scan_rows(c, k, theta0, alpha, rows):
    """
    Fill rows[0:3] with [c; c'; m] of ``ScalarFunction.scan_coefficients``.

    With the system's grid table they give g, g' and the |g''| bound at every grid point.
    """
    rows[:, :] = 0.0
    sn, cs = math.sin(theta0), math.cos(theta0)
    a_cos = c[3] * sn + c[4] * cs
    a_sin = c[3] * cs - c[4] * sn
    rows[0, 0], rows[0, 1], rows[0, 2], rows[0, 3], rows[0, 4] = c[0], c[1], c[2], a_cos, a_sin
    rows[1, 0], rows[1, 1] = c[1], 2.0 * c[2]
    rows[1, 3], rows[1, 4] = alpha * a_sin, -alpha * a_cos
    return rows


@compiled
def _scan_modes(c, k, modes, alpha, rows):
    """Fill the modal columns of ``scan_rows`` (and the |g''| weights of the growth rows)."""
    base = 5 + 2 * k
    for j in range(k):
        gamma = complex(c[5 + 2 * j], -c[6 + 2 * j])
        gl = gamma * modes[j]
        rows[0, 5 + 2 * j], rows[0, 6 + 2 * j] = gamma.real, -gamma.imag
        rows[1, 5 + 2 * j], rows[1, 6 + 2 * j] = gl.real, -gl.imag
        rows[2, base + j] = abs(gamma) * abs(modes[j]) ** 2
    rows[2, base + k] = 2.0 * abs(c[2]) + math.hypot(c[3], c[4]) * alpha ** 2


@compiled
def _dot_column(row, ext, j, count):
    total = 0.0
    for r in range(count):
        total += row[r] * ext[r, j]
    return total


@compiled
def grid_search(F, nf, k, modes, theta0, alpha, ext, h, steps, length, s_lo, work, res):
    """
    Earliest zero in (s_lo, length] of the event functions F[:nf] on the tabulated grid.

    ``root_search.first_event_on_grid``: res = [s, touch, a, b, index].  ``ext`` is the system's
    ``ScanGrid.extended`` (steps + 1 points of spacing h).
    """
    if length <= s_lo or nf == 0:
        return NONE
    n = min(steps, max(1, int(math.ceil(length / h - 1e-12))))
    ncol = 5 + 2 * k
    nrow = ncol + k + 1
    rows = np.zeros((nf, 3, nrow))
    for f in range(nf):
        scan_rows(F[f], k, theta0, alpha, rows[f])
        _scan_modes(F[f], k, modes, alpha, rows[f])
    if s_lo > 0.0:
        i0 = min(int(s_lo // h), n - 1)
        return _scan(F, nf, k, modes, theta0, alpha, ext, h, rows, i0, n, s_lo, length,
                     True, work, res)
    whole = n <= GRID_PREFIX
    n_first = min(n, GRID_PREFIX)
    status = _scan(F, nf, k, modes, theta0, alpha, ext, h, rows, 0, n_first, 0.0,
                   length if whole else ext[1, n_first], False, work, res)
    if status != NONE or whole:
        return status
    s_lo = ext[1, n_first]
    i0 = min(int(s_lo // h), n - 1)
    return _scan(F, nf, k, modes, theta0, alpha, ext, h, rows, i0, n, s_lo, length, True,
                 work, res)


@compiled
def _grid_values(rows, nf, ncol, nrow, ext, i0, count, g, limit):
    """
    Add g at the grid points i0 .. i0 + count and the chord bound's limits to g and limit.

    The sums of ``_scan`` in the same order, over rows and slices as views that the loops
    index from 0, so that they vectorise (worth the views on a long scan).
    """
    for f in range(nf):
        g_f, limit_f = g[f], limit[f]
        for r in range(ncol):
            cr = rows[f, 0, r]
            if cr != 0.0:
                table = ext[r, i0:i0 + count + 1]
                for j in range(count + 1):
                    g_f[j] += cr * table[j]
        for r in range(ncol, nrow):
            mr = rows[f, 2, r]
            if mr != 0.0:
                table = ext[r, i0:i0 + count]
                for j in range(count):
                    limit_f[j] += mr * table[j]


@compiled
def _scan(F, nf, k, modes, theta0, alpha, ext, h, rows, i0, n, s_lo, length, cont, work, res):
    """
    Search the grid intervals i0 .. n-1 in order (``first_event_on_grid``, its continuation).

    ``cont``: a continued search (its first point s_lo, its last length, exact); else the
    first GRID_PREFIX intervals from 0, where functions starting on zero skip their provably
    positive start and a phase ending between grid points ends exactly at ``length``.  g and
    the chord bound's limit of every interval first, then the intervals it cannot clear.
    """
    ncol = 5 + 2 * k
    nrow = ncol + k + 1
    count = n - i0
    work[SCAN_STEPS] += count
    g = np.zeros((nf, count + 1))
    limit = np.zeros((nf, count))
    if count >= _LONG:
        _grid_values(rows, nf, ncol, nrow, ext, i0, count, g, limit)
    else:
        for f in range(nf):
            for r in range(ncol):
                cr = rows[f, 0, r]
                if cr != 0.0:
                    for j in range(count + 1):
                        g[f, j] += cr * ext[r, i0 + j]
            for r in range(ncol, nrow):
                mr = rows[f, 2, r]
                if mr != 0.0:
                    for j in range(count):
                        limit[f, j] += mr * ext[r, i0 + j]
    s_grid = ext[1, i0:n + 1].copy()
    dg_first = np.full(nf, np.nan)
    dg_last = np.full(nf, np.nan)
    start_at = np.full(nf, np.nan)
    if cont:
        s_grid[0] = s_lo
        s_grid[count] = length
        for f in range(nf):
            g[f, 0], dg_first[f] = value_and_derivative(F[f], k, modes, theta0, alpha, s_lo)
            if ext[1, n] != length:
                g[f, count], dg_last[f] = value_and_derivative(F[f], k, modes, theta0, alpha,
                                                               length)
            for i in range(count):
                width = s_grid[i + 1] - s_grid[i]
                limit[f, i] *= width * width / 8.0
    else:
        scale_last = 1.0
        if s_grid[count] != length:
            # the phase ends between grid points (the ramp reaches its setpoint): end there
            s_grid[count] = length
            scale_last = ((length - (count - 1) * h) / h) ** 2
            for f in range(nf):
                g[f, count], dg_last[f] = value_and_derivative(F[f], k, modes, theta0, alpha,
                                                               length)
        for f in range(nf):
            for i in range(count):
                limit[f, i] *= h * h / 8.0
            limit[f, count - 1] *= scale_last
            if abs(g[f, 0]) > ZERO_TOL:
                continue
            # starts on its boundary (admissibly): skip the provably positive start
            h1 = s_grid[1]
            delta = start_exclusion(F[f], k, modes, theta0, alpha, h1)
            g[f, 0], dg_first[f] = value_and_derivative(F[f], k, modes, theta0, alpha, delta)
            start_at[f] = delta
            limit[f, 0] *= ((h1 - delta) / h1) ** 2
    for i in range(count):
        flagged = False
        for f in range(nf):
            if min(g[f, i], g[f, i + 1]) <= limit[f, i]:
                flagged = True
        if not flagged:
            continue
        best_s, best_f, best_touch = 0.0, -1, 0.0
        a0, b = s_grid[i], s_grid[i + 1]
        for f in range(nf):
            ga, gb = g[f, i], g[f, i + 1]
            if not min(ga, gb) <= limit[f, i]:
                continue
            a = a0
            if i == 0 and not math.isnan(dg_first[f]):
                da = dg_first[f]
                if not math.isnan(start_at[f]):
                    a = start_at[f]
            else:
                da = _dot_column(rows[f, 1], ext, i0 + i, ncol)
            if i == count - 1 and not math.isnan(dg_last[f]):
                db = dg_last[f]
            else:
                db = _dot_column(rows[f, 1], ext, i0 + i + 1, ncol)
            if ga <= 0.0:
                res[0], res[1] = a, 0.0     # right after an exclusion that was too optimistic
                status = FOUND
            else:
                status = first_zero(F[f], k, modes, theta0, alpha, a, b, ga, gb, da, db, work,
                                    res)
            if status == SPLIT_LIMIT:
                return SPLIT_LIMIT
            if status == FOUND and (best_f < 0 or res[0] < best_s):
                best_s, best_f, best_touch = res[0], f, res[1]
        if best_f >= 0:
            res[0], res[1], res[4] = best_s, best_touch, best_f
            return FOUND
    return NONE
