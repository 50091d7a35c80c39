"""
Switching-point search on exact phase solutions (eqs. 5, 6 and 9).

An event function g(s) (the sliding velocity, or the passive force's distance to the static
threshold; see ``event_functions.EventFunction``) is positive while its phase is admissible;
the phase ends at its first zero.  The search never misses a double crossing or a grazing touch:
on each grid interval [a, b] the chord bound  min g >= min(g(a), g(b)) - M2 (b - a)**2 / 8,
with M2 a rigorous bound of |g''| from the exponential-polynomial form, either proves g > 0 or
the interval is refined, and a local minimum inside an interval is located from g' before
deciding crossing, touch or miss.

The work is bounded: an interval narrower than MIN_WIDTH that the bound still cannot clear
counts as clear (g was positive at every point evaluated: a zero missed there is a touch
narrower than MIN_WIDTH), and one phase's search refines at most MAX_SPLITS intervals before
it raises ``WorkLimitExceeded``.
"""

import math
from typing import List, NamedTuple, Optional, Sequence

import numpy as np
from scipy.optimize import brentq

from stickslip_ros.core.errors import WorkLimitExceeded
from stickslip_ros.core.event_functions import EventFunction, GridEventFunction

# |g| below this at the start of a phase counts as zero: the phase starts on its boundary
# (breakaway, stick onset) and the sign of the first significant derivative decides.
ZERO_TOL = 1e-9
# A local minimum of g at or below this is a touch of the boundary.
TOUCH_TOL = 1e-12
TAYLOR_ORDER = 4
# Grid intervals searched first (97 % of the switches of a stick-slip run lie inside them).
GRID_PREFIX = 32
# Refinement: intervals narrower than this are not split further; splits per phase's search.
MIN_WIDTH = 1e-12
MAX_SPLITS = 4096


class Hit(NamedTuple):
    """The first zero of a search: local time, which function, and whether it only touches."""

    s: float
    index: int
    touch: bool


class SearchWork:
    """
    The search's work counters (grid intervals scanned, intervals split) and its split budget.

    One per integrator, so that its work can be counted; ``begin`` opens the budget of one
    phase's search.
    """

    __slots__ = ('scan_steps', 'splits', '_limit')

    def __init__(self):
        self.scan_steps = 0
        self.splits = 0
        self._limit = MAX_SPLITS

    def begin(self) -> None:
        """Start the search of a phase: MAX_SPLITS more splits allowed."""
        self._limit = self.splits + MAX_SPLITS

    def split(self, a: float, b: float) -> None:
        """Count one split of [a, b]; raise WorkLimitExceeded past the phase's budget."""
        self.splits += 1
        if self.splits > self._limit:
            raise WorkLimitExceeded(split_limit_message(a, b))


def split_limit_message(a: float, b: float) -> str:
    """Say that one phase's search ran out of splits on [a, b]."""
    return (f'the switching-point search split {MAX_SPLITS} intervals without deciding '
            f"[{a!r}, {b!r}] of the phase (the |g''| bound cannot clear it)")


def first_significant(f: EventFunction, order: int = TAYLOR_ORDER,
                      tol: float = ZERO_TOL) -> tuple:
    """Return (j, g^(j)(0)) of the first derivative beyond ``tol``; (None, 0.0) if none."""
    for j in range(order + 1):
        value = f.derivative_at_zero(j)    # lazily: g(0) alone mostly decides
        if abs(value) > tol:
            return j, value
    return None, 0.0


def starts_admissible(f: EventFunction) -> bool:
    """Whether g >= 0 just after s = 0 (g(0) > 0, or zero with a positive first derivative)."""
    j, value = first_significant(f)
    return j is None or value > 0.0


def start_exclusion(f: EventFunction, h: float) -> float:
    """Length of [0, delta] on which a g starting on zero is provably positive (0 if g(0) > 0)."""
    j, value = first_significant(f)
    if j is None or j == 0 or value < 0.0:
        return 0.0
    bound = f.derivative_bound(j + 1, 0.0, float(h))
    if bound <= 0.0:
        return h
    # g(t) >= value t^j/j! - bound t^(j+1)/(j+1)!: positive for t < (j+1) value / bound
    return min(h, 0.5 * (j + 1) * value / bound)


_RTOL = 4 * np.finfo(float).eps


def _brent(f, a, b):
    """Scipy's Brent root of f in [a, b], to the last bits of a double."""
    return brentq(f, a, b, xtol=1e-15, rtol=_RTOL, maxiter=200)


def _root(f: EventFunction, a: float, b: float) -> Optional[float]:
    """
    Zero of g in [a, b], where the caller saw g(a) > 0 >= g(b); None if g's own values disagree.

    The caller's values may come from the scan grid's matrix product, which differs from g's own
    evaluation in the last bits: a zero at an end point (a slide that stops exactly when the
    drive does) can then fall on either side of it.
    """
    try:
        return _brent(f, a, b)
    except ValueError:  # g(a), g(b) of one sign
        return a if f.value_and_derivative(a)[0] <= 0.0 else None


def _minimum(f: EventFunction, a: float, b: float) -> float:
    """
    Local minimum of g in [a, b] where the caller saw g'(a) < 0 < g'(b).

    As in ``_root``, g's own g'(a), g'(b) may differ from the caller's in the last bits and
    then have one sign: the minimum is at the lower end.
    """
    try:
        return _brent(lambda s: f.value_and_derivative(s)[1], a, b)
    except ValueError:  # g'(a), g'(b) of one sign
        return a if f.value_and_derivative(a)[0] <= f.value_and_derivative(b)[0] else b


def _crossing(f: EventFunction, a: float, b: float) -> tuple:
    """Return the zero of g in [a, b] where g(a) > 0 >= g(b) by g's own values."""
    s = _root(f, a, b)
    return (b if s is None else s), False


def _first_zero(f: EventFunction, a, b, ga, gb, da, db, work: SearchWork) -> Optional[tuple]:
    """First zero of g in (a, b] given g(a) > 0: (s, touch), or None."""
    if gb <= 0.0:
        s = _root(f, a, b)
        if s is not None:
            return s, False
        # g(b) <= 0 was the grid's rounding, g's own value is > 0: go on with that
        gb, db = f.value_and_derivative(b)
    width = b - a
    m2 = f.derivative_bound(2, float(a), float(b))
    if min(ga, gb) > m2 * width * width / 8.0:
        return None
    if da < 0.0 < db:
        s_min = _minimum(f, a, b)
        g_min, _ = f.value_and_derivative(s_min)
        if g_min <= 0.0:
            return _crossing(f, a, s_min)
        if g_min <= TOUCH_TOL:
            return s_min, True
        work.split(a, b)
        left = _first_zero(f, a, s_min, ga, g_min, da, 0.0, work)
        if left is not None:
            return left
        return _first_zero(f, s_min, b, g_min, gb, 0.0, db, work)
    if width < MIN_WIDTH:
        return None
    work.split(a, b)
    mid = 0.5 * (a + b)
    gm, dm = f.value_and_derivative(mid)
    if gm <= 0.0:
        return _crossing(f, a, mid)
    left = _first_zero(f, a, mid, ga, gm, da, dm, work)
    if left is not None:
        return left
    return _first_zero(f, mid, b, gm, gb, dm, db, work)


_STEPS = {}   # np.arange(n + 1) of the scan blocks (a few sizes recur)


def first_event(functions: Sequence[EventFunction], s_lo: float, s_hi: float, h: float,
                work: Optional[SearchWork] = None) -> Optional[Hit]:
    """
    Earliest zero in (s_lo, s_hi] of several event functions, scanned on s_lo + j h.

    The block scan, for any ``EventFunction`` (the augmented phases).  Functions that start on
    zero (|g(0)| <= ZERO_TOL) must start admissible (see ``starts_admissible``); their provably
    positive start is skipped.
    """
    if s_hi <= s_lo or not functions:
        return None
    work = work or SearchWork()
    n = max(1, int(math.ceil((s_hi - s_lo) / h - 1e-12)))
    work.scan_steps += n
    steps = _STEPS.get(n)
    if steps is None:
        steps = _STEPS[n] = np.arange(n + 1)
    grid = np.minimum(s_lo + steps * h, s_hi)
    grid[-1] = s_hi
    g_rows, dg_rows, limits, starts = [], [], [], None
    for k, f in enumerate(functions):
        g, dg = f.values(grid)
        start = grid[:-1]
        if s_lo == 0.0 and abs(g[0]) <= ZERO_TOL:
            # starts on its boundary (admissibly): skip the provably positive start
            delta = start_exclusion(f, grid[1])
            g0, dg0 = f.value_and_derivative(delta)
            if starts is None:
                starts = [None] * len(functions)
            starts[k] = (delta, g0, dg0)
            g[0] = g0
            start = start.copy()
            start[0] = delta
        width = grid[1:] - start
        limits.append(f.derivative_bounds(2, start, grid[1:]) * width * width / 8.0)
        g_rows.append(g)
        dg_rows.append(dg)
    return _first_flagged_zero(functions, grid, np.array(g_rows), np.array(dg_rows),
                               np.array(limits), work, starts)


def first_event_on_grid(functions: Sequence[GridEventFunction], grid, length: float,
                        s_lo: float = 0.0, work: Optional[SearchWork] = None) -> Optional[Hit]:
    """
    Earliest zero in (s_lo, length] of the event functions of one modal phase, on its ScanGrid.

    The search of ``first_event`` over the whole phase in one pass: every function and its
    derivative at every grid point and the |g''| bound of every interval come from one matrix
    product with the system's tabulated basis.  ``s_lo`` > 0 continues a search
    (the functions must be positive there).
    """
    if length <= s_lo or not functions:
        return None
    work = work or SearchWork()
    h = grid.h
    n = min(grid.steps, max(1, int(math.ceil(length / h - 1e-12))))
    if s_lo > 0.0:
        return _continue_on_grid(functions, grid, length, s_lo, n, work)
    # Most switches come early (stick-slip): the first GRID_PREFIX intervals first.
    whole = n <= GRID_PREFIX
    n_all, n = n, min(n, GRID_PREFIX)
    work.scan_steps += n
    values = _grid_values(functions, grid, 0, n)
    g, dg = values[0::3], values[1::3]
    limit = values[2::3, :n]
    limit *= h * h / 8.0
    s_grid = grid.s
    if whole and s_grid[n] != length:
        # the phase ends between grid points (the ramp reaches its setpoint): end exactly there
        s_grid = s_grid[:n + 1].copy()
        s_grid[n] = length
        last = length - (n - 1) * h
        limit[:, -1] *= (last / h) ** 2
        for k, f in enumerate(functions):
            g[k, n], dg[k, n] = f.value_and_derivative(length)
    starts = None
    for k, g_start in enumerate(g[:, 0].tolist()):
        if abs(g_start) > ZERO_TOL:
            continue
        # starts on its boundary (admissibly): skip the provably positive start
        f = functions[k]
        h1 = float(s_grid[1])
        delta = start_exclusion(f, h1)
        g0, dg0 = f.value_and_derivative(delta)
        if starts is None:
            starts = [None] * len(functions)
        starts[k] = (delta, g0, dg0)
        g[k, 0] = g0
        limit[k, 0] *= ((h1 - delta) / h1) ** 2
    hit = _first_flagged_zero(functions, s_grid, g, dg, limit, work, starts)
    if hit is not None:
        return hit
    if not whole:
        return _continue_on_grid(functions, grid, length, s_grid[n], n_all, work)
    return None


def _continue_on_grid(functions, grid, length, s_lo, n, work):
    """``first_event_on_grid`` from s_lo > 0: the grid intervals after s_lo, the first cut."""
    i0 = min(int(s_lo // grid.h), n - 1)
    work.scan_steps += n - i0
    values = _grid_values(functions, grid, i0, n)
    g, dg, m2 = values[0::3], values[1::3], values[2::3, :-1]
    s_grid = grid.s[i0:n + 1].copy()
    s_grid[0] = s_lo
    s_grid[-1] = length
    for k, f in enumerate(functions):
        g[k, 0], dg[k, 0] = f.value_and_derivative(s_lo)
        if grid.s[n] != length:
            g[k, -1], dg[k, -1] = f.value_and_derivative(length)
    width = np.diff(s_grid)
    return _first_flagged_zero(functions, s_grid, g, dg, m2 * (width * width / 8.0), work)


def _grid_values(functions, grid, i0, n):
    """Rows g, g', |g''| bound of each function at the grid points i0..n (one product)."""
    blocks = [f.scan_coefficients() for f in functions]
    rows = blocks[0] if len(blocks) == 1 else np.concatenate(blocks)
    return rows @ grid.extended[:, i0:n + 1]


def _first_flagged_zero(functions, s_grid, g, dg, limit, work: SearchWork,
                        starts: Optional[List[Optional[tuple]]] = None) -> Optional[Hit]:
    """
    First zero over the grid intervals the chord bound cannot clear, in order.

    g, dg: (functions, points) on s_grid; limit: (functions, intervals), m2 width**2 / 8;
    starts[k] = (s, g, g') replaces the first point of function k (its excluded start).
    """
    flagged = np.minimum(g[:, :-1], g[:, 1:]) <= limit
    columns = flagged[0] if len(functions) == 1 else np.logical_or.reduce(flagged)
    for i in columns.nonzero()[0].tolist():
        best = None
        a0, b = s_grid[i:i + 2].tolist()
        for k, (flag, ga, gb, da, db) in enumerate(zip(
                flagged[:, i].tolist(), *g[:, i:i + 2].T.tolist(), *dg[:, i:i + 2].T.tolist())):
            if not flag:
                continue
            a = a0
            if i == 0 and starts and starts[k] is not None:
                a, ga, da = starts[k]
            if ga <= 0.0:
                # only possible right after an exclusion that was too optimistic
                zero = a, False
            else:
                zero = _first_zero(functions[k], a, b, ga, gb, da, db, work)
            if zero is not None and (best is None or zero[0] < best[0]):
                best = Hit(zero[0], k, zero[1])
        if best is not None:
            return best
    return None
