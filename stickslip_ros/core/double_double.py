"""
Double-double arithmetic for absolute time and position offsets, and the harmonic's phase angle.

Absolute time (up to ~1e4 in the paper's runs) and the position offset are kept as unevaluated
pairs (hi, lo) with hi + lo exact to ~1e-32 relative, so that phase-local times and positions
stay of order one while nothing is lost over a long run.  Error-free transformations after
Knuth (two_sum) and Dekker (two_product, Veltkamp split, no fma needed).
"""

from typing import Tuple

from stickslip_ros.core.jit import jitable

Pair = Tuple[float, float]

# 2 pi in three parts (Cody-Waite): k * C1 and k * C2 are exact for every k that occurs.
_TWO_PI_1, _TWO_PI_2, _TWO_PI_3 = 6.283185303211212, 3.968374073792802e-09, 2.4492935982947064e-16


@jitable
def two_sum(a: float, b: float) -> Pair:
    """Return s, e with s + e == a + b exactly."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@jitable
def two_product(a: float, b: float) -> Pair:
    """Return p, e with p + e == a * b exactly."""
    p = a * b
    c = 134217729.0 * a
    ah = c - (c - a)
    al = a - ah
    c = 134217729.0 * b
    bh = c - (c - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


@jitable
def add(pair: Pair, x: float) -> Pair:
    """(hi, lo) + x as a normalised pair."""
    hi, lo = two_sum(pair[0], x)
    return two_sum(hi, lo + pair[1])


@jitable
def difference(a: Pair, b: Pair) -> float:
    """Return a - b as one double (for pairs close to each other: a phase-local time)."""
    return (a[0] - b[0]) + (a[1] - b[1])


@jitable
def phase_angle(alpha: float, pair: Pair) -> float:
    """
    Return alpha * (hi + lo) reduced to about [-pi, pi], accurate to a few ulp of pi.

    At tau ~ 7500 the plain product alpha * tau is off by 1e-12 rad; reduced first, the
    harmonic keeps its phase to 1e-16 however long the run.
    """
    p, e = two_product(alpha, pair[0])
    k = round(p / (_TWO_PI_1 + _TWO_PI_2))
    return (((p - k * _TWO_PI_1) - k * _TWO_PI_2) - k * _TWO_PI_3) + (e + alpha * pair[1])
