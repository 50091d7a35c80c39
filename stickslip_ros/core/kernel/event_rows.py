"""
An event function as a row of a phase's real form, compiled: its values, derivatives, bounds.

An event function is a row c of a phase's real form R (``modal_phase.Phase``), signed and shifted:
g(s) = c0 + c1 s + c2 s**2 + c3 sin(theta0 + alpha s) + c4 cos(theta0 + alpha s)
+ Re sum_j gamma_j exp(lambda_j s), gamma_j = c[5 + 2j] - i c[6 + 2j].
Each function here is the compiled form of a method of ``event_functions.ScalarFunction`` (the
numpy path), or of the start rules of ``root_search``.
"""

import cmath
import math

from stickslip_ros.core.jit import compiled
from stickslip_ros.core.root_search import TAYLOR_ORDER, ZERO_TOL


@compiled
def value(c, k, modes, theta0, alpha, s):
    """Return g(s) (``ScalarFunction.__call__``)."""
    theta = theta0 + alpha * s
    g = c[0] + s * (c[1] + s * c[2]) + c[3] * math.sin(theta) + c[4] * math.cos(theta)
    for j in range(k):
        gamma = complex(c[5 + 2 * j], -c[6 + 2 * j])
        if gamma != 0:
            g += (gamma * cmath.exp(modes[j] * s)).real
    return g


@compiled
def value_and_derivative(c, k, modes, theta0, alpha, s):
    """Return g(s), g'(s) (``ScalarFunction.value_and_derivative``)."""
    theta = theta0 + alpha * s
    sn, cs = math.sin(theta), math.cos(theta)
    g = c[0] + s * (c[1] + s * c[2]) + c[3] * sn + c[4] * cs
    dg = c[1] + 2.0 * c[2] * s + alpha * (c[3] * cs - c[4] * sn)
    for j in range(k):
        gamma = complex(c[5 + 2 * j], -c[6 + 2 * j])
        if gamma != 0:
            e = gamma * cmath.exp(modes[j] * s)
            g += e.real
            dg += (e * modes[j]).real
    return g, dg


@compiled
def _power(x, n):
    """Return x**n for a complex x as CPython computes it for a small integer n (c_powu)."""
    r = complex(1.0, 0.0)
    p = x
    mask = 1
    while mask > 0 and n >= mask:
        if n & mask:
            r = r * p
        mask <<= 1
        p = p * p
    return r


@compiled
def derivative_at_zero(c, k, modes, theta0, alpha, j):
    """Return g^(j)(0) (``ScalarFunction.derivative_at_zero``)."""
    angle = theta0 + 0.5 * math.pi * j
    if j == 0:
        poly = c[0]
    elif j == 1:
        poly = c[1]
    elif j == 2:
        poly = 2.0 * c[2]
    else:
        poly = 0.0
    out = poly + math.pow(alpha, j) * (c[3] * math.sin(angle) + c[4] * math.cos(angle))
    for i in range(k):
        gamma = complex(c[5 + 2 * i], -c[6 + 2 * i])
        if gamma != 0:
            out += (gamma * _power(modes[i], j)).real
    return out


@compiled
def derivative_bound(c, k, modes, alpha, j, a, b):
    """Return an upper bound of |g^(j)| on [a, b] (``ScalarFunction.derivative_bound``)."""
    m = max(abs(a), abs(b))
    if j == 0:
        poly = abs(c[0]) + m * (abs(c[1]) + abs(c[2]) * m)
    elif j == 1:
        poly = abs(c[1]) + 2.0 * abs(c[2]) * m
    elif j == 2:
        poly = 2.0 * abs(c[2])
    else:
        poly = 0.0
    bound = poly + math.hypot(c[3], c[4]) * math.pow(alpha, j)
    for i in range(k):
        gamma = complex(c[5 + 2 * i], -c[6 + 2 * i])
        re = modes[i].real
        bound += abs(gamma) * math.pow(abs(modes[i]), j) * math.exp(max(re * a, re * b))
    return bound


@compiled
def first_significant(c, k, modes, theta0, alpha):
    """Return (j, g^(j)(0)) of the first derivative beyond ZERO_TOL; (-1, 0.0) if none."""
    for j in range(TAYLOR_ORDER + 1):
        v = derivative_at_zero(c, k, modes, theta0, alpha, j)
        if abs(v) > ZERO_TOL:
            return j, v
    return -1, 0.0


@compiled
def starts_admissible(c, k, modes, theta0, alpha):
    """Whether g >= 0 just after s = 0 (``root_search.starts_admissible``)."""
    j, v = first_significant(c, k, modes, theta0, alpha)
    return j < 0 or v > 0.0


@compiled
def start_exclusion(c, k, modes, theta0, alpha, h):
    """Length of [0, delta] on which a g starting on zero is provably positive."""
    j, v = first_significant(c, k, modes, theta0, alpha)
    if j <= 0 or v < 0.0:
        return 0.0
    bound = derivative_bound(c, k, modes, alpha, j + 1, 0.0, h)
    if bound <= 0.0:
        return h
    return min(h, 0.5 * (j + 1) * v / bound)
