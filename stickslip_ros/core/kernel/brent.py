"""
Roots and minima of an event function, compiled: scipy's brentq step for step, and Newton's.

The event function is a row of a phase's real form (``event_rows``).  ``root`` and
``minimum`` are ``root_search._root`` and ``root_search._minimum`` of the numpy path, the same
decisions where the values at the ends of an interval have one sign; a root by a safeguarded
Newton iteration on the exact g' (``newton``, to brentq's tolerance), a minimum by ``brent``.
"""

import numpy as np

from stickslip_ros.core.jit import compiled
from stickslip_ros.core.kernel.event_rows import value, value_and_derivative

_RTOL = 4 * np.finfo(float).eps
_XTOL = 1e-15
_MAXITER = 200


@compiled
def _g(c, k, modes, theta0, alpha, s, slope):
    if slope:
        return value_and_derivative(c, k, modes, theta0, alpha, s)[1]
    return value(c, k, modes, theta0, alpha, s)


@compiled
def _at_the_ends(fa, fb, xa, xb):
    """Return (settled, ok, x): an end that is a zero, or ends of one sign (brentq's error)."""
    if fa == 0:
        return True, True, xa
    if fb == 0:
        return True, True, xb
    if np.signbit(fa) == np.signbit(fb):
        return True, False, 0.0
    return False, True, 0.0


@compiled
def brent(c, k, modes, theta0, alpha, xa, xb, slope):
    """
    Zero of g (or of g' with ``slope``) in [xa, xb] by scipy's brentq (xtol 1e-15, rtol 4 eps).

    Returns (ok, x); ok False where the values at the ends have one sign (brentq's ValueError).
    """
    xpre, xcur = xa, xb
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    fpre = _g(c, k, modes, theta0, alpha, xpre, slope)
    fcur = _g(c, k, modes, theta0, alpha, xcur, slope)
    settled, ok, x = _at_the_ends(fpre, fcur, xpre, xcur)
    if settled:
        return ok, x
    for _ in range(_MAXITER):
        if fpre != 0 and fcur != 0 and np.signbit(fpre) != np.signbit(fcur):
            xblk = xpre
            fblk = fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (_XTOL + _RTOL * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return True, xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)       # interpolate
            else:
                dpre = (fpre - fcur) / (xpre - xcur)                 # extrapolate
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = _g(c, k, modes, theta0, alpha, xcur, slope)
    return True, xcur


@compiled
def newton(c, k, modes, theta0, alpha, xa, xb):
    """
    Zero of g in [xa, xb] by Newton's method on g' (exact), kept in the bracket by bisection.

    The same answer as ``brent`` to its tolerance (a step below xtol 1e-15 + rtol 4 eps, so
    that the iterate is closer still) in fewer evaluations; the same (False, 0.0) where the
    values at the ends have one sign.
    """
    fa = value(c, k, modes, theta0, alpha, xa)
    fb = value(c, k, modes, theta0, alpha, xb)
    settled, ok, x = _at_the_ends(fa, fb, xa, xb)
    if settled:
        return ok, x
    low, high = (xa, xb) if fa < 0.0 else (xb, xa)      # g < 0 at low, g > 0 at high
    x = xa - fa * (xb - xa) / (fb - fa)
    step_before = step = abs(xb - xa)
    for _ in range(_MAXITER):
        f, df = value_and_derivative(c, k, modes, theta0, alpha, x)
        if f == 0:
            return True, x
        if f < 0.0:
            low = x
        else:
            high = x
        delta = (_XTOL + _RTOL * abs(x)) / 2
        if (((x - high) * df - f) * ((x - low) * df - f) >= 0.0
                or abs(2.0 * f) > abs(step_before * df)):
            # the Newton step leaves the bracket or does not halve: bisect
            step_before, step = step, 0.5 * (high - low)
            x = low + step
        else:
            step_before, step = step, f / df
            x -= step
        if abs(step) < delta:
            return True, x
    return True, x


@compiled
def root(c, k, modes, theta0, alpha, a, b):
    """``root_search._root``: (ok, s); not ok where g's own values at a and b have one sign."""
    ok, s = newton(c, k, modes, theta0, alpha, a, b)
    if ok:
        return True, s
    if value_and_derivative(c, k, modes, theta0, alpha, a)[0] <= 0.0:
        return True, a
    return False, 0.0


@compiled
def crossing(c, k, modes, theta0, alpha, a, b):
    ok, s = root(c, k, modes, theta0, alpha, a, b)
    return s if ok else b


@compiled
def minimum(c, k, modes, theta0, alpha, a, b):
    ok, s = brent(c, k, modes, theta0, alpha, a, b, True)
    if ok:
        return s
    ga = value_and_derivative(c, k, modes, theta0, alpha, a)[0]
    gb = value_and_derivative(c, k, modes, theta0, alpha, b)[0]
    return a if ga <= gb else b
